"""The Gymnasium adapter: Gymnasium's own checker, seeding, episode ends."""

import warnings

import faults
import gymnasium
from gymnasium.utils import env_checker
import numpy as np
import pytest

from hexapod_suite import gym_envs


@pytest.mark.parametrize('name', sorted(gym_envs.ENVIRONMENTS))
@pytest.mark.parametrize('action_space', ['cpg', 'joints'])
def test_gymnasiums_checker_passes(name, action_space):
  env = gymnasium.make(
      f'hexapod_suite.gym_envs:{name}',
      action_space=action_space,
      render_mode='rgb_array',
  )
  with warnings.catch_warnings():
    # Unbounded observations (velocities, torques) are what they are.
    warnings.filterwarnings('ignore', message='.*infinity.*')
    warnings.filterwarnings('ignore', message='.*symmetric and normalized.*')
    env_checker.check_env(env.unwrapped)
  assert env.action_space.shape == ((7,) if action_space == 'cpg' else (18,))
  assert env.observation_space.shape == (51,)
  env.reset(seed=0)
  assert env.render().shape == gym_envs.RENDER_SIZE + (3,)
  env.close()


def _rollout(env, seed, steps=30):
  observation, _ = env.reset(seed=seed)
  observations, rewards = [observation], []
  for step in range(steps):
    action = np.full(
        env.action_space.shape, 0.3 * np.sin(0.2 * step), np.float32
    )
    observation, reward, terminated, truncated, _ = env.step(action)
    observations.append(observation)
    rewards.append(reward)
    assert not (terminated or truncated)
  return np.array(observations), np.array(rewards)


def test_seeded_resets_are_reproducible():
  env = gymnasium.make('hexapod_suite.gym_envs:RoughWalk-v0')
  first = _rollout(env, seed=7)
  again = _rollout(env, seed=7)
  other = _rollout(env, seed=8)
  np.testing.assert_array_equal(first[0], again[0])
  np.testing.assert_array_equal(first[1], again[1])
  assert not np.array_equal(first[0], other[0])  # Another terrain.
  env.close()


def test_the_time_limit_truncates_and_a_fall_terminates():
  env = gymnasium.make('hexapod_suite.gym_envs:FlatWalk-v0', time_limit=0.2)
  env.reset(seed=0)
  ends = [env.step(np.zeros(7, np.float32))[2:4] for _ in range(20)]
  assert ends[:-1] == [(False, False)] * 19
  assert ends[-1] == (False, True)
  # Joint targets at their limits fold the legs and drop the body.
  env = gymnasium.make(
      'hexapod_suite.gym_envs:FlatWalk-v0', action_space='joints'
  )
  env.reset(seed=0)
  for _ in range(500):
    _, _, terminated, truncated, info = env.step(env.action_space.high)
    if terminated or truncated:
      break
  assert terminated and not truncated
  assert info['termination'] in (
      'low_body',
      'roll',
      'pitch',
      'yaw',
      'self_collision',
  )
  env.close()


def test_reset_after_close_builds_the_simulation_again():
  env = gym_envs.HexapodEnv('flat_walk')
  first, _ = env.reset(seed=3)
  env.close()
  env.close()  # Twice is allowed.
  again, _ = env.reset(seed=3)
  np.testing.assert_array_equal(first, again)
  env.step(env.action_space.sample())
  env.close()


def test_step_after_the_end_asks_for_reset():
  env = gym_envs.HexapodEnv('flat_walk', time_limit=0.03)
  with pytest.raises(RuntimeError, match='call reset'):
    env.step(np.zeros(7, np.float32))
  env.reset(seed=0)
  for _ in range(3):
    _, _, terminated, truncated, _ = env.step(np.zeros(7, np.float32))
  assert truncated and not terminated
  with pytest.raises(RuntimeError, match='call reset'):
    env.step(np.zeros(7, np.float32))
  env.reset()
  env.step(np.zeros(7, np.float32))
  env.close()


def test_a_diverging_simulation_is_terminated_and_named():
  env = gym_envs.HexapodEnv('flat_walk')
  env.reset(seed=0)
  model = env.dm_env.physics.model
  faults.absurd_servos(model)
  for _ in range(100):
    _, reward, terminated, truncated, info = env.step(np.zeros(7, np.float32))
    if terminated or truncated:
      break
  assert terminated and not truncated and reward == 0.0
  assert info['termination'] == 'diverged'
  env.close()
