"""Property-based fuzzing (Hypothesis) of what a user hands the suite.

`suite.load`'s keyword arguments, terrain arrays and functions, actions, and
the Gymnasium environments' options, seeds and reset masks: every input
either works, with finite observations and rewards over a few steps, or is
refused with a ValueError or TypeError that the suite raises itself, by a
`raise` statement in a hexapod_suite module (`_assert_ours`), so never
numpy's, MuJoCo's or Python's own words. Nothing else may happen.

Deterministic: `derandomize=True` draws the same examples on every run
(seeded by each test's own code), and `database=None` keeps none between
runs, so CI sees what a laptop sees. A segmentation fault (what heights of
1e308 gave before terrain.MAX_ABS_HEIGHT) ends the xdist worker that runs
it, which `pytest -n` reports as that test's failure.
"""

import functools
import itertools
import math
import os
import traceback
import warnings

from dm_control import composer
from dm_control.composer.variation import distributions
import gymnasium
from hypothesis import HealthCheck
from hypothesis import currently_in_test_context
from hypothesis import event
from hypothesis import given
from hypothesis import settings
from hypothesis import strategies as st
import numpy as np
import pytest

import hexapod_suite
from hexapod_suite import gym_envs
from hexapod_suite import rewards
from hexapod_suite import suite

# Real processes, training runs or long episodes: not in `-m "not slow"`.
pytestmark = pytest.mark.slow

_PACKAGE = os.path.dirname(os.path.abspath(hexapod_suite.__file__)) + os.sep


def _fuzz(max_examples: int):
  """Hypothesis settings: bounded, deterministic, no deadline (a first
  environment compiles)."""
  return settings(
      max_examples=max_examples,
      deadline=None,
      derandomize=True,
      database=None,
      print_blob=False,
      suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
  )


def _assert_ours(error: BaseException) -> None:
  """The error is a ValueError or TypeError raised by the suite's own
  `raise` statement: one of its messages."""
  assert isinstance(error, (ValueError, TypeError)), repr(error)
  frame = traceback.extract_tb(error.__traceback__)[-1]
  assert frame.filename.startswith(
      _PACKAGE
  ), f'{error!r} came from {frame.filename}:{frame.lineno}'
  assert frame.line.startswith(
      'raise '
  ), f'{error!r} came from {frame.filename}:{frame.lineno}: {frame.line}'


def _attempt(call):
  """call()'s result, or None if it was refused in the suite's words."""
  try:
    with warnings.catch_warnings():
      # numpy's casts of the fuzzed values warn; the suite must still refuse.
      warnings.simplefilter('ignore', RuntimeWarning)
      result = call()
  except Exception as error:  # noqa: BLE001
    _assert_ours(error)
    _event(f'refused: {type(error).__name__}')
    return None
  _event('taken')
  return result


def _event(name: str) -> None:
  """Counts outcomes (pytest --hypothesis-show-statistics)."""
  if currently_in_test_context():
    event(name)


def _assert_finite_time_step(time_step) -> None:
  for key, value in time_step.observation.items():
    assert np.isfinite(value).all(), (key, value)
  if not time_step.first():
    assert math.isfinite(time_step.reward), time_step.reward
    assert math.isfinite(time_step.discount), time_step.discount


def _hold(env) -> np.ndarray:
  """The action that holds the gait (CPG) or the standing pose (joints)."""
  spec = env.action_spec()
  if spec.shape == (18,):
    return env.task.walker.standing_joint_angles
  return np.zeros(spec.shape)


def _walk(env, episodes: int = 1, steps: int = 2) -> None:
  """A few finite steps of a few episodes (an episode of one step ends,
  and the next step starts another); then closes `env`. A reset may refuse
  a terrain the walker cannot stand on (`tasks.PlacementError`); a step of
  the holding action may refuse nothing."""
  try:
    for _ in range(episodes):
      time_step = _attempt(env.reset)
      if time_step is None:
        return
      _assert_finite_time_step(time_step)
      for _ in range(steps):
        _assert_finite_time_step(env.step(_hold(env)))
  finally:
    env.close()


