"""The network over an episode: rhythms, gait schedules and transitions."""

import itertools

import numpy as np
import pytest

from agents.ars import driver
from agents.measuring import gait_changes
from agents.measuring import rhythm_analysis
from hexapod_suite import batched
from hexapod_suite import cpg
from hexapod_suite import gait_schedules
from hexapod_suite import rhythm
from hexapod_suite import suite
from hexapod_suite import wrappers

_PARAMS = cpg.HopfParameters()
_DT = 0.01
_NEIGHBOURS = [(i, (i + 1) % 6) for i in range(6)]
# Every transition lags within 10 deg of its new gait by then, s.
SETTLED_S = 6.0


# Back-to-back swings hand over with both feet a few mm up: 3.7 mm in the
# steady wave, up to 5.9 mm while the coupling settles a wave just placed.
HANDOVER_LIFT = 0.15 * wrappers.MappingParameters().lift


def test_the_steady_gaits_hand_over_within_the_bound():
  lifted = {
      name: gait_changes.neighbours_lifted_together(_steady(name)[1])
      for name in cpg.GAITS
  }
  assert lifted['tripod'] == 0.0
  assert max(lifted.values()) <= HANDOVER_LIFT


def _steady(name, steps=1500):
  return rhythm.Rhythm(cpg.GAITS[name], _PARAMS, _DT).states(steps)


@pytest.mark.parametrize(
    'before, after', list(itertools.permutations(sorted(cpg.GAITS), 2))
)
def test_a_transition_settles_without_neighbours_in_the_air_or_fast_feet(
    before, after
):
  steady_speed = max(
      gait_changes.foot_target_speeds(*_steady(name)).max()
      for name in (before, after)
  )
  period = rhythm.cycle_period(cpg.GAITS[before], _PARAMS)
  for fraction in (0.0, 0.35, 0.7):  # Where in the old cycle it switches.
    switch = 100 + int(round(fraction * period / _DT))
    network = rhythm.Rhythm(
        ((0, cpg.GAITS[before]), (switch, cpg.GAITS[after])), _PARAMS, _DT
    )
    x, y = network.states(switch + 1200)
    np.testing.assert_array_equal(x[: switch + 1], _steady(before, switch)[0])
    moving = network.transitioning(switch + 1200)
    during = np.flatnonzero(moving)
    # While the legs move, never two neighbours in the air, and no foot
    # faster than steady walking; after, the new gait's own hand-overs.
    assert gait_changes.neighbours_lifted_together(y[during]) == 0.0
    assert gait_changes.neighbours_lifted_together(y[switch:]) <= HANDOVER_LIFT
    speeds = gait_changes.foot_target_speeds(x, y)
    assert speeds[during[during > 0] - 1].max() <= steady_speed
    assert speeds[switch:].max() <= steady_speed * 1.001
    settled = rhythm_analysis.settling_time(
        y, cpg.GAITS[after], _PARAMS, _DT, switch, len(y)
    )
    assert settled is not None and settled <= SETTLED_S, settled
    # No jump: the oscillators move less in a step than a swing turns them.
    turn = np.abs(np.angle((x[1:] + 1j * y[1:]) / (x[:-1] + 1j * y[:-1])))
    assert turn.max() <= _PARAMS.swing_frequency * _DT * 1.05


def test_a_schedule_starting_at_zero_replaces_the_start_gait():
  assert gait_schedules.parse(
      'tripod', [(0.0, 'wave'), (2.0, 'tripod')], _DT
  ) == ((0, cpg.GAITS['wave']), (200, cpg.GAITS['tripod']))
  assert gait_schedules.parse('tetrapod', (), _DT) == (
      (0, cpg.GAITS['tetrapod']),
  )


@pytest.mark.parametrize(
    'schedule, message',
    [
        ([(1.0, 'gallop')], "Unknown gait 'gallop'"),
        (
            [(3.0, 'wave'), (1.0, 'tripod')],
            'not sorted in time: 1.0 s comes ' 'after 3.0 s',
        ),
        ([(-1.0, 'wave')], 'not below zero'),
        ([(float('nan'), 'wave')], 'finite'),
        ([(1.0, 'wave'), (1.002, 'tripod')], 'same control step'),
        ([('wave', 1.0)], r'\(time in s, gait name\) pairs'),
        (['wave'], 'pairs'),
        ([(True, 'wave')], 'pairs'),  # Not one second.
    ],
)
def test_a_bad_schedule_is_a_value_error_naming_the_fault(schedule, message):
  with pytest.raises(ValueError, match=message):
    gait_schedules.parse('tripod', schedule, _DT)
  with pytest.raises(ValueError, match=message):
    suite.load('hexapod', 'flat_walk', task_kwargs={'gait_schedule': schedule})


