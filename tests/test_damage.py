"""Leg damage: each kind does to the simulated robot what it says."""

import engines
import numpy as np
import pytest

from hexapod_suite import batched
from hexapod_suite import damage
from hexapod_suite import kinematics
from hexapod_suite import suite

_STEPS = 200  # 2 s of the pure CPG tripod.
_LEG = 'right_middle'
_FORCE_LIMIT = 4.0  # N m, the servos' stall torque (hexapod.xml).


def _walk(task_kwargs, steps=_STEPS, seed=1, task='rough_walk', env=None):
  """An episode of the pure CPG: the env and each step's observation."""
  if env is None:
    env = suite.load(
        'hexapod', task, task_kwargs=dict(random=seed, **task_kwargs)
    )
  env.reset()
  zero = np.zeros(env.action_spec().shape)
  observations = []
  for _ in range(steps):
    step = env.step(zero)
    observations.append(step.observation)
    if step.last():
      break
  return env, observations


def _reading(observations, name):
  key = next(k for k in observations[0] if k.endswith(name))
  return np.array([o[key] for o in observations])


def _leg_columns(leg=_LEG):
  first = 3 * kinematics.LEG_NAMES.index(leg)
  return slice(first, first + 3)


def _parts(env, leg=_LEG):
  return env.task.damage and damage.leg_parts(env.task.walker, env.physics)[leg]


@pytest.mark.parametrize(
    'spec, match',
    [
        ({'leg': 'left_foot', 'kind': 'lost'}, "unknown leg 'left_foot'"),
        ({'leg': 'left_front', 'kind': 'melted'}, "unknown kind 'melted'"),
        ({'leg': 'left_front', 'kind': 'weak', 'k': 0.0}, 'damage k'),
        ({'leg': 'left_front', 'kind': 'weak', 'k': 1.5}, 'damage k'),
        ({'leg': 'left_front', 'kind': 'weak'}, "needs 'k'"),
        ({'leg': 'left_front', 'kind': 'lost', 'at': -1.0}, 'damage at'),
        ({'leg': 'left_front', 'kind': 'lost', 'at': float('nan')}, 'at'),
        ({'leg': 'left_front', 'kind': 'lost', 'joint': 'knee'}, 'joint'),
        ({'leg': 'left_front', 'kind': 'locked', 'joint': 'toe'}, "'toe'"),
        ({'leg': 'left_front', 'kind': 'short', 'fraction': 1.0}, 'fraction'),
        ({'leg': 'left_front', 'kind': 'lost', 'k': 0.5}, "no \\['k'\\]"),
        ({'kind': 'lost'}, "needs 'leg'"),
        ([{'leg': 'random', 'kind': 'lost'}] * 7, '7 legs drawn at random'),
    ],
)
def test_bad_damage_is_refused_naming_it(spec, match):
  with pytest.raises(ValueError, match=match):
    suite.load('hexapod', 'flat_walk', task_kwargs={'damage': spec})


def test_damage_that_is_not_a_dict_is_a_type_error():
  with pytest.raises(TypeError, match='damage must be'):
    suite.load('hexapod', 'flat_walk', task_kwargs={'damage': 'lost'})


def test_a_passive_leg_exerts_no_torque_and_stops_bearing_load():
  _, intact = _walk({})
  env, passive = _walk({'damage': {'leg': _LEG, 'kind': 'passive'}})
  torques = _reading(passive, 'joint_torques')
  assert np.all(torques[:, _leg_columns()] == 0)
  assert np.abs(_reading(intact, 'joint_torques')[:, _leg_columns()]).max() > 1
  # The other legs' servos still work.
  assert np.abs(torques[:, :15]).max() > 1
  # It hangs: its knee sags below where the servo held it.
  knee = env.task.walker.joints[3 * kinematics.LEG_NAMES.index(_LEG) + 1]
  assert env.physics.bind(knee).qpos[0] != pytest.approx(
      suite.load('hexapod', 'flat_walk').task.walker.standing_joint_angles[
          3 * kinematics.LEG_NAMES.index(_LEG) + 1
      ],
      abs=0.05,
  )