# Values that are wrong for most arguments, of every kind.
_ODD = st.one_of(
    st.sampled_from(
        [
            0,
            -1,
            -0.0,
            0.5,
            1e-300,
            1e308,
            -1e308,
            float('nan'),
            float('inf'),
            -float('inf'),
            10**400,
            -(10**400),
            True,
            False,
            None,
            '',
            '1',
            'nan',
            b'1',
            1j,
            [],
            [1.0],
            (0.5, 'wave'),
            {},
            {'a': 1},
            np.array([1.0]),
            np.array(0.5),
            np.float32(2.0),
            np.int64(3),
            np.bool_(True),
            np.nan,
            np.random.RandomState,
            object,
        ]
    ),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(),
)


def _mostly(valid, odd=_ODD):
  """`valid`'s values three times in four, else `odd`'s. (st.one_of would
  not do: Hypothesis draws new values, and a branch of a few is soon
  exhausted.)"""
  return st.integers(0, 3).flatmap(lambda k: odd if k == 3 else valid)


def _kwargs(valid: dict, edges: dict):
  """Valid keyword arguments, a few of them (often none) replaced by values
  on or past their bounds (`edges`) or by odd ones."""

  @st.composite
  def build(draw):
    kwargs = draw(st.fixed_dictionaries({}, optional=valid))
    for name in draw(
        st.lists(st.sampled_from(sorted(valid)), max_size=2, unique=True)
    ):
      kwargs[name] = draw(st.one_of(edges.get(name, _ODD), _ODD))
    return kwargs

  return build()


_GAITS = st.sampled_from(['tripod', 'tetrapod', 'wave'])
# Times of a gait schedule: of different control steps, when unique.
_TIMES = st.integers(0, 5).map(lambda step: step * 0.01)
_COMMON = {
    'time_limit': st.one_of(
        st.floats(0.001, 0.05), st.sampled_from([np.float32(0.02), np.int64(1)])
    ),
    'random': st.one_of(
        st.none(),
        st.integers(0, 2**32 - 1),
        st.builds(np.random.RandomState, st.integers(0, 9)),
        st.builds(np.uint32, st.integers(0, 9)),
    ),
    'action_space': st.sampled_from(['cpg', 'joints']),
    'gait': _GAITS,
    'phase_observation': st.booleans(),
    'gait_schedule': st.lists(
        st.tuples(_TIMES, _GAITS), max_size=3, unique_by=lambda entry: entry[0]
    ).map(lambda entries: tuple(sorted(entries))),
    'reward_config': st.just(rewards.RewardConfig()),
    'limits': st.builds(
        rewards.TerminationLimits, max_distance=st.floats(0.001, 10)
    ),
}
_COMMON_EDGES = {
    'time_limit': st.sampled_from(
        [0.0, -0.0, 1e-9, 3600.0, 3600.001, 1e9, float('inf'), 10**400]
    ),
    'random': st.sampled_from([-1, 2**32, 2**64, 1.0, True]),
    'action_space': st.one_of(st.text(max_size=4), st.just(['cpg'])),
    'gait': st.one_of(st.text(max_size=4), st.just(['tripod'])),
    'gait_schedule': st.lists(
        st.tuples(st.one_of(_TIMES, _ODD), st.one_of(_GAITS, _ODD)), max_size=3
    ),
}
_TERRAIN = {
    'terrain_size': st.one_of(st.floats(1.0, 3.0), st.just(np.float32(2.0))),
    'max_height': st.floats(0, 0.1),
    'bump_size': st.floats(0.025, 1.0),
}
_FAMILY = {
    'terrain': st.sampled_from(
        ['rugged', 'steps', 'stairs', 'slopes', 'mixed']
    ),
    'difficulty': st.one_of(
        st.floats(0, 1),
        st.just(np.array(0.5)),
        st.just(distributions.Uniform(0, 1)),
    ),
    'terrain_size': _TERRAIN['terrain_size'],
    'terrain_spacing': st.floats(0.02, 0.2),
}
_TERRAIN_EDGES = {
    'terrain_size': st.sampled_from([0.5, 0.999, 51.2, 51.3, 1e7, 1e308]),
    'terrain_spacing': st.sampled_from([0.0, -0.025, 1e-300, 0.3, 1e308]),
    'max_height': st.sampled_from([-0.01, 100.0, 100.1, 1e308]),
    'bump_size': st.sampled_from([0.0, 1e-3, 1e-300, 5.0, 1e308]),
    'difficulty': st.sampled_from(
        [-1e-9, 1.0000001, '0.5', distributions.Uniform(1, 2)]
    ),
    'terrain': st.one_of(st.text(max_size=6), st.just(['rugged'])),
}
_ENVIRONMENT_KWARGS = _mostly(
    st.one_of(
        st.none(),
        _kwargs(
            {
                'strip_singleton_obs_buffer_dim': st.booleans(),
                'fixed_initial_state': st.booleans(),
                'legacy_step': st.booleans(),
                'recompile_mjcf_every_episode': st.booleans(),
                'max_reset_attempts': st.integers(1, 3),
                'delayed_observation_padding': st.sampled_from(
                    list(composer.ObservationPadding)
                ),
            },
            {'max_reset_attempts': st.integers(-2, 0)},
        ),
    )
)


