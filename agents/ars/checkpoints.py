"""An ARS run's checkpoint: where the run is, in one file, checked on reading.

The file (`write`, rewritten atomically) holds the weights and normaliser,
the history of every iteration's figures, the curriculum's levels, the
validation rows with the best iterate so far, and the run's configuration
in one level (`TrainConfig.flat`). `read` checks every field (dtype, shape,
range, finite) and that the file is of the run that resumes it.

Version 2 is what `write` writes. Version 1 is read and converted: its files
were written as the format grew, so one may lack what came later: the
curriculum's `levels` (a run before curricula: every direction at the first
level), validation's `validations` and best iterate (a run before it: no
rows, the best the current), configuration fields (`_V1_CONFIG`: what those
runs ran with) and the history rows' `diverged` (0: a diverging simulation
raised then, so a finished run met none). Rows of version 1 may also lack
`return_top_mean`, which was not measured then; they keep lacking it.
"""

import dataclasses
import json

import numpy as np

from agents.ars import curriculum
from agents.ars import normalizer
from agents.ars import policies
from hexapod_suite import rewards

VERSION = 2  # What `write` writes.
_READ_VERSIONS = (1, 2)

# Fields of the checkpoint's configuration that must equal the resuming
# run's.
_MUST_MATCH = (
    'task',
    'gait',
    'action_space',
    'episode_length',
    'seed',
    'num_directions',
    'top_directions',
    'step_size',
    'noise',
    'normalize_observations',
    'terrain',
    'difficulty',
    'schedule',
    'validation_every',
    'validation_terrains',
    'validation_steps',
    'validation_select',
    'damage_reflex',
    'reflex_observation',
    'conditions',
    'second_terrain',
    'second_difficulty',
    'second_share',
)
# What a run written before these fields existed ran with: an older
# checkpoint of version 2 resumes as the run it was.
_LATER_FIELDS = {
    'damage_reflex': False,
    'reflex_observation': False,
    'conditions': {},
    'second_terrain': None,
    'second_difficulty': 0.5,
    'second_share': 0.5,
}
# What a version-1 run whose configuration lacks a field ran with.
_V1_CONFIG = {
    'task': 'rough_walk',
    'gait': 'tripod',
    'action_space': 'cpg',
    'episode_length': 1000,
    'seed': 0,
    'num_directions': 8,
    'top_directions': 4,
    'step_size': 0.015,
    'noise': 0.05,
    'normalize_observations': True,
    'terrain': None,
    'difficulty': 0.5,
    'schedule': 'fixed',
    'validation_every': 0,
    'validation_terrains': 16,
    'validation_steps': 5000,
    'validation_select': False,
}
# What every row of the history holds (`training`'s figures; the curves and
# the progress line read them), a real number each; NaN is kept.
_HISTORY_FIELDS = (
    'iteration',
    'return_mean',
    'return_max',
    'return_min',
    'episode_length_mean',
    'falls',
    'diverged',
    'forward_distance_mean',
    'env_steps',
    'wall_time_s',
    'env_steps_per_second',
) + tuple(f'reward_{name}' for name in rewards.TERM_NAMES)
# Rows hold these where they apply: a run with a terrain family; a row
# measured since version 2 began.
_HISTORY_OPTIONAL = ('difficulty_mean', 'return_top_mean')
_VALIDATION_FIELDS = (
    'iteration',
    'distance_mean',
    'falls',
    'env_steps',
    'time_s',
    'wall_time_s',
)

_ERR_CORRUPT = 'The checkpoint {path!r} is unreadable or incomplete: {error}'
_ERR_MISMATCH = (
    'The checkpoint {path!r} was made with {field}={saved!r}, '
    'but this run asks for {field}={wanted!r}.'
)
_ERR_FEWER = (
    'The checkpoint {path!r} holds {done} iterations, but this run '
    'asks for iterations={iterations}: pass at least {done}.'
)


@dataclasses.dataclass
class State:
  """Where a run is: what its checkpoint holds."""

  next_iteration: int
  weights: np.ndarray
  stats: normalizer.RunningStats
  history: list
  levels: np.ndarray
  validations: list  # `validation.summary` rows, in order.
  # The weights and normaliser of the validation that walked farthest.
  best_weights: np.ndarray
  best_stats: normalizer.RunningStats

  @classmethod
  def start(cls, policy: policies.LinearPolicy, num_directions: int) -> 'State':
    stats = normalizer.RunningStats.empty(policy.observation_size)
    return cls(
        0,
        policy.weights,
        stats,
        [],
        curriculum.initial_levels(num_directions),
        [],
        policy.weights,
        stats,
    )


def write(path: str, state: State, config: dict) -> None:
  """Writes `state` of the run of (flat) `config`, atomically."""
  best = state.best_stats
  policies.write_npz_atomically(
      path,
      version=VERSION,
      next_iteration=state.next_iteration,
      levels=state.levels,
      weights=state.weights,
      stats_count=state.stats.count,
      stats_mean=state.stats.mean,
      stats_m2=state.stats.m2,
      history=json.dumps(state.history),
      config=json.dumps(config),
      validations=json.dumps(state.validations),
      best_weights=state.best_weights,
      best_stats_count=best.count,
      best_stats_mean=best.mean,
      best_stats_m2=best.m2,
  )


def read(path: str, config: dict, policy: policies.LinearPolicy) -> State:
  """The checkpoint at `path` of the run of (flat) `config` and `policy`;
  ValueError naming the file and the field where it is not."""
  try:
    with policies.open_npz(path) as fields:
      state = _read_fields(path, fields, config, policy)
  except policies.NPZ_READ_ERRORS as error:
    if isinstance(error, _Mismatch):
      raise
    raise ValueError(_ERR_CORRUPT.format(path=path, error=error)) from error
  if config['iterations'] < state.next_iteration:
    # Going on would label `next_iteration` iterations' weights as fewer.
    raise ValueError(
        _ERR_FEWER.format(
            path=path,
            done=state.next_iteration,
            iterations=config['iterations'],
        )
    )
  return state


