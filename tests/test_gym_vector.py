"""The vector environment: each row equals a single Gymnasium environment."""

import faults
import gymnasium
from gymnasium.vector.vector_env import AutoresetMode
import numpy as np
import pytest

from hexapod_suite import gym_envs
from hexapod_suite import gym_vector


def _vector(name, num_envs, **kwargs):
  return gymnasium.make_vec(
      f'hexapod_suite.gym_envs:{name}',
      num_envs=num_envs,
      vectorization_mode='vector_entry_point',
      **kwargs,
  )


def _single_step(env, action, needs_reset):
  """What a NEXT_STEP vector row does: reset (reward 0) after an episode's
  end."""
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


@pytest.mark.parametrize(
    'action_space,learner,vector',
    [
        ('cpg', {}, {'num_threads': 2}),
        ('joints', {}, {}),
        (
            'joints',
            {'normalized_actions': True, 'action_time_constant': 0.05},
            {},
        ),
        ('cpg', {'action_time_constant': 0.05}, {'num_threads': 0}),
        # Each episode (autoresets too) moves to the wave 0.2 s in.
        ('cpg', {'gait_schedule': ((0.2, 'wave'),)}, {}),
    ],
)
def test_rows_equal_single_environments_across_autoresets(
    action_space, learner, vector
):
  n, steps, seed = 3, 90, 20
  kwargs = dict(action_space=action_space, time_limit=0.4, **learner)
  envs = _vector('RoughWalk-v0', n, **vector, **kwargs)
  singles = [
      gymnasium.make('hexapod_suite.gym_envs:RoughWalk-v0', **kwargs)
      for _ in range(n)
  ]
  observations, _ = envs.reset(seed=seed)
  for i, env in enumerate(singles):
    np.testing.assert_array_equal(observations[i], env.reset(seed=seed + i)[0])
  rng = np.random.default_rng(0)
  needs_reset = [False] * n
  ends = np.zeros(n, int)
  for step in range(steps):
    actions = rng.uniform(-1, 1, envs.action_space.shape).astype(np.float32)
    if action_space == 'joints' and not learner:
      actions = (
          0.5 * envs.action_space.low
          + 0.5 * envs.action_space.high
          + 0.1 * actions
      ).astype(np.float32)
    if step == 7:  # Row 1 starts over early: the rows leave step.
      observations, _ = envs.reset(
          seed=[0, seed + 100, 0],
          options={'reset_mask': np.array([False, True, False])},
      )
      np.testing.assert_array_equal(
          observations[1], singles[1].reset(seed=seed + 100)[0]
      )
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
  singles = [
      gymnasium.make('hexapod_suite.gym_envs:FlatWalk-v0', time_limit=0.1)
      for _ in range(n)
  ]
  envs.reset(seed=1)
  for i, env in enumerate(singles):
    env.reset(seed=1 + i)
  for _step in range(10):
    observations, _, terminated, truncated, info = envs.step(np.zeros((n, 7)))
  assert truncated.all() and not terminated.any()
  for i, env in enumerate(singles):
    for _ in range(10):
      last = env.step(np.zeros(7))
    np.testing.assert_array_equal(info['final_obs'][i], last[0])
    assert info['final_info']['termination'][i] == 'time_limit'
    # The distance walked in the episode that ended, as the single env says.
    assert (
        info['final_info']['forward_distance'][i] == last[4]['forward_distance']
    )
    np.testing.assert_array_equal(observations[i], env.reset()[0])
  envs.close()


def test_a_fall_terminates_and_the_time_limit_truncates():
  envs = _vector('FlatWalk-v0', 2, action_space='joints', time_limit=1.0)
  envs.reset(seed=0)
  actions = np.stack(
      [
          envs.single_action_space.high,
          0.5 * (envs.single_action_space.low + envs.single_action_space.high),
      ]
  )
  terminated_at = None
  for step in range(100):
    _, _, terminated, truncated, info = envs.step(actions)
    if terminated[0] and terminated_at is None:
      terminated_at = step
      assert info['termination'][0] in (
          'low_body',
          'roll',
          'pitch',
          'yaw',
          'self_collision',
      )
    assert not terminated[1]
  assert terminated_at is not None and terminated_at < 99
  assert truncated[1] and info['termination'][1] == 'time_limit'
  envs.close()


@pytest.mark.parametrize('action_space', ['cpg', 'joints'])
def test_a_diverging_row_terminates_named_and_the_others_walk_on(action_space):
  envs = _vector('FlatWalk-v0', 2, action_space=action_space, num_threads=1)
  envs.reset(seed=0)
  batch = envs.unwrapped._engine._batch
  models = [batch.get_model(i) for i in range(2)]
  faults.absurd_servos(models[0])
  batch.set_models(models)
  actions = (
      np.zeros((2, 7))
      if action_space == 'cpg'
      else np.tile(envs.unwrapped._engine.standing_joint_angles, (2, 1))
  )
  for _ in range(20):
    observations, rewards, terminated, _, info = envs.step(
        actions.astype(np.float32)
    )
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


