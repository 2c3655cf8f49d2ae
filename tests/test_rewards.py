"""The reward terms of Section 3.2, by hand and on constructed physics
states."""

from dm_control import mjcf
import numpy as np
import pytest

from hexapod_suite import observations
from hexapod_suite import rewards
from hexapod_suite import suite


def test_balance_rewards_only_rotation_back_towards_level():
  attitude = np.array([0.1, -0.2, 0.05])
  angular_velocity = np.array([-0.5, -1.0, 0.3])
  # Products: -0.05 (restoring), 0.2 (tipping further), 0.015 (further).
  assert rewards.balance_reward(attitude, angular_velocity) == pytest.approx(
      0.05
  )


def test_rotation_penalty_by_hand():
  value = rewards.rotation_penalty(
      np.array([0.1, -0.2, 0.05]),
      np.array([-0.5, -1.0, 0.3]),
      delta_attitude=2.0,
      delta_rate=0.1,
  )
  assert value == pytest.approx(-(2.0 * 0.35 + 0.1 * 1.8))


def test_forward_reward_by_hand():
  assert rewards.forward_reward(0.12, 1.5) == pytest.approx(1.62)


def test_energy_penalty_counts_braking_as_cost():
  torques = np.zeros(18)
  velocities = np.zeros(18)
  torques[:2], velocities[:2] = (1.5, 2.0), (0.4, -0.5)
  assert rewards.energy_penalty(torques, velocities) == pytest.approx(
      -(0.6 + 1.0)
  )


def test_terms_broadcast_over_a_batch():
  rng = np.random.default_rng(0)
  batch = dict(
      attitude=rng.normal(size=(5, 3)),
      angular_velocity=rng.normal(size=(5, 3)),
      forward_velocity=rng.normal(size=5),
      forward_distance=rng.normal(size=5),
      joint_torques=rng.normal(size=(5, 18)),
      joint_velocities=rng.normal(size=(5, 18)),
  )
  config = rewards.RewardConfig()
  batched = rewards.reward_terms(config, **batch)
  for i in range(5):
    single = rewards.reward_terms(
        config, **{key: value[i] for key, value in batch.items()}
    )
    for name in rewards.TERM_NAMES:
      assert batched[name][i] == pytest.approx(single[name])


def test_total_reward_weighs_each_term_by_its_name():
  # Given in another order than the terms: the names decide.
  config = rewards.RewardConfig(
      weights={
          'energy': 1000.0,
          'forward': 100.0,
          'rotation': 10.0,
          'balance': 1.0,
      }
  )
  terms = rewards.RewardTerms(
      balance=1.0, rotation=2.0, forward=3.0, energy=4.0
  )
  assert rewards.total_reward(terms, config.term_weights) == 4321.0


def test_config_refuses_missing_or_unknown_terms():
  with pytest.raises(ValueError, match='balance'):
    rewards.RewardConfig(weights={'forward': 1.0})


def _quaternion_xyz(phi_x, phi_y, phi_z):
  """R = Rz Ry Rx as a wxyz quaternion."""

  def axis_angle(axis, angle):
    q = np.zeros(4)
    q[0], q[1 + axis] = np.cos(angle / 2), np.sin(angle / 2)
    return q

  def multiply(a, b):
    w1, v1, w2, v2 = a[0], a[1:], b[0], b[1:]
    return np.concatenate(
        [[w1 * w2 - v1 @ v2], w1 * v2 + w2 * v1 + np.cross(v1, v2)]
    )

  return multiply(
      axis_angle(2, phi_z), multiply(axis_angle(1, phi_y), axis_angle(0, phi_x))
  )