def _task_kwargs(task: str):
  valid = dict(
      _COMMON,
      **{'rough_walk': _TERRAIN, 'flat_walk': {}, 'terrain_walk': _FAMILY}[
          task
      ],
  )
  return _kwargs(valid, dict(_COMMON_EDGES, **_TERRAIN_EDGES))


_TASKS = st.sampled_from(['rough_walk', 'flat_walk', 'terrain_walk'])
_LOADS = _mostly(
    _TASKS.flatmap(lambda task: st.tuples(st.just(task), _task_kwargs(task))),
    # Names the task does not take.
    st.tuples(
        st.sampled_from(['flat_walk', 'rough_walk']),
        st.sampled_from([{'roughness': 0.1}, {'terrain_size': 2.0}]),
    ),
)


@_fuzz(max_examples=75)
@given(load=_LOADS, environment_kwargs=_ENVIRONMENT_KWARGS)
def test_load_works_or_refuses_in_our_words(load, environment_kwargs):
  task, task_kwargs = load
  env = _attempt(
      lambda: suite.load(
          suite.DOMAIN,
          task,
          task_kwargs=task_kwargs,
          environment_kwargs=environment_kwargs,
      )
  )
  if env is not None:
    _walk(env, episodes=2)


@_fuzz(max_examples=25)
@given(
    arguments=st.one_of(
        st.tuples(_ODD, st.just('flat_walk'), st.none()),
        st.tuples(st.just('hexapod'), _ODD, st.none()),
        st.tuples(
            st.just('hexapod'),
            st.just('flat_walk'),
            st.one_of(
                _ODD, st.dictionaries(_ODD, st.just(0), min_size=1, max_size=1)
            ),
        ),
    )
)
def test_load_of_odd_names_refuses_in_our_words(arguments):
  domain, task, task_kwargs = arguments
  env = _attempt(lambda: suite.load(domain, task, task_kwargs=task_kwargs))
  if env is not None:
    env.close()


# Heights: a pattern of a magnitude, some samples replaced by special values,
# as one of many dtypes, or as nested lists; mostly ground to walk on.
_MAGNITUDES = _mostly(
    st.sampled_from([0.0, 0.01, 0.03]),
    st.sampled_from([1.0, 100.0, 100.5, 1e6, 1e308]),
)
_SPECIAL = st.sampled_from(
    [np.nan, np.inf, -np.inf, 1e308, -1e308, 5e-324, 100.0, -100.0]
)
_DTYPES = _mostly(
    st.sampled_from([np.float64, np.float32, np.int16]),
    st.sampled_from(
        [np.float16, np.uint8, np.bool_, np.complex128, object, 'U8']
    ),
)
_SHAPES = _mostly(
    st.tuples(st.integers(21, 45), st.integers(21, 45)),
    st.lists(st.integers(0, 25), max_size=3).map(tuple),
)


@st.composite
def _heights(draw, shape=None):
  shape = draw(_SHAPES) if shape is None else shape
  pattern = draw(st.sampled_from(['uniform', 'ramp', 'flat', 'alternating']))
  magnitude = draw(_MAGNITUDES)
  rng = np.random.default_rng(draw(st.integers(0, 2**16)))
  with np.errstate(all='ignore'):
    if pattern == 'uniform':
      heights = rng.uniform(-1, 1, shape) * magnitude
    elif pattern == 'alternating':
      heights = (
          np.where(np.indices(shape).sum(axis=0) % 2 == 0, 1.0, -1.0)
          * magnitude
          if shape
          else np.array(magnitude)
      )
    elif pattern == 'ramp':
      heights = np.linspace(-magnitude, magnitude, int(np.prod(shape))).reshape(
          shape
      )
    else:
      heights = np.full(shape, magnitude)
    if heights.size and draw(st.integers(0, 3)) == 3:
      for _ in range(draw(st.integers(1, 3))):
        heights.flat[draw(st.integers(0, heights.size - 1))] = draw(_SPECIAL)
    heights = heights.astype(draw(_DTYPES))
  if draw(st.integers(0, 5)) == 5:
    heights = heights.tolist()
  return heights


