"""`load` for the hexapod domain, with dm_control.suite's signature.

dm_control has no registry for outside domains, so the suite ships its own:

    from hexapod_suite import suite
    env = suite.load('hexapod', 'rough_walk', task_kwargs={'random': 0})
"""

import inspect
import numbers
from typing import Any, Callable, Mapping, Optional, Sequence

from dm_control import composer
from dm_control.composer import variation
import dm_env
import numpy as np

from hexapod_suite import cpg
from hexapod_suite import damage as damage_module
from hexapod_suite import gait_schedules
from hexapod_suite import randomization as randomization_module
from hexapod_suite import rewards
from hexapod_suite import tasks
from hexapod_suite import terrain as terrain_module
from hexapod_suite import terrain_families
from hexapod_suite import walker
from hexapod_suite import wrappers

DOMAIN = 'hexapod'

_ERR_DOMAIN = 'Unknown domain {name!r}; the only domain is {valid!r}.'
_ERR_TASK = 'Unknown task {name!r} of domain {domain!r}; valid tasks: {valid}.'
_ERR_KWARGS = 'Unknown {what} {names} for {task!r}; valid: {valid}.'
_ERR_ACTION_SPACE = 'Unknown action_space {name!r}; valid: {valid}.'
_ERR_PHASES = (
    "phase_observation needs action_space='cpg': only the CPG "
    'action space has oscillators.'
)
_ERR_SCHEDULE = (
    "gait_schedule needs action_space='cpg': only the CPG "
    'action space has gaits.'
)
_ERR_REFLEX = (
    "damage_reflex needs action_space='cpg': the reflex changes the gait."
)
_ERR_STRING = '{name} must be a string, got {value!r}.'
_ERR_BOOL = '{name} must be a bool, got {value!r}.'
_ERR_POSITIVE_INT = '{name} must be a positive int, got {value!r}.'
_ERR_PADDING = (
    'delayed_observation_padding must be a '
    'composer.ObservationPadding, got {value!r}.'
)
_ERR_SCHEDULE_TYPE = (
    'gait_schedule must be a list or tuple of (time s, '
    'gait name) pairs, got {value!r}.'
)
_ERR_CONFIG = '{name} must be a rewards.{kind}, got {value!r}.'
_ERR_MAPPING = (
    '{name} must be a mapping of keyword arguments (names to '
    'values), got {value!r}.'
)
_ERR_SEED_TYPE = '{name} must be None, an int seed{state}, got ' '{value!r}.'
_ERR_SEED = '{name} must be a seed in [0, 2**32), got {value!r}.'
_ERR_TERRAIN_FUNCTION = (
    'The terrain function {function!r} raised {error!r} '
    'at difficulty {difficulty!r}.'
)
_SEED_LIMIT = 2**32  # numpy's RandomState takes seeds below it.
ACTION_SPACES = ('cpg', 'joints')
# What every environment of the suite asks of `composer.Environment`: the
# MJCF compiled once (a new terrain needs no recompilation), observations
# without Composer's buffer axis of length 1.
# A simulation that diverges ends its episode (the task's termination is
# `diverged`, the discount 0) instead of raising out of step().
COMPOSER_OPTIONS = {
    'recompile_mjcf_every_episode': False,
    'strip_singleton_obs_buffer_dim': True,
    'raise_exception_on_physics_error': False,
}
# Set by `load` itself, so not accepted in environment_kwargs; n_sub_steps
# too: the task counts its time limit in its own control steps.
_RESERVED_ENVIRONMENT_KWARGS = (
    'task',
    'time_limit',
    'random_state',
    'n_sub_steps',
)
# environment_kwargs that are switches, and those that count.
_BOOL_ENVIRONMENT_KWARGS = (
    'raise_exception_on_physics_error',
    'strip_singleton_obs_buffer_dim',
    'recompile_mjcf_every_episode',
    'fixed_initial_state',
    'legacy_step',
)
_COUNT_ENVIRONMENT_KWARGS = ('max_reset_attempts',)


