"""The damage reflex: it finds a lost, passive or locked leg and changes
the gait."""

import dataclasses

import engines
import numpy as np
import pytest

from agents.measuring import five_leg_gaits
from agents.measuring import four_leg_gaits
from hexapod_suite import batched
from hexapod_suite import cpg
from hexapod_suite import kinematics
from hexapod_suite import rhythm
from hexapod_suite import suite

_DT = 0.01


def _walk(task_kwargs, steps, seed=101, task='rough_walk'):
  env = suite.load(
      'hexapod',
      task,
      task_kwargs=dict(task_kwargs, random=seed, damage_reflex=True),
  )
  env.reset()
  for _ in range(steps):
    if env.step(np.zeros(7)).last():
      break
  return env


@pytest.mark.parametrize('kind', ['lost', 'passive', 'locked'])
@pytest.mark.parametrize('at', [0.0, 3.37])
def test_a_lost_passive_or_locked_leg_is_found_within_a_second(kind, at):
  # A leg drawn per episode: twelve episodes find most legs.
  kwargs = {
      'damage': {'leg': 'random', 'kind': kind, 'at': at},
      'damage_reflex': True,
      'time_limit': at + 1.5,
  }
  engine = batched.BatchedWalk('rough_walk', kwargs, nthread=1)
  engine.reset(range(12))
  while len(engine.running):
    engine.step(np.zeros((len(engine.running), 7)))
  env = suite.load('hexapod', 'rough_walk', task_kwargs=kwargs)
  legs = []
  for seed in range(12):
    env.random_state.seed(seed)
    env.reset()  # The Composer task draws the same leg.
    legs.append(kinematics.LEG_NAMES.index(env.task.damage[0].leg))
  assert len(set(legs)) >= 4
  delay = engine.reflex_fired_at * _DT - at
  assert np.all((0 < delay) & (delay <= 1.0))
  np.testing.assert_array_equal(engine.reflex_first_leg, legs)


def test_the_first_leg_found_chooses_the_five_leg_gait():
  # Passive: found after PASSIVE_STEPS, before any other leg.
  env = _walk({'damage': {'leg': 'left_rear', 'kind': 'passive'}}, 20)
  assert env.reflex_first_leg == kinematics.LEG_NAMES.index('left_rear')
  assert env.gait.name == cpg.FIVE_LEG_GAITS['left_rear'].name


def test_an_intact_robot_walks_its_gait_without_a_false_alarm():
  for seed in (101, 102, 103):
    env = _walk({}, 3000, seed=seed)
    assert env.reflex_fired_at is None and env.gait.name == 'tripod'


def test_the_reflex_needs_the_cpg_action_space():
  with pytest.raises(ValueError, match='damage_reflex'):
    suite.load(
        'hexapod',
        'flat_walk',
        task_kwargs={'damage_reflex': True, 'action_space': 'joints'},
    )


def test_a_locked_leg_is_lifted_off_the_ground_by_the_other_five():
  def foot_down_and_lift(reflexive):
    env = suite.load(
        'hexapod',
        'flat_walk',
        task_kwargs={
            'random': 5,
            'damage': {'leg': 'left_rear', 'kind': 'locked'},
            'damage_reflex': reflexive,
        },
    )
    env.reset()
    down, gaits = [], set()
    for _ in range(400):
      down.append(env.step(np.zeros(7)).observation['walker/foot_contacts'])
      gaits.add(env.gait.name)
    return np.mean(down[-200:], axis=0), env, gaits

  left_rear = kinematics.LEG_NAMES.index('left_rear')
  locked_down, _, _ = foot_down_and_lift(False)
  lifted_down, env, gaits = foot_down_and_lift(True)
  assert env.reflex_first_leg == left_rear
  assert locked_down[left_rear] > 0.9  # It stands, and drags.
  assert lifted_down[left_rear] < 0.3  # 0.19: as the torso rocks.
  assert cpg.FIVE_LEG_GAITS['left_rear'].name in gaits


def test_a_gait_reached_by_a_switch_moves_to_its_stride_over_a_cycle():
  five = cpg.FIVE_LEG_GAITS['right_middle']
  env = suite.load('hexapod', 'flat_walk')
  env.reset()
  for _ in range(30):
    env.step(np.zeros(7))
  env.set_gait(five.name)
  cycle = int(round(rhythm.cycle_period(five, env.hopf) / _DT))
  scales = env.rhythm.stride_scales(np.arange(30 + cycle + 20))
  np.testing.assert_array_equal(scales[:31], 1.0)
  assert np.all(np.diff(scales[30 : 31 + cycle]) > 0)
  np.testing.assert_array_equal(scales[30 + cycle :], 1.5)