_SPACINGS = _mostly(st.sampled_from([0.05, 0.07]))


@_fuzz(max_examples=50)
@given(heights=_heights(), spacing=_SPACINGS)
def test_terrain_arrays_work_or_are_refused_in_our_words(heights, spacing):
  env = _attempt(
      lambda: suite.load(
          suite.DOMAIN,
          'terrain_walk',
          task_kwargs={
              'terrain': heights,
              'terrain_spacing': spacing,
              'random': 0,
          },
      )
  )
  if env is not None:
    _walk(env)


class _Failure(Exception):
  """What a user's terrain function may raise."""


@st.composite
def _terrain_functions(draw):
  """A function whose first call (sizing the heightfield) and later calls
  (episodes) return heights, odd values or raise."""
  shape = draw(st.sampled_from([(41, 41), (30, 45)]))

  def outcome():
    kind = draw(
        st.sampled_from(['heights', 'heights', 'heights', 'odd', 'raise'])
    )
    if kind == 'heights':
      return draw(_mostly(_heights(shape=shape), _heights()))
    if kind == 'odd':
      return draw(_ODD)
    return draw(
        st.sampled_from(
            [
                _Failure('boom'),
                ZeroDivisionError(),
                KeyError('k'),
                MemoryError(),
                RecursionError(),
            ]
        )
    )

  first, later = outcome(), outcome()
  calls = itertools.count()

  def terrain(random_state, difficulty):
    value = first if next(calls) == 0 else later
    if isinstance(value, BaseException):
      raise value
    if isinstance(value, np.ndarray):
      # A draw of its own (a caller may keep it), scaled by the difficulty.
      return value * difficulty if value.dtype.kind == 'f' else value.copy()
    return value

  arity = draw(st.sampled_from([2, 2, 2, 0]))
  return terrain if arity == 2 else (lambda: terrain(None, 1.0))


@_fuzz(max_examples=40)
@given(
    terrain=_terrain_functions(), difficulty=st.sampled_from([0.0, 0.5, 1.0])
)
def test_terrain_functions_work_or_are_refused_in_our_words(
    terrain, difficulty
):
  env = _attempt(
      lambda: suite.load(
          suite.DOMAIN,
          'terrain_walk',
          task_kwargs={
              'terrain': terrain,
              'terrain_spacing': 0.05,
              'difficulty': difficulty,
              'random': 0,
          },
      )
  )
  if env is not None:
    _walk(env, episodes=2)


# Actions: any floats, of the right shape mostly, or of another.
# What an action's values are drawn from: mostly finite ones (huge ones
# too), else any float (NaN, inf), complex numbers or strings.
_ACTION_VALUES = _mostly(
    st.just(
        st.one_of(
            st.floats(-2, 2),
            st.floats(allow_nan=False, allow_infinity=False),
            st.sampled_from([1.7e308, -1.7e308, 5e-324]),
        )
    ),
    st.just(
        st.one_of(
            st.floats(allow_nan=True, allow_infinity=True),
            st.complex_numbers(max_magnitude=2),
            st.text(max_size=2),
        )
    ),
)


def _actions(shape):
  """Arrays of floats of `shape` mostly, else of another shape."""
  wrong = st.lists(st.integers(0, 8), max_size=3).map(tuple)
  return _mostly(st.just(shape), wrong).flatmap(
      lambda s: _ACTION_VALUES.flatmap(
          lambda values: st.lists(
              values, min_size=int(np.prod(s)), max_size=int(np.prod(s))
          ).map(lambda drawn: np.array(drawn).reshape(s))
      )
  )


@functools.cache
def _environment(action_space: str):
  return suite.load(
      suite.DOMAIN,
      'terrain_walk',
      task_kwargs={
          'terrain': 'rugged',
          'terrain_size': 2.0,
          'random': 0,
          'action_space': action_space,
      },
  )