def rough_walk(
    time_limit: float = tasks.DEFAULT_TIME_LIMIT,
    random=None,
    action_space: str = 'cpg',
    gait: str = 'tripod',
    phase_observation: bool = False,
    gait_schedule: Sequence[tuple[float, str]] = (),
    damage=None,
    damage_observation: bool = False,
    damage_reflex: bool = False,
    reflex_observation: bool = False,
    randomization=None,
    max_height: float = terrain_module.DEFAULT_MAX_HEIGHT,
    bump_size: float = terrain_module.DEFAULT_BUMP_SIZE,
    terrain_size: float = terrain_module.DEFAULT_SIZE,
    reward_config: rewards.RewardConfig = rewards.RewardConfig(),
    limits: rewards.TerminationLimits = rewards.TerminationLimits(),
    environment_kwargs: Optional[Mapping[str, Any]] = None,
) -> dm_env.Environment:
  """Walk along +y on rugged ground that is new every episode.

  Args:
    time_limit: episode length, s (default: the paper's 5000 steps; at
      most `tasks.MAX_TIME_LIMIT`).
    random: seed or `np.random.RandomState` of the episodes and terrains.
    action_space: 'cpg', the paper's 7-D RL-CPG action, whose zero is the
      pure CPG gait; or 'joints', 18 joint position targets (the RL baseline).
    gait: 'tripod', 'tetrapod' or 'wave' (the 'cpg' action space only).
    phase_observation: add the oscillators' (sin, cos) as `cpg/phases`.
    gait_schedule: (time s, gait name) pairs, sorted: each episode moves to
      each gait at its time, through a transition (`rhythm`); one at time 0
      replaces `gait` ('cpg' action space only).
    damage: legs damaged in every episode (`damage`'s module docstring):
      a dict such as {'leg': 'left_front', 'kind': 'lost', 'at': 7.0}, a
      list of them, or None (intact).
    damage_observation: add `damage` (6 legs x `damage.KINDS`, 1 where a
      damage has struck) to the observation: a robot that is told.
    damage_reflex: find a lost or passive leg from the observation and move
      to the gait that walks without it (`reflex`; 'cpg' action space only).
    reflex_observation: with `damage_reflex`, observe `reflex/legs_found`,
      1 for each leg the reflex has found.
    randomization: the dynamics drawn per episode (`randomization`'s module
      docstring), e.g. {'friction': [0.3, 1.25], 'latency': [0, 0.04]}, or
      None: the model's.
    max_height: peak-to-trough height of the terrain, m.
    bump_size: distance between independent terrain heights, m.
    terrain_size: side of the square terrain, m.
    reward_config: weights of the reward terms.
    limits: termination limits.
    environment_kwargs: more keyword arguments of `composer.Environment`.
  """
  _check_common(
      'rough_walk',
      time_limit,
      random,
      action_space,
      gait,
      phase_observation,
      gait_schedule,
      damage,
      damage_observation,
      damage_reflex,
      reflex_observation,
      randomization,
      reward_config,
      limits,
      environment_kwargs,
  )
  terrain_module.grid_shape(terrain_size, terrain_module.SAMPLE_SPACING)
  arena = terrain_module.Rough(
      max_height=max_height, bump_size=bump_size, size=terrain_size
  )
  return _environment(
      arena,
      time_limit,
      random,
      action_space,
      gait,
      phase_observation,
      gait_schedule,
      damage,
      damage_observation,
      damage_reflex,
      reflex_observation,
      randomization,
      reward_config,
      limits,
      environment_kwargs,
  )


def flat_walk(
    time_limit: float = tasks.DEFAULT_TIME_LIMIT,
    random=None,
    action_space: str = 'cpg',
    gait: str = 'tripod',
    phase_observation: bool = False,
    gait_schedule: Sequence[tuple[float, str]] = (),
    damage=None,
    damage_observation: bool = False,
    damage_reflex: bool = False,
    reflex_observation: bool = False,
    randomization=None,
    reward_config: rewards.RewardConfig = rewards.RewardConfig(),
    limits: rewards.TerminationLimits = rewards.TerminationLimits(),
    environment_kwargs: Optional[Mapping[str, Any]] = None,
) -> dm_env.Environment:
  """Walk along +y on a flat plane; arguments as for `rough_walk`."""
  _check_common(
      'flat_walk',
      time_limit,
      random,
      action_space,
      gait,
      phase_observation,
      gait_schedule,
      damage,
      damage_observation,
      damage_reflex,
      reflex_observation,
      randomization,
      reward_config,
      limits,
      environment_kwargs,
  )
  return _environment(
      terrain_module.Flat(),
      time_limit,
      random,
      action_space,
      gait,
      phase_observation,
      gait_schedule,
      damage,
      damage_observation,
      damage_reflex,
      reflex_observation,
      randomization,
      reward_config,
      limits,
      environment_kwargs,
  )