def test_reward_terms_of_a_constructed_physics_state():
  weights = {'balance': 2.0, 'rotation': 0.5, 'forward': 1.0, 'energy': 0.1}
  config = rewards.RewardConfig(
      weights=weights, delta_attitude=1.0, delta_rate=0.2
  )
  env = suite.load(
      'hexapod',
      'flat_walk',
      task_kwargs={
          'random': 0,
          'reward_config': config,
          'action_space': 'joints',
      },
  )
  env.reset()
  physics, task = env.physics, env.task
  walker = task.walker
  start = task.start_position
  attitude = np.array([0.1, -0.05, 0.2])
  body_rate = np.array([-0.4, -0.3, 0.1])  # rad/s, torso frame.
  world_velocity = np.array([0.02, 0.15, 0.0])
  knee_rate = 0.5
  target_offset = 0.01
  free_joint = physics.bind(mjcf.get_frame_freejoint(walker.mjcf_model))
  with physics.reset_context():
    free_joint.qpos = [*(start + [0.0, 0.3]), 0.2, *_quaternion_xyz(*attitude)]
    free_joint.qvel = [*world_velocity, *body_rate]
    joints = physics.bind(walker.joints)
    joints.qpos = walker.standing_joint_angles
    joints.qvel = 0.0
    knee = physics.bind(walker.joints[1])
    knee.qvel = knee_rate
    physics.bind(walker.actuators).ctrl = walker.standing_joint_angles
    physics.bind(walker.actuators[1]).ctrl = (
        walker.standing_joint_angles[1] + target_offset
    )
  physics.forward()  # reset_context computes with actuation disabled.
  # Servo torque by hand: kp * error - kv * rate, with kp = 30, kv = 0.5.
  knee_torque = 30.0 * target_offset - 0.5 * knee_rate
  # The torso frame equals the free joint's: its angular velocity is qvel.
  expected = {
      'balance': 0.1 * 0.4,  # Only phi_x * omega_x is negative.
      'rotation': -(0.35 + 0.2 * 0.8),
      'forward': 0.15 + 0.3,
      'energy': -abs(knee_torque * knee_rate),
  }
  task.after_step(physics, np.random.RandomState(0))
  for name, value in expected.items():
    assert task.reward_terms[name] == pytest.approx(value, rel=1e-6), name
  assert task.get_reward(physics) == pytest.approx(
      sum(weights[name] * value for name, value in expected.items())
  )


def test_attitude_inverts_the_euler_convention():
  rng = np.random.default_rng(3)
  angles = rng.uniform([-1.5, -1.4, -3.0], [1.5, 1.4, 3.0], size=(50, 3))
  quaternions = np.array([_quaternion_xyz(*a) for a in angles])
  np.testing.assert_allclose(
      observations.attitude_from_quaternion(quaternions), angles, atol=1e-12
  )


def test_the_height_bound_ends_episodes_exactly_as_the_exact_height():
  """Above min_height over the highest ground the lookup is skipped; the
  termination cannot tell."""
  limits = rewards.TerminationLimits()
  rng = np.random.default_rng(3)
  highest = 0.03
  lookups = []
  for _ in range(200):
    torso = rng.uniform(0.0, 0.2, size=5)
    ground = rng.uniform(0.0, highest, size=5)

    def exact(ground=ground):
      lookups.append(1)
      return ground

    bound = rewards.height_above_ground(limits, torso, highest, exact)
    attitude = np.zeros((5, 3))
    np.testing.assert_array_equal(
        rewards.termination(
            limits, attitude, bound, np.zeros(5), np.zeros(5, bool)
        ),
        rewards.termination(
            limits, attitude, torso - ground, np.zeros(5), np.zeros(5, bool)
        ),
    )
    if np.all(torso - highest >= limits.min_height):
      np.testing.assert_array_equal(bound, torso - highest)
    else:
      np.testing.assert_array_equal(bound, torso - ground)
  assert 0 < len(lookups) < 200  # Both branches ran.


@pytest.mark.parametrize(
    'change, error, message',
    [
        (
            {
                'weights': {
                    'balance': 1e308,
                    'rotation': 1.0,
                    'forward': 1.0,
                    'energy': 0.025,
                }
            },
            ValueError,
            r'within \+-1e\+06',
        ),
        ({'delta_attitude': -2e6}, ValueError, r'within \+-1e\+06'),
        ({'delta_rate': float('nan')}, ValueError, 'finite'),
        (
            {
                'weights': {
                    'balance': '1',
                    'rotation': 1.0,
                    'forward': 1.0,
                    'energy': 0.025,
                }
            },
            TypeError,
            'real numbers',
        ),
        ({'delta_rate': True}, TypeError, 'real numbers'),
    ],
)
def test_config_refuses_weights_a_reward_would_overflow_on(
    change, error, message
):
  """A weight of 1e308 made every step's reward -inf."""
  with pytest.raises(error, match=message):
    rewards.RewardConfig(**change)