@pytest.mark.parametrize('action_space, size', [('cpg', 7), ('joints', 18)])
def test_actions_are_taken_or_refused_in_our_words(action_space, size):

  @_fuzz(max_examples=40)
  @given(actions=st.lists(_actions((size,)), min_size=1, max_size=3))
  def check(actions):
    env = _environment(action_space)
    _assert_finite_time_step(env.reset())
    for action in actions:
      time_step = _attempt(lambda a=action: env.step(a))
      if time_step is not None:
        _assert_finite_time_step(time_step)
    # A refused action leaves the environment as it was: it steps on.
    _assert_finite_time_step(env.step(_hold(env)))

  check()


# Gymnasium: options, seeds and actions of `gymnasium.make`'s environment.
_GYM_OPTIONS = st.fixed_dictionaries(
    {},
    optional={
        'action_space': st.sampled_from(['cpg', 'joints']),
        'normalized_actions': _mostly(st.booleans()),
        'action_time_constant': _mostly(st.floats(0, 0.2)),
        'render_mode': _mostly(st.none()),
    },
)
_SEEDS = _mostly(
    st.one_of(st.none(), st.integers(0, 2**32 - 1)),
    st.one_of(
        st.integers(-(2**40), 2**40), st.integers(2**32 - 3, 2**32 + 3), _ODD
    ),
)


@_fuzz(max_examples=30)
@given(options=_GYM_OPTIONS, seed=_SEEDS, data=st.data())
def test_gym_environment_works_or_refuses_in_our_words(options, seed, data):
  env = _attempt(lambda: gym_envs.HexapodEnv('flat_walk', **options))
  if env is None:
    return
  try:
    reset = _attempt(lambda: env.reset(seed=seed))
    if reset is None:
      reset = env.reset(seed=0)
    assert np.isfinite(reset[0]).all()
    for action in data.draw(
        st.lists(_actions(env.action_space.shape), min_size=1, max_size=3)
    ):
      result = _attempt(lambda a=action: env.step(a))
      if result is not None:
        observation, reward = result[:2]
        assert np.isfinite(observation).all() and math.isfinite(reward)
    # Whatever came before, the hold action steps on.
    observation, reward = env.step(np.zeros(env.action_space.shape))[:2]
    assert np.isfinite(observation).all() and math.isfinite(reward)
  finally:
    env.close()


@pytest.mark.parametrize(
    'kwargs, error, message',
    [
        (
            {'action_time_constant': float('nan')},
            ValueError,
            'action_time_constant must be non-negative',
        ),
        (
            {'action_time_constant': float('inf')},
            ValueError,
            'action_time_constant must be non-negative',
        ),
        (
            {'action_time_constant': '0.05'},
            TypeError,
            'action_time_constant must be a real number',
        ),
        (
            {'normalized_actions': 'yes', 'action_space': 'joints'},
            TypeError,
            'normalized_actions must be a bool',
        ),
        (
            {'render_mode': np.array(['rgb_array'])},
            ValueError,
            'render_mode must be None',
        ),
    ],
)
def test_bad_gym_options_are_refused(kwargs, error, message):
  with pytest.raises(error, match=message):
    gym_envs.HexapodEnv('flat_walk', **kwargs)


@pytest.mark.parametrize(
    'seed, error, message',
    [
        (-1, ValueError, 'seed must be a seed in \\[0, 2\\*\\*32\\)'),
        (2**32, ValueError, 'seed must be a seed'),
        (True, TypeError, 'seed must be None, an int seed, got True'),
        (np.random.RandomState(0), TypeError, 'seed must be None, an int seed'),
    ],
)
def test_bad_gym_seeds_are_refused_and_numpy_ints_taken(seed, error, message):
  env = gym_envs.HexapodEnv('flat_walk')
  with pytest.raises(error, match=message):
    env.reset(seed=seed)
  first, _ = env.reset(seed=np.int64(3))
  again, _ = env.reset(seed=3)
  np.testing.assert_array_equal(first, again)
  env.close()


@pytest.mark.parametrize('action_space', ['cpg', 'joints'])
def test_huge_finite_actions_do_not_overflow_the_action_filter(action_space):
  # 1.7e308 after -1.7e308 overflowed the low-pass to inf, and every later
  # action of the episode was NaN (refused: the environment was stuck).
  env = gym_envs.HexapodEnv(
      'flat_walk', action_space=action_space, action_time_constant=0.01
  )
  env.reset(seed=0)
  huge = np.full(env.action_space.shape, 1.7e308)
  for action in (huge, -huge, np.zeros_like(huge)):
    observation, reward = env.step(action)[:2]
    assert np.isfinite(observation).all() and math.isfinite(reward)
  env.close()