@pytest.mark.parametrize('task', ['rough_walk', 'flat_walk'])
def test_the_batched_engine_fires_as_the_wrapper_does(task):
  kwargs = {
      'damage': [
          {'leg': 'random', 'kind': 'locked', 'at': 0.5},
          {'leg': 'random', 'kind': 'passive', 'at': 2.0},
      ],
      'damage_reflex': True,
      'phase_observation': True,
      'time_limit': 3.0,
  }
  seeds = (7, 8)
  actions = np.random.default_rng(1).uniform(-0.3, 0.3, (300, 2, 7))
  engine, envs = engines.walk_both(task, kwargs, seeds, actions)
  for i, env in enumerate(envs):
    assert env.reflex_fired_at == engine.reflex_fired_at[i] > 0
    np.testing.assert_array_equal(env.legs_found, engine.legs_found[i])
    assert env.reflex_first_leg == engine.reflex_first_leg[i]


@pytest.mark.parametrize('leg', kinematics.LEG_NAMES)
def test_each_five_leg_gait_keeps_the_torso_among_its_stance_feet(leg):
  spatial = pytest.importorskip('scipy.spatial')
  gait = cpg.FIVE_LEG_GAITS[leg]
  lost = kinematics.LEG_NAMES.index(leg)
  feet = suite.load('hexapod', 'flat_walk').task.walker.standing_feet[:, :2]
  onsets = np.asarray(gait.swing_onsets)
  swing = 1 - gait.duty_factor
  starts = sorted(set(np.delete(onsets, lost)))
  for start, end in zip(starts, starts[1:] + [starts[0] + 1]):
    # Half way between two onsets, where the same legs swing: who stands.
    t = (start + end) / 2
    swinging = (t - onsets) % 1.0 < swing
    stance = [k for k in range(6) if k != lost and not swinging[k]]
    assert len(stance) >= 3
    hull = spatial.ConvexHull(feet[stance])
    assert np.all(hull.equations[:, 2] <= 1e-3), (leg, stance)


@pytest.mark.parametrize('leg', ['left_front', 'right_rear', 'right_middle'])
def test_a_five_leg_gait_walks_where_the_tripod_and_tetrapod_cannot(leg):
  def distance(gait):
    env = suite.load(
        'hexapod',
        'rough_walk',
        task_kwargs={
            'random': 11,
            'gait': gait,
            'damage': {'leg': leg, 'kind': 'lost'},
        },
    )
    env.reset()
    for _ in range(1500):
      env.step(np.zeros(7))
    torso = env.physics.bind(env.task.walker.root_body).xpos
    return torso[1] - env.task.start_position[1]

  five = distance(cpg.FIVE_LEG_GAITS[leg].name)
  assert five > 0.4  # In 15 s; the intact tetrapod walks ~0.75 m.
  assert five > 2 * distance('tripod')


def test_the_shipped_five_leg_gaits_are_candidates_of_their_search():
  feet = suite.load('hexapod', 'flat_walk').task.walker.standing_feet[:, :2]
  for lost, leg in enumerate(kinematics.LEG_NAMES):
    assert len(five_leg_gaits.three_phase(lost, feet)) == 14
    # A cyclic order and its reverse, for every leg.
    assert len(five_leg_gaits.five_phase(lost, feet)) == 2
    found = five_leg_gaits.candidates(lost, feet)
    shipped = cpg.FIVE_LEG_GAITS[leg]
    onsets = tuple(round(o, 6) for o in shipped.swing_onsets)
    assert (shipped.duty_factor, onsets) in found, leg
  duty, onsets = found[0]
  gait = cpg.Gait('candidate', duty, onsets)
  assert five_leg_gaits.walk(gait, leg, 'lost', 'paper', [1], 0.1) != 0.0
  with pytest.raises(ValueError, match="Unknown gait 'candidate'"):
    cpg.gait('candidate')  # Known only while it walked.
  with pytest.raises(ValueError, match='registered already'):
    with cpg.registered(cpg.Gait('tripod', 0.5, (0,) * 6)):
      pass


