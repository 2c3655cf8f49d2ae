"""The CPG action wrapper on the real simulator."""

import dm_env
import numpy as np
import pytest

from agents.measuring import metrics
from hexapod_suite import cpg
from hexapod_suite import kinematics
from hexapod_suite import suite
from hexapod_suite import wrappers


def _load(task='flat_walk', seed=0, **kwargs):
  return suite.load('hexapod', task, task_kwargs={'random': seed, **kwargs})


def _walk(env, action, steps):
  """Runs `steps` steps of a constant action; returns the trajectory."""
  time_step = env.reset()
  torso = env.physics.bind(env.task.walker.root_body)
  positions, attitudes, contacts = [np.array(torso.xpos)], [], []
  for _ in range(steps):
    time_step = env.step(action)
    positions.append(np.array(torso.xpos))
    attitudes.append(time_step.observation['walker/attitude'])
    contacts.append(time_step.observation['walker/foot_contacts'])
    if time_step.last():
      break
  return (
      time_step,
      np.array(positions),
      np.array(attitudes),
      np.array(contacts),
  )


@pytest.mark.parametrize('gait', sorted(cpg.GAITS))
def test_the_pure_cpg_walks_forward_on_flat_ground(gait):
  env = _load(gait=gait)
  time_step, positions, _, contacts = _walk(env, np.zeros(7), 2000)  # 20 s.
  assert not time_step.last(), env.task.termination_reason
  forward = metrics.forward_distance(positions)
  assert forward > (0.2 if gait == 'wave' else 1.0)
  assert abs(metrics.lateral_offset(positions)) < 0.2 * forward
  duty = metrics.duty_factor(contacts[200:])  # After the first steps.
  assert duty == pytest.approx(cpg.GAITS[gait].duty_factor, abs=0.08)


def test_turn_commands_turn_the_robot_opposite_ways():
  headings = {}
  for turn in (-1.0, 1.0):
    env = _load()
    _, _, attitudes, _ = _walk(env, np.array([turn] + [0.0] * 6), 400)
    headings[turn] = attitudes[-1, 2]
  assert headings[1.0] > 0.1  # Counter-clockwise: to the left.
  assert headings[-1.0] < -0.1


def test_zero_action_feet_follow_equation_5():
  env = _load()
  env.reset()
  geometry = env.task.walker.leg_geometry
  nominal = env.task.walker.standing_feet
  for _ in range(150):
    x, y = env.cpg_outputs
    env.step(np.zeros(7))
    feet = kinematics.forward_kinematics(
        geometry, env.joint_targets.reshape(6, 3)
    )
    offset = feet - nominal
    np.testing.assert_allclose(offset[:, 0], 0.0, atol=1e-9)
    np.testing.assert_allclose(offset[:, 1], 0.02 * x, atol=1e-9)
    np.testing.assert_allclose(
        offset[:, 2], np.where(y < 0, -0.04 * y, 0.0), atol=1e-9
    )


def test_height_offsets_raise_each_foot_target():
  env = _load()
  env.reset()
  geometry = env.task.walker.leg_geometry
  base = env.joint_targets_for(np.zeros(7))
  for leg in range(6):
    action = np.zeros(7)
    action[1 + leg] = 1.0
    raised = env.joint_targets_for(action)
    delta = kinematics.forward_kinematics(
        geometry, raised.reshape(6, 3)
    ) - kinematics.forward_kinematics(geometry, base.reshape(6, 3))
    expected = np.zeros((6, 3))
    expected[leg, 2] = wrappers.MappingParameters().max_compensation
    np.testing.assert_allclose(delta, expected, atol=1e-9)


def test_cpg_restarts_with_every_episode_also_after_auto_reset():
  env = _load(time_limit=0.2)
  gait = cpg.GAITS['tripod']
  start = cpg.initial_state(gait, cpg.HopfParameters())
  env.reset()
  np.testing.assert_allclose(env.cpg_outputs, start)
  time_step = None
  for _ in range(20):
    time_step = env.step(np.zeros(7))
  assert time_step.last()
  assert not np.allclose(env.cpg_outputs, start)
  time_step = env.step(np.zeros(7))
  assert time_step.step_type == dm_env.StepType.FIRST
  np.testing.assert_allclose(env.cpg_outputs, start)


def test_phase_observation():
  env = _load(phase_observation=True)
  time_step = env.reset()
  assert env.observation_spec()[wrappers.PHASE_OBSERVATION].shape == (12,)
  for _ in range(5):
    phases = time_step.observation[wrappers.PHASE_OBSERVATION]
    x, y = env.cpg_outputs
    np.testing.assert_allclose(phases[0::2], y / np.hypot(x, y), atol=1e-12)
    np.testing.assert_allclose(phases[1::2], x / np.hypot(x, y), atol=1e-12)
    time_step = env.step(np.zeros(7))
  assert wrappers.PHASE_OBSERVATION not in _load().reset().observation


def test_the_wrapper_forwards_the_inner_environment():
  env = _load('rough_walk')
  env.reset()
  assert env.task.walker.root_body.name == 'torso'
  assert env.physics.model.nu == 18
  assert env.action_spec().shape == (7,)
  assert env.control_timestep() == pytest.approx(0.01)


def test_out_of_range_actions_are_clipped():
  env = _load()
  env.reset()
  big = np.array([5.0, -7.0, 3.0, 2.0, -2.0, 9.0, -9.0])
  expected = env.joint_targets_for(np.clip(big, -1, 1))
  env.step(big)
  np.testing.assert_array_equal(env.joint_targets, expected)


@pytest.mark.parametrize(
    'action, message',
    [
        (np.zeros(6), 'shape'),
        (np.zeros(18), 'shape'),
        (np.array([np.nan] + [0.0] * 6), 'finite'),
    ],
)
def test_bad_actions_are_refused(action, message):
  env = _load()
  env.reset()
  with pytest.raises(ValueError, match=message):
    env.step(action)


def test_the_pure_cpg_survives_most_rugged_terrains():
  """A short version of `agents.cpg_report`'s measurement (20 s, 6 seeds)."""
  survived, forward = 0, []
  for seed in range(6):
    env = _load('rough_walk', seed=100 + seed)
    time_step, positions, _, _ = _walk(env, np.zeros(7), 2000)
    survived += not time_step.last()
    forward.append(metrics.forward_distance(positions))
  assert survived >= 4
  assert np.mean(forward) > 1.0