# The vector environment (gym_vector, on the batched engine): seeds, reset
# masks and actions, in sequence.
_NUM_ENVS = 3


@functools.cache
def _vector_environment():
  return gymnasium.make_vec(
      'hexapod_suite.gym_envs:FlatWalk-v0',
      num_envs=_NUM_ENVS,
      vectorization_mode='vector_entry_point',
      num_threads=1,
  )


def _is_mask(mask) -> bool:
  """Whether `mask` is what reset_mask must be: num_envs bools."""
  if isinstance(mask, np.ndarray):
    return mask.dtype == np.bool_ and mask.shape == (_NUM_ENVS,)
  return (
      isinstance(mask, (list, tuple))
      and len(mask) == _NUM_ENVS
      and all(isinstance(b, (bool, np.bool_)) for b in mask)
  )


_BOOLS = st.lists(st.booleans(), min_size=_NUM_ENVS, max_size=_NUM_ENVS)
_MASKS = _mostly(
    st.one_of(_BOOLS, _BOOLS.map(np.array)),
    st.one_of(
        st.lists(st.booleans(), max_size=5),
        st.lists(st.integers(-1, 3), max_size=4),
        st.lists(st.integers(0, 1), min_size=_NUM_ENVS, max_size=_NUM_ENVS).map(
            np.array
        ),
        _ODD,
    ),
)
_VECTOR_SEEDS = st.one_of(
    _SEEDS,
    st.lists(
        _mostly(
            st.one_of(st.none(), st.integers(0, 2**31)), st.integers(-3, 2**33)
        ),
        min_size=_NUM_ENVS - 1,
        max_size=_NUM_ENVS + 1,
    ),
)
_OPERATIONS = st.lists(
    st.one_of(
        st.tuples(
            st.just('reset'),
            _VECTOR_SEEDS,
            st.one_of(st.none(), _MASKS.map(lambda mask: {'reset_mask': mask})),
        ),
        st.tuples(st.just('step'), _actions((_NUM_ENVS, 7))),
    ),
    min_size=1,
    max_size=4,
)


@_fuzz(max_examples=30)
@given(operations=_OPERATIONS)
def test_vector_environment_works_or_refuses_in_our_words(operations):
  envs = _vector_environment()
  # Every example starts from a full reset (the first reset of all is the
  # first of the environment: it must start every row).
  observations, _ = envs.reset(seed=0)
  for operation in operations:
    if operation[0] == 'reset':
      _, seed, options = operation
      mask = None if options is None else options['reset_mask']
      result = _attempt(lambda s=seed, o=options: envs.reset(seed=s, options=o))
      if mask is not None and not _is_mask(mask):
        assert result is None, f'reset_mask {mask!r} was taken'
      if result is None:
        continue
      assert np.isfinite(result[0]).all()
      if mask is not None:
        kept = ~np.asarray(mask, bool)
        np.testing.assert_array_equal(result[0][kept], observations[kept])
      observations = result[0]
    else:
      result = _attempt(lambda a=operation[1]: envs.step(a))
      if result is None:
        continue
      observations, reward = result[:2]
      assert np.isfinite(observations).all() and np.isfinite(reward).all()
      # Every row has an episode: none is left at reward 0.
      assert (reward != 0).all(), reward
  observations, reward = envs.step(np.zeros((_NUM_ENVS, 7)))[:2]
  assert np.isfinite(observations).all() and (reward != 0).all()


def test_a_first_reset_starts_every_vector_environment():
  envs = gymnasium.make_vec(
      'hexapod_suite.gym_envs:FlatWalk-v0',
      num_envs=_NUM_ENVS,
      vectorization_mode='vector_entry_point',
      num_threads=1,
  )
  try:
    masks = [np.array([True, False, False]), [True, True, True]]
    for mask in masks:
      result = _attempt(
          lambda m=mask: envs.reset(seed=0, options={'reset_mask': m})
      )
      if result is not None:
        break
    reward = envs.step(np.zeros((_NUM_ENVS, 7)))[1]
    assert (reward != 0).all(), reward
  finally:
    envs.close()