def test_a_policy_may_observe_the_legs_the_reflex_found_in_both_engines():
  kwargs = {
      'damage': {'leg': 'random', 'kind': 'passive', 'at': 0.3},
      'damage_reflex': True,
      'reflex_observation': True,
      'time_limit': 1.0,
  }
  actions = np.random.default_rng(2).uniform(-0.3, 0.3, (100, 2, 7))
  # Every observation equal in both engines, the legs found among them.
  engine, envs = engines.walk_both('rough_walk', kwargs, (3, 4), actions)
  for i, env in enumerate(envs):
    assert 'reflex/legs_found' in env.observation_spec()
    np.testing.assert_array_equal(env.legs_found, engine.legs_found[i])
    assert env.legs_found.sum() == 1
  first = envs[0].reset().observation['reflex/legs_found']
  np.testing.assert_array_equal(first, np.zeros(6))
  with pytest.raises(ValueError, match='reflex_observation'):
    suite.load('hexapod', 'flat_walk', task_kwargs={'reflex_observation': True})


def test_a_second_leg_found_chooses_the_four_leg_gait_without_both():
  pair = ('left_front', 'right_rear')
  env = _walk(
      {
          'damage': [
              {'leg': pair[0], 'kind': 'passive'},
              {'leg': pair[1], 'kind': 'passive', 'at': 1.0},
          ]
      },
      150,
  )
  found = [kinematics.LEG_NAMES[k] for k in np.flatnonzero(env.legs_found)]
  assert tuple(found) == pair
  assert env.reflex_first_leg == kinematics.LEG_NAMES.index(pair[0])
  assert env.gait.name == cpg.FOUR_LEG_GAITS[pair].name
  assert env.gait.stride_scale == 3.0


def test_the_shipped_four_leg_gaits_are_candidates_of_their_search():
  feet = five_leg_gaits.standing_feet()
  opposite = {(0, 3), (1, 4), (2, 5)}  # Ring indices.
  for lost in four_leg_gaits.pairs():
    found = four_leg_gaits.candidates(lost, feet)
    # Only opposite legs lost leave orders with the torso always among
    # the three stance feet: a crawl of every order.
    assert [stable for _, stable in found] == [lost in opposite] * 6, lost
    names = tuple(kinematics.LEG_NAMES[leg] for leg in lost)
    shipped = cpg.FOUR_LEG_GAITS[names]
    onsets = tuple(round(o, 6) for o in shipped.swing_onsets)
    assert onsets in [onsets for onsets, _ in found], names
    # One leg at a time: the four legs' onsets are the four quarters.
    legs = [leg for leg in range(6) if leg not in lost]
    assert sorted(4 * np.asarray(onsets)[legs]) == [0, 1, 2, 3]
  # The search walks each of a pair's orders, then the winner's strides.
  rows = four_leg_gaits.search((2, 5), num_terrains=1, seconds=0.1)
  assert len(rows) == 6 and all(row['static'] for row in rows)
  best = cpg.Gait('best', four_leg_gaits.DUTY, rows[0]['onsets'])
  (strides,) = four_leg_gaits.strides([((2, 5), best)], 1, 0.1)
  assert set(four_leg_gaits.STRIDE_SCALES) < set(strides)
  assert 'without_left_middle' in strides and 'without_right_middle' in strides


def test_a_crawl_walks_where_a_five_leg_gait_cannot_with_both_middles_lost():
  pair = ('left_middle', 'right_middle')

  def distance(gait):
    probe = dataclasses.replace(gait, name=f'probe_{gait.name}')
    distances, _ = five_leg_gaits.episodes(
        probe, pair, 'lost', 'paper', [11], 15.0, hold_heading=True
    )
    return distances[0]

  crawl = distance(cpg.FOUR_LEG_GAITS[pair])
  assert crawl > 0.8  # In 15 s; the intact tripod walks ~1.5 m.
  assert crawl > 1.3 * distance(cpg.FIVE_LEG_GAITS[pair[0]])


def test_one_damaged_leg_is_not_taken_for_two_and_two_lost_are_found():
  def walk(damage, seconds):
    engine = batched.BatchedWalk(
        'rough_walk',
        {'damage': damage, 'damage_reflex': True, 'time_limit': seconds},
        nthread=1,
    )
    engine.reset(range(4))
    while len(engine.running):
      engine.step(np.zeros((len(engine.running), 7)))
    return engine

  # Its diagonal foot hangs for more than the lost test's 36 stance steps
  # as the torso tilts; a second leg needs three times as many.
  one = walk({'leg': 'left_rear', 'kind': 'passive'}, 30.0)
  np.testing.assert_array_equal(one.legs_found.sum(axis=-1), 1)
  middles = ('left_middle', 'right_middle')
  two = walk([{'leg': leg, 'kind': 'lost'} for leg in middles], 2.5)
  found = np.zeros(6, bool)
  found[[kinematics.LEG_NAMES.index(leg) for leg in middles]] = True
  np.testing.assert_array_equal(two.legs_found, np.tile(found, (4, 1)))