def test_a_lost_leg_never_touches_the_ground_and_weighs_nothing():
  env, lost = _walk({'damage': {'leg': _LEG, 'kind': 'lost'}})
  contacts = _reading(lost, 'foot_contacts')
  assert not contacts[:, kinematics.LEG_NAMES.index(_LEG)].any()
  assert contacts.any(axis=0).sum() == 5
  parts = _parts(env)
  physics = env.physics
  intact = suite.load('hexapod', 'rough_walk')
  intact.reset()
  leg_mass = intact.physics.model.body_mass[parts.bodies].sum()
  torso = env.task.walker.root_body
  assert physics.bind(torso).subtreemass == pytest.approx(
      intact.physics.bind(torso).subtreemass - leg_mass * (1 - 1e-3)
  )
  # No contact of any of its geoms with anything, all episode.
  geoms = set(parts.geoms)
  assert not any(
      geom in geoms for geom in physics.data.contact.geom.ravel().tolist()
  )


def test_a_locked_joint_holds_the_angle_it_had_when_struck():
  at = 1.0
  spec = {'leg': _LEG, 'kind': 'locked', 'joint': 'knee', 'at': at}
  env = suite.load(
      'hexapod', 'rough_walk', task_kwargs={'random': 1, 'damage': spec}
  )
  env.reset()
  parts = damage.leg_parts(env.task.walker, env.physics)[_LEG]
  zero = np.zeros(env.action_spec().shape)
  angles = []
  for _ in range(_STEPS):
    angle_before = float(env.physics.data.qpos[parts.qpos[1]])
    env.step(zero)
    angles.append((angle_before, float(env.physics.data.qpos[parts.qpos[1]])))
  struck = int(at / 0.01)
  before = np.array([a for a, _ in angles[:struck]])
  held = angles[struck][0]  # The angle the moment it struck.
  after = np.array([b for _, b in angles[struck:]])
  assert np.ptp(before) > 0.1  # It walked before.
  assert np.abs(after - held).max() < 0.005
  assert env.task.damage[0].at == at


def test_a_weak_servo_gives_no_more_than_its_share_of_the_force_limit():
  k = 0.3
  _, weak = _walk({'damage': {'leg': _LEG, 'kind': 'weak', 'k': k}})
  _, intact = _walk({})
  torques = np.abs(_reading(weak, 'joint_torques')[:, _leg_columns()])
  assert torques.max() == pytest.approx(k * _FORCE_LIMIT)  # It saturates.
  assert np.abs(_reading(intact, 'joint_torques')[:, _leg_columns()]).max() > (
      k * _FORCE_LIMIT
  )


def test_a_short_leg_s_foot_is_nearer_its_knee_by_the_fraction():
  fraction = 0.4
  env, _ = _walk(
      {'damage': {'leg': _LEG, 'kind': 'short', 'fraction': fraction}},
      steps=1,
  )
  intact, _ = _walk({}, steps=1)
  for walk, kept in ((env, 1 - fraction), (intact, 1.0)):
    parts = damage.leg_parts(walk.task.walker, walk.physics)[_LEG]
    data = walk.physics.data
    length = np.linalg.norm(data.xpos[parts.foot] - data.xpos[parts.tibia])
    assert length == pytest.approx(0.17 * kept)


def test_random_legs_are_drawn_per_episode_on_the_intact_ground():
  spec = [
      {'leg': 'random', 'kind': 'lost'},
      {'leg': 'random', 'kind': 'weak', 'k': 0.5},
  ]
  env = suite.load('hexapod', 'rough_walk', task_kwargs={'damage': spec})
  intact = suite.load('hexapod', 'rough_walk')
  drawn = []
  for seed in range(6):  # Each episode from its seed, as evaluations run.
    for walk in (env, intact):
      walk.random_state.seed(seed)
      walk.reset()
    legs = [entry.leg for entry in env.task.damage]
    assert len(set(legs)) == 2 and damage.RANDOM_LEG not in legs
    drawn.append(tuple(legs))
    np.testing.assert_array_equal(
        env.task.arena.heights, intact.task.arena.heights
    )
  assert len(set(drawn)) > 1
  for seed, legs in enumerate(drawn):
    env.random_state.seed(seed)
    env.reset()
    assert tuple(entry.leg for entry in env.task.damage) == legs