def terrain_walk(
    terrain='rugged',
    difficulty=0.5,
    terrain_spacing: float = terrain_families.SPACING,
    terrain_size: float = terrain_module.DEFAULT_SIZE,
    time_limit: float = tasks.DEFAULT_TIME_LIMIT,
    random=None,
    action_space: str = 'cpg',
    gait: str = 'tripod',
    phase_observation: bool = False,
    gait_schedule: Sequence[tuple[float, str]] = (),
    damage=None,
    damage_observation: bool = False,
    damage_reflex: bool = False,
    reflex_observation: bool = False,
    randomization=None,
    reward_config: rewards.RewardConfig = rewards.RewardConfig(),
    limits: rewards.TerminationLimits = rewards.TerminationLimits(),
    environment_kwargs: Optional[Mapping[str, Any]] = None,
) -> dm_env.Environment:
  """Walk along +y on a terrain family of the difficulty ladder, or your own.

  Args:
    terrain: a family of `terrain_families.FAMILIES` ('rugged', 'steps',
      'stairs', 'slopes', 'mixed'); a function f(random_state, difficulty)
      -> heights, called every episode; or a fixed array of heights. Heights
      are (nrow, ncol) m, rows along +y, columns along +x, centred on the
      start. A function is called once more when the task is built (with
      `np.random.RandomState(0)` at difficulty 1) to size the heightfield:
      every episode must have that shape and at most twice its relief.
      Heights are within +-`terrain.MAX_ABS_HEIGHT` m, at most
      `terrain.MAX_SAMPLES` of them; a function's exceptions are a
      ValueError that names it.
    difficulty: in [0, 1], or a `composer.variation` drawn every episode.
    terrain_spacing: m between samples (a family's, or your array's).
    terrain_size: side of a family's square terrain, m.
    Others: as for `rough_walk`.
  """
  _check_common(
      'terrain_walk',
      time_limit,
      random,
      action_space,
      gait,
      phase_observation,
      gait_schedule,
      damage,
      damage_observation,
      damage_reflex,
      reflex_observation,
      randomization,
      reward_config,
      limits,
      environment_kwargs,
  )
  if not isinstance(difficulty, variation.Variation):
    terrain_module.check_difficulty(difficulty)
  terrain_spacing = terrain_module.check_spacing(terrain_spacing)
  if isinstance(terrain, str):
    shape = terrain_module.grid_shape(terrain_size, terrain_spacing)
    draw = terrain_families.draw_function(terrain, shape, terrain_spacing)
    elevation = terrain_families.ELEVATION
  elif callable(terrain):
    draw = _TerrainFunction(terrain)
    probe = terrain_module.check_heights(
        draw(np.random.RandomState(0), 1.0), terrain_spacing
    )
    shape = probe.shape
    elevation = 2 * float(probe.max() - probe.min())
  else:
    # A copy: the caller's array may change after the task is built.
    fixed = np.array(terrain_module.check_heights(terrain, terrain_spacing))
    draw, shape = (lambda random_state, difficulty: fixed), fixed.shape
    elevation = float(fixed.max() - fixed.min())
  arena = terrain_module.Heightfield(
      draw,
      shape,
      terrain_spacing,
      elevation,
      difficulty=difficulty,
      name='terrain',
  )
  return _environment(
      arena,
      time_limit,
      random,
      action_space,
      gait,
      phase_observation,
      gait_schedule,
      damage,
      damage_observation,
      damage_reflex,
      reflex_observation,
      randomization,
      reward_config,
      limits,
      environment_kwargs,
  )


_TASKS: dict[str, Callable[..., dm_env.Environment]] = {
    'rough_walk': rough_walk,
    'flat_walk': flat_walk,
    'terrain_walk': terrain_walk,
}
ALL_TASKS = tuple((DOMAIN, name) for name in _TASKS)