def test_a_schedule_needs_the_cpg_action_space():
  with pytest.raises(
      ValueError, match="gait_schedule needs action_space='cpg'"
  ):
    suite.load(
        'hexapod',
        'flat_walk',
        task_kwargs={
            'action_space': 'joints',
            'gait_schedule': [(1.0, 'wave')],
        },
    )


def _walk(engine, switch_at=None, gait=None):
  """Zero actions to the end; `set_gait(gait)` after `switch_at` steps."""
  rewards, phases = [], []
  while len(engine.running):
    if engine.steps[0] == switch_at:
      engine.set_gait(gait)
    step = engine.step(np.zeros((1, 7)))
    rewards.append(step.reward[0])
    phases.append(step.observation[wrappers.PHASE_OBSERVATION][0])
  return np.array(rewards), np.array(phases)


class _ComposerWithGaits(driver.ComposerEngine):

  def set_gait(self, name):
    self.env.set_gait(name)


@pytest.mark.parametrize('how', ['schedule', 'set_gait'])
def test_both_engines_walk_a_gait_change_alike(how):
  kwargs = {'time_limit': 6.0, 'phase_observation': True}
  switch = None
  if how == 'schedule':
    kwargs['gait_schedule'] = ((1.0, 'wave'), (4.0, 'tetrapod'))
  else:
    switch = 150
  composer = _ComposerWithGaits(
      suite.load('hexapod', 'rough_walk', task_kwargs=kwargs)
  )
  engine = batched.BatchedWalk('rough_walk', kwargs, nthread=1)
  walked = []
  for e in (composer, engine):
    e.reset([4])
    walked.append(_walk(e, switch, 'wave'))
  for a, b in zip(*walked):
    np.testing.assert_array_equal(a, b)
  # The phase observation shows the new pattern: legs 0 and 1 swing apart
  # in the tripod, a sixth of a cycle from opposite in the wave.
  phases = walked[0][1]
  first = np.arctan2(phases[:100, 0], phases[:100, 1])
  second = np.arctan2(phases[:100, 2], phases[:100, 3])
  np.testing.assert_allclose(np.cos(first - second), -1.0, atol=1e-6)
  late = slice(len(phases) - 100, len(phases))
  gap = np.cos(
      np.arctan2(phases[late, 0], phases[late, 1])
      - np.arctan2(phases[late, 2], phases[late, 3])
  )
  assert np.abs(gap + 1.0).max() > 0.05


def test_set_gait_lasts_the_episode_and_the_next_starts_on_the_schedule():
  env = suite.load('hexapod', 'flat_walk', task_kwargs={'time_limit': 1.0})
  env.reset()
  for _ in range(10):
    env.step(np.zeros(7))
  env.set_gait('wave')
  assert env.gait.name == 'wave'
  with pytest.raises(ValueError, match="Unknown gait 'trot'"):
    env.set_gait('trot')
  env.reset()
  assert env.gait.name == 'tripod'
  assert env.rhythm is rhythm.rhythm(cpg.GAITS['tripod'], env.hopf, _DT)


def test_the_rhythm_is_the_network_stepped_step_after_step():
  gait = cpg.gait('tetrapod')
  params = cpg.HopfParameters()
  ring = cpg.ring_coupling(cpg.coupling_phase_differences(gait.phases))
  network = rhythm.Rhythm(gait, params, 0.01)
  x, y = cpg.initial_state(gait, params)
  # Past the first chunk, and read back after it has grown.
  for step in range(700):
    row_x, row_y = network.state(step)
    np.testing.assert_array_equal(row_x, x)
    np.testing.assert_array_equal(row_y, y)
    x, y = cpg.step(x, y, gait.duty_factor, ring, params, 0.01)
  xs, ys = network.states(300)
  assert xs.shape == ys.shape == (301, 6)
  np.testing.assert_array_equal(xs[-1], network.state(300)[0])
  assert not xs.flags.writeable
  assert rhythm.rhythm(gait, params, 0.01) is rhythm.rhythm(gait, params, 0.01)