def test_damage_in_mid_walk_leaves_the_walk_before_it_and_the_next_reset():
  spec = {'leg': _LEG, 'kind': 'lost', 'at': 1.0}
  env, damaged = _walk({'damage': spec}, steps=150)
  _, intact = _walk({}, steps=150)
  before = int(1.0 / 0.01)
  for key in damaged[0]:
    np.testing.assert_array_equal(
        [o[key] for o in damaged[:before]], [o[key] for o in intact[:before]]
    )
  assert not np.array_equal(
      _reading(damaged, 'joint_torques')[before + 10 :],
      _reading(intact, 'joint_torques')[before + 10 :],
  )
  # The next episode starts on the intact model, its constants too.
  env.reset()
  fresh = suite.load('hexapod', 'rough_walk', task_kwargs={'random': 1})
  fresh.reset()
  for name in dir(fresh.physics.model.ptr):
    value = getattr(fresh.physics.model.ptr, name)
    if isinstance(value, np.ndarray) and name != 'hfield_data':
      np.testing.assert_array_equal(
          getattr(env.physics.model.ptr, name), value, err_msg=name
      )


def test_a_told_robot_observes_which_leg_has_which_damage_once_struck():
  spec = {'leg': 'left_rear', 'kind': 'passive', 'at': 0.5}
  _, observations = _walk(
      {'damage': spec, 'damage_observation': True}, steps=60
  )
  told = _reading(observations, 'damage').reshape(-1, 6, len(damage.KINDS))
  leg, kind = kinematics.LEG_NAMES.index('left_rear'), damage.KINDS.index(
      'passive'
  )
  assert not told[:49].any()
  assert np.all(told[50:, leg, kind] == 1)
  assert told[50:].sum() == told[50:, leg, kind].sum()
  _, untold = _walk({'damage': spec}, steps=2)
  assert not any(key.endswith('damage') for key in untold[0])


_KINDS = {
    'lost': {},
    'passive': {},
    'locked': {'joint': 'knee'},
    'weak': {'k': 0.3},
    'short': {'fraction': 0.3},
}


@pytest.mark.parametrize('kind', sorted(_KINDS))
@pytest.mark.parametrize('task, at', [('flat_walk', 0.0), ('rough_walk', 0.4)])
def test_the_batched_engine_walks_damage_as_the_composer_task(kind, task, at):
  spec = [
      dict(leg='random', kind=kind, at=at, **_KINDS[kind]),
      {'leg': 'left_front', 'kind': 'weak', 'k': 0.5, 'at': 0.7},
  ]
  kwargs = {'damage': spec, 'damage_observation': True, 'time_limit': 1.0}
  seeds = (4, 5, 4)  # A seed met again is copied, damage and all.
  actions = np.random.default_rng(0).uniform(-0.5, 0.5, (100, len(seeds), 7))
  _, envs = engines.walk_both(task, kwargs, seeds, actions)
  for env in envs:  # Each walked to its end, every damage struck.
    assert env.task.termination_reason is not None
    assert all(env.task.struck)


def test_mujoco_constants_follow_a_lost_leg_s_masses_in_mid_walk():
  """mj_setConst runs on scratch data: the episode's own state goes on."""
  env = suite.load(
      'hexapod',
      'flat_walk',
      task_kwargs={
          'random': 0,
          'damage': {'leg': _LEG, 'kind': 'lost', 'at': 0.5},
      },
  )
  env.reset()
  zero = np.zeros(env.action_spec().shape)
  torso = env.task.walker.root_body
  for _ in range(50):
    env.step(zero)
  intact_mass = float(env.physics.bind(torso).subtreemass)
  time, height = env.physics.data.time, env.physics.bind(torso).xpos[2]
  env.step(zero)  # The damage strikes before this step's physics.
  assert env.physics.bind(torso).subtreemass < intact_mass - 0.19
  assert env.physics.data.time == pytest.approx(time + 0.01)
  assert env.physics.bind(torso).xpos[2] == pytest.approx(height, abs=0.01)