def load(
    domain_name: str,
    task_name: str,
    task_kwargs: Optional[Mapping[str, Any]] = None,
    environment_kwargs: Optional[Mapping[str, Any]] = None,
) -> dm_env.Environment:
  """Returns the environment of `task_name` in `domain_name`.

  Args:
    domain_name: 'hexapod'.
    task_name: one of the names in `ALL_TASKS`.
    task_kwargs: keyword arguments of the task function (`rough_walk`, ...):
      `random` (seed), `time_limit` (s), `action_space` ('cpg' or 'joints'),
      `gait`, and the terrain parameters.
    environment_kwargs: keyword arguments of `composer.Environment`.

  Raises:
    ValueError: for an unknown domain, task or keyword argument, or an
      out-of-range value (each named), before anything is built.
    TypeError: for an argument of the wrong type (a string for a number, a
      bool for a seed, ...).
  """
  _check_string(domain_name, 'domain_name')
  _check_string(task_name, 'task_name')
  if domain_name != DOMAIN:
    raise ValueError(_ERR_DOMAIN.format(name=domain_name, valid=DOMAIN))
  if task_name not in _TASKS:
    raise ValueError(
        _ERR_TASK.format(
            name=task_name, domain=domain_name, valid=sorted(_TASKS)
        )
    )
  task_function = _TASKS[task_name]
  _check_mapping(task_kwargs, 'task_kwargs')
  task_kwargs = dict(task_kwargs or {})
  valid = [
      name
      for name in inspect.signature(task_function).parameters
      if name != 'environment_kwargs'
  ]
  _check_names(task_kwargs, valid, 'task_kwargs', task_name)
  return task_function(environment_kwargs=environment_kwargs, **task_kwargs)


def check_seed(seed, name: str = 'random', states: bool = True):
  """`seed` unchanged if it can seed an environment: None, an int (Python's
  or numpy's, not a bool) in [0, 2**32), or, where `states`, a
  `np.random.RandomState`. TypeError or ValueError naming `name` otherwise
  (numpy's own words would not)."""
  if seed is None or (states and isinstance(seed, np.random.RandomState)):
    return seed
  if isinstance(seed, (bool, np.bool_)) or not isinstance(
      seed, numbers.Integral
  ):
    raise TypeError(
        _ERR_SEED_TYPE.format(
            name=name,
            value=seed,
            state=' or a np.random.RandomState' if states else '',
        )
    )
  if not 0 <= int(seed) < _SEED_LIMIT:
    raise ValueError(_ERR_SEED.format(name=name, value=seed))
  return seed


def _check_common(
    task_name,
    time_limit,
    random,
    action_space,
    gait,
    phase_observation,
    gait_schedule,
    damage,
    damage_observation,
    damage_reflex,
    reflex_observation,
    randomization,
    reward_config,
    limits,
    environment_kwargs,
):
  """ValueError or TypeError naming the first bad argument of those every
  task takes, before anything is built."""
  tasks.check_time_limit(time_limit)
  check_seed(random)
  _check_string(action_space, 'action_space')
  if action_space not in ACTION_SPACES:
    raise ValueError(
        _ERR_ACTION_SPACE.format(name=action_space, valid=list(ACTION_SPACES))
    )
  _check_string(gait, 'gait')
  cpg.gait(gait)  # Refuses an unknown gait whatever the action space.
  _check_bool(phase_observation, 'phase_observation')
  if phase_observation and action_space != 'cpg':
    raise ValueError(_ERR_PHASES)
  if not isinstance(gait_schedule, (list, tuple)):
    raise TypeError(_ERR_SCHEDULE_TYPE.format(value=gait_schedule))
  if gait_schedule and action_space != 'cpg':
    raise ValueError(_ERR_SCHEDULE)
  gait_schedules.parse(gait, gait_schedule, tasks.CONTROL_TIMESTEP)
  damage_module.parse(damage)
  _check_bool(damage_observation, 'damage_observation')
  _check_bool(damage_reflex, 'damage_reflex')
  _check_bool(reflex_observation, 'reflex_observation')
  if reflex_observation and not damage_reflex:
    raise ValueError('reflex_observation needs damage_reflex=True.')
  randomization_module.parse(randomization)
  if damage_reflex and action_space != 'cpg':
    raise ValueError(_ERR_REFLEX)
  for value, name, kind in (
      (reward_config, 'reward_config', 'RewardConfig'),
      (limits, 'limits', 'TerminationLimits'),
  ):
    if not isinstance(value, getattr(rewards, kind)):
      raise TypeError(_ERR_CONFIG.format(name=name, kind=kind, value=value))
  _check_environment_kwargs(environment_kwargs, task_name)


