"""The vector environment: each row equals a single Gymnasium environment."""

import gymnasium
from gymnasium.vector.vector_env import AutoresetMode
import numpy as np
import pytest

import faults
from hexapod_suite import gym_envs
from hexapod_suite import gym_vector


def _vector(name, num_envs, **kwargs):
  return gymnasium.make_vec(f'hexapod_suite.gym_envs:{name}',
                            num_envs=num_envs,
                            vectorization_mode='vector_entry_point',
                            **kwargs)


def _single_step(env, action, needs_reset):
  """What a NEXT_STEP vector row does: reset (reward 0) after an episode's end."""
  if needs_reset:
    observation, _ = env.reset()
    return observation, 0.0, False, False
  return env.step(action)[:4]


@pytest.mark.parametrize('name', sorted(gym_envs.ENVIRONMENTS))
def test_make_vec_gives_the_batched_vector_env(name):
  envs = _vector(name, 3, num_threads=1)
  assert isinstance(envs.unwrapped, gym_vector.HexapodVectorEnv)
  assert envs.metadata['autoreset_mode'] == AutoresetMode.NEXT_STEP
  single = gymnasium.make(f'hexapod_suite.gym_envs:{name}')
  assert envs.single_observation_space == single.observation_space
  assert envs.single_action_space == single.action_space
  assert envs.observation_space.shape == (3,) + single.observation_space.shape
  assert envs.action_space.shape == (3,) + single.action_space.shape
  observations, _ = envs.reset(seed=5)
  assert observations in envs.observation_space
  envs.close()
  single.close()


@pytest.mark.parametrize('action_space,learner,vector', [
    ('cpg', {}, {'num_threads': 2}), ('joints', {}, {}),
    ('joints', {'normalized_actions': True, 'action_time_constant': 0.05},
     {}),
    ('cpg', {'action_time_constant': 0.05}, {'num_threads': 0}),
    # Each episode (autoresets too) moves to the wave 0.2 s in.
    ('cpg', {'gait_schedule': ((0.2, 'wave'),)}, {})])
def test_rows_equal_single_environments_across_autoresets(action_space,
                                                          learner, vector):
  n, steps, seed = 3, 90, 20
  kwargs = dict(action_space=action_space, time_limit=0.4, **learner)
  envs = _vector('RoughWalk-v0', n, **vector, **kwargs)
  singles = [gymnasium.make('hexapod_suite.gym_envs:RoughWalk-v0', **kwargs)
             for _ in range(n)]
  observations, _ = envs.reset(seed=seed)
  for i, env in enumerate(singles):
    np.testing.assert_array_equal(observations[i], env.reset(seed=seed + i)[0])
  rng = np.random.default_rng(0)
  needs_reset = [False] * n
  ends = np.zeros(n, int)
  for step in range(steps):
    actions = rng.uniform(-1, 1, envs.action_space.shape).astype(np.float32)
    if action_space == 'joints' and not learner:
      actions = (0.5 * envs.action_space.low + 0.5 * envs.action_space.high
                 + 0.1 * actions).astype(np.float32)
    if step == 7:  # Row 1 starts over early: the rows leave step.
      observations, _ = envs.reset(
          seed=[0, seed + 100, 0], options={'reset_mask':
                                            np.array([False, True, False])})
      np.testing.assert_array_equal(observations[1],
                                    singles[1].reset(seed=seed + 100)[0])
      needs_reset[1] = False
    result = envs.step(actions)
    for i, env in enumerate(singles):
      alone = _single_step(env, actions[i], needs_reset[i])
      needs_reset[i] = alone[2] or alone[3]
      ends[i] += needs_reset[i]
      np.testing.assert_array_equal(result[0][i], alone[0])
      assert (result[1][i], result[2][i], result[3][i]) == alone[1:]
  assert (ends >= 2).all()  # Every row went through autoresets.
  envs.close()


def test_same_step_autoreset_returns_the_final_observation():
  n = 2
  envs = _vector('FlatWalk-v0', n, autoreset_mode='SameStep', time_limit=0.1)
  assert envs.metadata['autoreset_mode'] == AutoresetMode.SAME_STEP
  singles = [gymnasium.make('hexapod_suite.gym_envs:FlatWalk-v0',
                            time_limit=0.1) for _ in range(n)]
  envs.reset(seed=1)
  for i, env in enumerate(singles):
    env.reset(seed=1 + i)
  for step in range(10):
    observations, _, terminated, truncated, info = envs.step(np.zeros((n, 7)))
  assert truncated.all() and not terminated.any()
  for i, env in enumerate(singles):
    for _ in range(10):
      last = env.step(np.zeros(7))
    np.testing.assert_array_equal(info['final_obs'][i], last[0])
    assert info['final_info']['termination'][i] == 'time_limit'
    # The distance walked in the episode that ended, as the single env says.
    assert info['final_info']['forward_distance'][i] == last[4][
        'forward_distance']
    np.testing.assert_array_equal(observations[i], env.reset()[0])
  envs.close()


def test_a_fall_terminates_and_the_time_limit_truncates():
  envs = _vector('FlatWalk-v0', 2, action_space='joints', time_limit=1.0)
  envs.reset(seed=0)
  actions = np.stack([envs.single_action_space.high,
                      0.5 * (envs.single_action_space.low
                             + envs.single_action_space.high)])
  terminated_at = None
  for step in range(100):
    _, _, terminated, truncated, info = envs.step(actions)
    if terminated[0] and terminated_at is None:
      terminated_at = step
      assert info['termination'][0] in ('low_body', 'roll', 'pitch', 'yaw',
                                        'self_collision')
    assert not terminated[1]
  assert terminated_at is not None and terminated_at < 99
  assert truncated[1] and info['termination'][1] == 'time_limit'
  envs.close()


@pytest.mark.parametrize('action_space', ['cpg', 'joints'])
def test_a_diverging_row_terminates_named_and_the_others_walk_on(action_space):
  envs = _vector('FlatWalk-v0', 2, action_space=action_space, num_threads=1)
  envs.reset(seed=0)
  batch = envs.unwrapped._engine._batch  # pylint: disable=protected-access
  models = [batch.get_model(i) for i in range(2)]
  faults.absurd_servos(models[0])
  batch.set_models(models)
  actions = np.zeros((2, 7)) if action_space == 'cpg' else np.tile(
      envs.unwrapped._engine.standing_joint_angles, (2, 1))  # pylint: disable=protected-access
  for _ in range(20):
    observations, rewards, terminated, _, info = envs.step(
        actions.astype(np.float32))
    assert np.isfinite(observations).all() and np.isfinite(rewards).all()
    assert not terminated[1]
    if terminated[0]:
      break
  assert terminated[0] and info['termination'][0] == 'diverged'
  assert rewards[0] == 0.0
  envs.close()


def test_bad_input_is_refused():
  envs = _vector('FlatWalk-v0', 2)
  with pytest.raises(RuntimeError, match='reset'):
    envs.step(np.zeros((2, 7)))
  envs.reset(seed=0)
  with pytest.raises(ValueError, match='shape'):
    envs.step(np.zeros((3, 7)))
  with pytest.raises(ValueError, match='finite'):
    envs.step(np.full((2, 7), np.nan))
  with pytest.raises(ValueError, match='one seed per environment'):
    envs.reset(seed=[1, 2, 3])
  with pytest.raises(ValueError, match='autoreset_mode'):
    _vector('FlatWalk-v0', 2, autoreset_mode='Disabled')
  with pytest.raises(ValueError, match='joints'):
    _vector('FlatWalk-v0', 2, normalized_actions=True)
  envs.close()