def test_gymnasium_environments_walk_the_damaged_robot():
  gym_envs = pytest.importorskip('hexapod_suite.gym_envs')
  from hexapod_suite import gym_vector  # noqa: PLC0415  Gymnasium's extra.

  spec = {'leg': _LEG, 'kind': 'passive'}
  kwargs = {'damage': spec, 'damage_observation': True, 'time_limit': 0.5}
  single = gym_envs.HexapodEnv('flat_walk', **kwargs)
  vector = gym_vector.HexapodVectorEnv(2, 'flat_walk', **kwargs)
  observation, _ = single.reset(seed=3)
  observations, _ = vector.reset(seed=[3, 4])
  np.testing.assert_array_equal(observations[0], observation)
  for _ in range(20):
    action = single.action_space.sample()
    observation, reward, *_ = single.step(action)
    observations, rewards, *_ = vector.step(np.stack([action, action]))
    np.testing.assert_array_equal(observations[0], observation)
    assert rewards[0] == reward
  # The entries flattened in sorted order: 'damage' comes first.
  assert single.observation_keys[0] == 'damage'
  told = observation[: 6 * len(damage.KINDS)].reshape(6, -1)
  assert told[kinematics.LEG_NAMES.index(_LEG), damage.KINDS.index('passive')]
  assert told.sum() == 1
  single.close()
  vector.close()


_RANDOM = {'kinds': ['lost', 'passive'], 'probability': 0.6, 'at': [0.0, 0.8]}


def test_a_random_damage_is_drawn_per_episode_on_the_intact_ground():
  env = suite.load('hexapod', 'rough_walk', task_kwargs={'damage': _RANDOM})
  intact = suite.load('hexapod', 'rough_walk')
  drawn = []
  for seed in range(20):
    for walk in (env, intact):
      walk.random_state.seed(seed)
      walk.reset()
    np.testing.assert_array_equal(
        env.task.arena.heights, intact.task.arena.heights
    )
    drawn.append(env.task.damage)
  struck = [d[0] for d in drawn if d]
  assert 5 < len(struck) < 20  # Some episodes are spared.
  assert {d.kind for d in struck} == {'lost', 'passive'}
  assert len({d.leg for d in struck}) >= 4
  assert all(0.0 <= d.at <= 0.8 for d in struck)
  assert len({d.at for d in struck}) == len(struck)


@pytest.mark.parametrize(
    'spec, match',
    [
        ({'kinds': []}, 'kinds'),
        ({'kinds': ['melted']}, "unknown kind 'melted'"),
        ({'kinds': ['weak']}, "needs 'k'"),
        ({'kinds': ['lost'], 'probability': 1.5}, 'probability'),
        ({'kinds': ['lost'], 'at': [2.0, 1.0]}, 'low, high'),
        ({'kinds': ['lost'], 'leg': 'left_front'}, "no \\['leg'\\]"),
    ],
)
def test_a_bad_random_damage_is_refused_naming_it(spec, match):
  with pytest.raises(ValueError, match=match):
    suite.load('hexapod', 'flat_walk', task_kwargs={'damage': spec})


def test_the_batched_engine_draws_random_damage_as_the_composer_task():
  kwargs = {'damage': [_RANDOM, _RANDOM], 'time_limit': 1.0}
  seeds = tuple(range(6))
  actions = np.random.default_rng(2).uniform(-0.5, 0.5, (100, len(seeds), 7))
  _, envs = engines.walk_both('rough_walk', kwargs, seeds, actions)
  assert sum(len(env.task.damage) for env in envs) > 2


@pytest.mark.parametrize('action_space', ['cpg', 'joints'])
def test_random_damage_under_extreme_actions_stays_finite(action_space):
  spec = {
      'kinds': list(damage.KINDS),
      'probability': 0.9,
      'at': [0.0, 0.5],
      'k': 0.3,
      'fraction': 0.4,
  }
  engine = batched.BatchedWalk(
      'terrain_walk',
      {
          'terrain': 'mixed',
          'difficulty': 1.0,
          'action_space': action_space,
          'damage': [spec, spec],
          'time_limit': 1.0,
      },
      nthread=1,
  )
  engine.reset(range(16))
  rng = np.random.default_rng(0)
  spec_ = engine.action_spec()
  while len(engine.running):
    scale = 1e3 if rng.uniform() < 0.5 else 1.0
    actions = scale * rng.uniform(
        spec_.minimum, spec_.maximum, (len(engine.running),) + spec_.shape
    )
    step = engine.step(actions)
    for value in step.observation.values():
      assert np.all(np.isfinite(value))
    assert np.all(np.isfinite(step.reward))