def _check_environment_kwargs(environment_kwargs, task_name) -> None:
  _check_mapping(environment_kwargs, 'environment_kwargs')
  if environment_kwargs is None:
    return
  valid = [
      name
      for name in inspect.signature(composer.Environment.__init__).parameters
      if name not in _RESERVED_ENVIRONMENT_KWARGS + ('self',)
  ]
  _check_names(environment_kwargs, valid, 'environment_kwargs', task_name)
  for name, value in environment_kwargs.items():
    if name in _BOOL_ENVIRONMENT_KWARGS:
      _check_bool(value, name)
    elif name in _COUNT_ENVIRONMENT_KWARGS and (
        isinstance(value, (bool, np.bool_))
        or not isinstance(value, numbers.Integral)
        or value < 1
    ):
      raise ValueError(_ERR_POSITIVE_INT.format(name=name, value=value))
    elif name == 'delayed_observation_padding' and not isinstance(
        value, composer.ObservationPadding
    ):
      raise TypeError(_ERR_PADDING.format(value=value))


def _check_mapping(kwargs, name):
  """TypeError unless `kwargs` is None or a mapping of names (strings)."""
  if kwargs is not None and not (
      isinstance(kwargs, Mapping)
      and all(isinstance(key, str) for key in kwargs)
  ):
    raise TypeError(_ERR_MAPPING.format(name=name, value=kwargs))


def _check_string(value, name):
  if not isinstance(value, str):
    raise TypeError(_ERR_STRING.format(name=name, value=value))


def _check_bool(value, name):
  if not isinstance(value, (bool, np.bool_)):
    raise TypeError(_ERR_BOOL.format(name=name, value=value))


class _TerrainFunction:
  """A terrain function whose exceptions are a ValueError that names it
  (chained to the function's own), like any other bad terrain."""

  def __init__(self, function):
    self._function = function

  def __call__(self, random_state, difficulty):
    try:
      return self._function(random_state, difficulty)
    except Exception as error:
      raise ValueError(
          _ERR_TERRAIN_FUNCTION.format(
              function=self._function, error=error, difficulty=difficulty
          )
      ) from error


def _environment(
    arena,
    time_limit,
    random,
    action_space,
    gait,
    phase_observation,
    gait_schedule,
    damage,
    damage_observation,
    damage_reflex,
    reflex_observation,
    randomization,
    reward_config,
    limits,
    environment_kwargs,
) -> dm_env.Environment:
  """The task's environment; the arguments are checked (`_check_common`)."""
  environment_kwargs = dict(environment_kwargs or {})
  randomization = randomization_module.parse(randomization)
  task = tasks.Walk(
      walker.Hexapod(),
      arena,
      reward_config=reward_config,
      limits=limits,
      time_limit=time_limit,
      damage=damage_module.parse(damage),
      damage_observation=damage_observation,
      randomization=randomization,
  )
  options = dict(COMPOSER_OPTIONS, **environment_kwargs)
  # The task ends episodes at its time limit itself (counting steps).
  env = composer.Environment(task, random_state=random, **options)
  if randomization and randomization.observation_noise:
    env = randomization_module.NoisyObservation(
        env, randomization.observation_noise
    )
  if action_space == 'joints':
    return env
  return wrappers.CPGAction(
      env,
      gait=gait,
      phase_observation=phase_observation,
      gait_schedule=gait_schedule,
      damage_reflex=damage_reflex,
      reflex_observation=reflex_observation,
  )


def _check_names(kwargs, valid, what, task_name):
  unknown = sorted(set(kwargs) - set(valid))
  if unknown:
    raise ValueError(
        _ERR_KWARGS.format(
            what=what, names=unknown, task=task_name, valid=sorted(valid)
        )
    )