def _steps(envs, actions, count):
  return [envs.step(actions) for _ in range(count)]


def _assert_rows_equal(results, others, rows):
  for ours, theirs in zip(results, others, strict=True):
    for a, b in zip(ours[:4], theirs[:4]):
      np.testing.assert_array_equal(np.asarray(a)[rows], np.asarray(b)[rows])
    np.testing.assert_array_equal(
        ours[4]['forward_distance'][rows], theirs[4]['forward_distance'][rows]
    )


def test_a_masked_reset_restarts_its_rows_and_leaves_the_others():
  mask = [np.False_, np.True_, np.False_]
  n, seed = 3, 30
  kwargs = dict(time_limit=2.0)
  envs = _vector('RoughWalk-v0', n, **kwargs)
  reference = _vector('RoughWalk-v0', n, **kwargs)  # Never masked.
  single = gymnasium.make('hexapod_suite.gym_envs:RoughWalk-v0', **kwargs)
  actions = (
      np.random.default_rng(1)
      .uniform(-1, 1, envs.action_space.shape)
      .astype(np.float32)
  )
  envs.reset(seed=seed)
  reference.reset(seed=seed)
  before = _steps(envs, actions, 6)
  _assert_rows_equal(before, _steps(reference, actions, 6), slice(None))
  # All False changes nothing: the current observations, the same episodes.
  for nothing in ([False] * n, np.zeros(n, bool)):
    observations, info = envs.reset(
        seed=[7] * n, options={'reset_mask': nothing}
    )
    np.testing.assert_array_equal(observations, before[-1][0])
    assert info == {}
  observations, _ = envs.reset(
      seed=[None, seed + 50, None], options={'reset_mask': mask}
  )
  np.testing.assert_array_equal(observations[[0, 2]], before[-1][0][[0, 2]])
  np.testing.assert_array_equal(
      observations[1], single.reset(seed=seed + 50)[0]
  )
  after, unmasked = _steps(envs, actions, 8), _steps(reference, actions, 8)
  # Rows 0 and 2 walk on in their episodes (steps, distance) as if unmasked.
  _assert_rows_equal(after, unmasked, [0, 2])
  assert not np.array_equal(after[-1][0][1], unmasked[-1][0][1])
  for result in after:  # Row 1 is a fresh environment of its seed.
    alone = single.step(actions[1])
    np.testing.assert_array_equal(result[0][1], alone[0])
    assert result[1][1] == alone[1]
    assert result[4]['forward_distance'][1] == alone[4]['forward_distance']
  for env in (envs, reference, single):
    env.close()


def _walked(observations, env, steps=5):
  """A reset's observation, then those of `steps` standing CPG steps (the
  first observation is the same on every terrain)."""
  actions = np.zeros(env.action_space.shape, np.float32)
  return np.stack([observations] + [env.step(actions)[0] for _ in range(steps)])


def test_a_reset_without_a_seed_continues_each_rows_stream():
  n, seed = 2, 40
  envs = _vector('RoughWalk-v0', n, time_limit=1.0)
  singles = [
      gymnasium.make('hexapod_suite.gym_envs:RoughWalk-v0', time_limit=1.0)
      for _ in range(n)
  ]
  envs.reset(seed=np.int64(seed))  # A numpy int is an int seed.
  for i, env in enumerate(singles):
    env.reset(seed=seed + i)
  masked = _walked(envs.reset(options={'reset_mask': [False, True]})[0], envs)
  np.testing.assert_array_equal(
      masked[:, 1], _walked(singles[1].reset()[0], singles[1])
  )
  again = _walked(envs.reset()[0], envs)
  for i, env in enumerate(singles):
    np.testing.assert_array_equal(again[:, i], _walked(env.reset()[0], env))
  # Row 1's third episode, not its first again.
  assert not np.array_equal(
      again[:, 1], _walked(singles[1].reset(seed=seed + 1)[0], singles[1])
  )
  envs.close()


def test_the_first_reset_starts_every_row():
  envs = _vector('RoughWalk-v0', 3)
  for mask in ([True, False, False], np.zeros(3, bool)):
    with pytest.raises(ValueError, match='first reset must be all True'):
      envs.reset(seed=0, options={'reset_mask': mask})
  with pytest.raises(RuntimeError, match='reset'):
    envs.step(np.zeros((3, 7)))
  walked = _walked(
      envs.reset(seed=0, options={'reset_mask': np.ones(3, bool)})[0], envs
  )
  single = gymnasium.make('hexapod_suite.gym_envs:RoughWalk-v0')
  np.testing.assert_array_equal(
      walked[:, 2], _walked(single.reset(seed=2)[0], single)
  )
  envs.close()