def validations(path: str) -> list[dict]:
  """The validation rows of the checkpoint at `path` (none from a version-1
  file of a run before validation)."""
  with policies.open_npz(path) as fields:
    return fields.json('validations', list) if 'validations' in fields else []


def _read_fields(path, fields, config, policy) -> State:
  version = fields.integer('version')
  if version not in _READ_VERSIONS:
    raise policies.FieldError(
        'version',
        f'{version}, but this package reads '
        f'versions {list(_READ_VERSIONS)}',
    )

  def lacks(field):
    return version == 1 and field not in fields

  saved = {**_LATER_FIELDS, **fields.json('config', dict)}
  if version == 1:
    saved = {**_V1_CONFIG, **saved}
  _check_same_run(path, saved, config)
  # Shapes known before reading: a forged header allocates nothing.
  weights = fields.reals('weights', policy.weights.shape)
  stats = _read_stats(fields, 'stats', policy.observation_size)
  history = fields.json('history', list)
  if version == 1:
    history = [
        {'diverged': 0, **row} if isinstance(row, dict) else row
        for row in history
    ]
  start = fields.integer('next_iteration', low=0)
  if start != len(history):
    raise policies.FieldError(
        'next_iteration',
        f'{start}, but the ' f'history holds {len(history)} iterations',
    )
  _check_history(history)
  num_directions = config['num_directions']
  levels = (
      curriculum.initial_levels(num_directions)
      if lacks('levels')
      else fields.integers(
          'levels', (num_directions,), 0, curriculum.LEVELS - 1
      )
  )
  if lacks('validations'):
    return State(start, weights, stats, history, levels, [], weights, stats)
  rows = fields.json('validations', list)
  _check_validations(rows, start, config)
  return State(
      start,
      weights,
      stats,
      history,
      levels,
      rows,
      fields.reals('best_weights', policy.weights.shape),
      _read_stats(fields, 'best_stats', policy.observation_size),
  )


def _read_stats(fields, prefix: str, size: int) -> normalizer.RunningStats:
  """The normaliser statistics stored under `prefix`_count, _mean, _m2."""
  stats = normalizer.RunningStats(
      _stats_count(fields, f'{prefix}_count'),
      fields.reals(f'{prefix}_mean', (size,)),
      fields.reals(f'{prefix}_m2', (size,), at_least=0),
  )
  if stats.count == 0 and (stats.mean.any() or stats.m2.any()):
    raise policies.FieldError(
        f'{prefix}_count',
        '0 samples, but their ' f'{prefix}_mean or {prefix}_m2 is not zero',
    )
  return stats


def _stats_count(fields, field: str):
  """The normaliser's sample count: a whole number >= 0."""
  count = fields.real(field, at_least=0)
  if count != int(count):
    raise policies.FieldError(field, f'{count}, not a whole number')
  return count


class _Mismatch(ValueError):
  """A sound checkpoint of another run."""


def _check_same_run(path, saved: dict, config: dict) -> None:
  for field in _MUST_MATCH:
    if field not in saved:
      raise policies.FieldError('config', f'has no {field}')
    if saved[field] != config[field]:
      raise _Mismatch(
          _ERR_MISMATCH.format(
              path=path, field=field, saved=saved[field], wanted=config[field]
          )
      )


def _is_real(value) -> bool:
  return isinstance(value, (int, float)) and not isinstance(value, bool)


def _check_history(history) -> None:
  for i, row in enumerate(history):
    if not isinstance(row, dict):
      raise policies.FieldError('history', f'row {i} is not an object')
    for name in _HISTORY_FIELDS + _HISTORY_OPTIONAL:
      if name not in row and name in _HISTORY_FIELDS:
        raise policies.FieldError('history', f'row {i} has no {name}')
      value = row.get(name, 0.0)
      if not _is_real(value):
        raise policies.FieldError(
            'history', f'row {i}: {name} is {value!r}, not a number'
        )
    if row['iteration'] != i:
      raise policies.FieldError(
          'history', f"row {i} is iteration {row['iteration']!r}"
      )


def _check_validations(rows, next_iteration: int, config: dict) -> None:
  """Rows of `validation.summary` (plus time and steps), one per due
  iteration up to `next_iteration`, each distance a finite number."""
  terrains = config['validation_terrains']
  for i, row in enumerate(rows):
    if not isinstance(row, dict):
      raise policies.FieldError('validations', f'row {i} is not an object')
    distances = row.get('distances')
    if (
        not isinstance(distances, list)
        or len(distances) != terrains
        or not all(_is_real(d) and np.isfinite(d) for d in distances)
    ):
      raise policies.FieldError(
          'validations',
          f'row {i} does not hold ' f'{terrains} finite distances',
      )
    for name in _VALIDATION_FIELDS:
      value = row.get(name)
      if not _is_real(value) or not np.isfinite(value):
        raise policies.FieldError(
            'validations', f'row {i}: {name} is {value!r}'
        )
  done = [row['iteration'] for row in rows]
  every = config['validation_every']
  # Each multiple of `every` so far (none before the first validation);
  # a run extended with more iterations also holds its old last one.
  wanted = set(range(0, next_iteration + 1, every)) if every and done else set()
  if (
      done != sorted(set(done))
      or not wanted <= set(done)
      or any(not 0 <= k <= next_iteration for k in done)
  ):
    raise policies.FieldError(
        'validations',
        f'rows after iterations {done}, '
        f'but the run validates every {every} of '
        f'{next_iteration}',
    )