def _walking(envs):
  """Three steps into episodes of seed 3; the observations and torsos."""
  envs.reset(seed=3)
  _walked(envs.reset(seed=3)[0], envs, steps=3)
  return envs.reset(options={'reset_mask': [False] * envs.num_envs})[0], (
      envs.unwrapped.engine.torso_positions.copy()
  )


def _assert_untouched(envs, walking):
  observations, torsos = walking
  np.testing.assert_array_equal(
      envs.reset(options={'reset_mask': [False] * envs.num_envs})[0],
      observations,
  )
  np.testing.assert_array_equal(envs.unwrapped.engine.torso_positions, torsos)


@pytest.fixture(name='envs', scope='module')
def _envs():
  envs = _vector('RoughWalk-v0', 3)
  yield envs
  envs.close()


@pytest.mark.parametrize(
    'mask',
    [
        [True],
        [2],
        [0, 1, 2],
        np.array([1, 0, 1]),
        [1, 0, 1],
        [True, 1, False],
        np.ones(4, bool),
        np.ones((1, 3), bool),
        np.array([True, False, True], object),
        np.array(True),
        'TFT',
        None,
        (b for b in [True, False, True]),
        {0: True, 1: False, 2: True},
    ],
)
def test_a_mask_that_is_not_num_envs_bools_is_refused(envs, mask):
  walking = _walking(envs)
  with pytest.raises(ValueError, match=r"reset_mask'\] must be 3 bools"):
    envs.reset(seed=[1, 2, 3], options={'reset_mask': mask})
  _assert_untouched(envs, walking)


@pytest.mark.parametrize(
    'seed, error, words',
    [
        (-1, ValueError, r'seed=-1\) must be in \[0, 4294967293\]'),
        (2**32 - 2, ValueError, r'must be in \[0, 4294967293\]'),
        ([0, -5, 1], ValueError, 'environment 1 seed -5'),
        ([0, 1, 2**32], ValueError, 'environment 2 seed 4294967296'),
        ([1, 2], ValueError, 'one seed'),
        ([1, 2, 3, 4], ValueError, 'one seed'),
        (np.zeros((3, 1), int), ValueError, 'one seed'),
        (np.array(5.0), ValueError, 'one seed'),
        (1.5, TypeError, 'one seed'),
        ('abc', TypeError, 'one seed'),
        (True, TypeError, 'one seed'),
        ([0, 1.0, 2], TypeError, 'one seed'),
        ([0, True, 2], TypeError, 'one seed'),
        ([[0], [1], [2]], TypeError, 'one seed'),
    ],
)
def test_a_bad_seed_is_refused_before_anything_resets(envs, seed, error, words):
  fresh = _vector('RoughWalk-v0', 3)
  with pytest.raises(error, match=words):
    fresh.reset(seed=seed)
  with pytest.raises(RuntimeError, match='reset'):
    fresh.step(np.zeros((3, 7)))
  fresh.close()
  walking = _walking(envs)
  with pytest.raises(error, match=words):
    envs.reset(seed=seed)
  with pytest.raises(error, match=words):
    envs.reset(seed=seed, options={'reset_mask': [True, False, True]})
  _assert_untouched(envs, walking)


def test_seeds_at_the_ends_of_the_range_and_of_numpy_types_are_taken(envs):
  single = gymnasium.make('hexapod_suite.gym_envs:RoughWalk-v0')
  top = 2**32 - 1
  first, last = (_walked(single.reset(seed=s)[0], single) for s in (0, top))
  walked = _walked(envs.reset(seed=top - 2)[0], envs)
  np.testing.assert_array_equal(walked[:, 2], last)
  for seeds in (
      [np.uint32(top), np.int64(0), None],
      np.array([top, 0, 9], np.uint64),
      (top, 0, 9),
  ):
    walked = _walked(envs.reset(seed=seeds)[0], envs)
    np.testing.assert_array_equal(walked[:, 0], last)
    np.testing.assert_array_equal(walked[:, 1], first)
  single.close()


def test_options_and_num_envs_are_checked(envs):
  with pytest.raises(TypeError, match='options'):
    envs.reset(seed=0, options=[('reset_mask', [True, True, True])])
  options = {'reset_mask': np.array([True, True, True])}
  envs.reset(seed=0, options=options)
  assert 'reset_mask' in options  # The caller's dict is left as it was.
  for num_envs, error in (
      (0, ValueError),
      (-2, ValueError),
      (2.0, TypeError),
      (True, TypeError),
  ):
    with pytest.raises(error, match='num_envs'):
      gym_vector.HexapodVectorEnv(num_envs, task='flat_walk')
