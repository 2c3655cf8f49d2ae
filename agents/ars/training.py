"""The ARS training loop: iterations, checkpoints, resume, run logs.

`train` is what `python -m agents.train` runs. A run directory holds
`config.json`, `checkpoint.npz` (rewritten atomically after every iteration,
so a crash loses at most the iteration in flight), `policy.npz` (the run's
policy: the last iterate, or with `validation.select` the one that walked
farthest on the validation terrains, the last then in `final_policy.npz`)
and `training.rrd` (the curves, for the Rerun viewer); one process at a time
holds it, from the first check to the last write.
"""

import dataclasses
import json
import os
import time
from typing import Callable, Optional

import numpy as np
import rerun.blueprint as rrb

from agents.ars import curriculum
from agents.ars import noise
from agents.ars import normalizer
from agents.ars import policies
from agents.ars import rollouts
from agents.ars import update
from agents.ars import validation
from agents.recording import rerun_log
from hexapod_suite import arguments
from hexapod_suite import atomic_files
from hexapod_suite import cpg
from hexapod_suite import rewards
from hexapod_suite import suite
from hexapod_suite import tasks
from hexapod_suite import terrain
from hexapod_suite import terrain_families

CHECKPOINT = 'checkpoint.npz'
POLICY = 'policy.npz'
FINAL_POLICY = 'final_policy.npz'  # The last iterate, where it is not POLICY.
load_policy = policies.load  # What reads POLICY and FINAL_POLICY.
CONFIG = 'config.json'
CURVES = 'training.rrd'
_CURVES_EVERY = 10  # Iterations between rewrites of the Rerun file.
_CHECKPOINT_VERSION = 1

_ERR_EXISTS = ('{logdir!r} already holds a run ({checkpoint}); pass --resume '
               'to continue it or choose another --logdir.')
_ERR_NO_CHECKPOINT = 'Nothing to resume: {path!r} does not exist.'
_ERR_CORRUPT = 'The checkpoint {path!r} is unreadable or incomplete: {error}'
_ERR_MISMATCH = ('The checkpoint {path!r} was made with {field}={saved!r}, '
                 'but this run asks for {field}={wanted!r}.')
_ERR_FEWER = ('The checkpoint {path!r} holds {done} iterations, but this run '
              'asks for iterations={iterations}: pass at least {done}.')
_ERR_HYPERPARAMETERS = 'hyperparameters must be an update.ARSConfig, got {!r}.'


@dataclasses.dataclass(frozen=True)
class TrainConfig:
  """Everything that determines a run's result (workers and backend do not)."""
  task: str = 'rough_walk'
  gait: str = 'tripod'
  action_space: str = 'cpg'
  iterations: int = 250
  episode_length: int = 1000
  seed: int = 0
  hyperparameters: update.ARSConfig = update.ARSConfig()
  # `terrain_walk`'s family (None on the other tasks), its difficulty, and
  # how each direction's difficulty is chosen (`curriculum.SCHEDULES`).
  terrain: Optional[str] = None
  difficulty: float = 0.5
  schedule: str = 'fixed'
  # Validation episodes during training, and whether they pick the policy.
  validation: 'validation.ValidationConfig' = validation.ValidationConfig()

  def __post_init__(self):
    """Refuses a run that could not go through, before anything is written."""
    # As plain Python numbers, which config.json and the checkpoint hold.
    for name, low in (('iterations', 0), ('episode_length', 1),
                      # As the noise table and the run's np.random take it.
                      ('seed', 0)):
      object.__setattr__(self, name,
                         arguments.checked_integer(getattr(self, name), name,
                                                   low))
    if not isinstance(self.hyperparameters, update.ARSConfig):
      # It checks its own fields.
      raise TypeError(_ERR_HYPERPARAMETERS.format(self.hyperparameters))
    if not isinstance(self.validation, validation.ValidationConfig):
      raise TypeError('validation must be a validation.ValidationConfig, '
                      f'got {self.validation!r}.')
    if not isinstance(self.task, str) or (
        (suite.DOMAIN, self.task) not in suite.ALL_TASKS):
      raise ValueError(f'Unknown task {self.task!r}; valid: '
                       f'{[name for _, name in suite.ALL_TASKS]}.')
    cpg.gait(self.gait)
    if self.action_space not in suite.ACTION_SPACES:
      raise ValueError(f'Unknown action_space {self.action_space!r}; valid: '
                       f'{list(suite.ACTION_SPACES)}.')
    curriculum.check_schedule(self.schedule)
    # Checked with or without a terrain: the checkpoint compares it.
    terrain.check_difficulty(self.difficulty)
    if (self.terrain is None) != (self.task != 'terrain_walk'):
      raise ValueError('A terrain family goes with the terrain_walk task, and '
                       f'only with it; got task {self.task!r} and terrain '
                       f'{self.terrain!r}.')
    if self.terrain is not None:
      terrain_families.family(self.terrain)
    elif self.schedule != 'fixed':
      raise ValueError(f'The {self.schedule!r} schedule needs a terrain '
                       'family (terrain_walk).')

  @property
  def task_kwargs(self) -> dict:
    """The task's keyword arguments beyond action space and gait."""
    if self.terrain is None:
      return {}
    return {'terrain': self.terrain, 'difficulty': self.difficulty}

  def to_json(self) -> dict:
    return dataclasses.asdict(self)


# Fields of the checkpoint that must equal the resuming run's.
_MUST_MATCH = ('task', 'gait', 'action_space', 'episode_length', 'seed',
               'num_directions', 'top_directions', 'step_size', 'noise',
               'normalize_observations', 'terrain', 'difficulty', 'schedule',
               'validation_every', 'validation_terrains', 'validation_steps',
               'validation_select')


def _flat_config(config: TrainConfig) -> dict:
  flat = {k: v for k, v in config.to_json().items()
          if k not in ('hyperparameters', 'validation')}
  flat.update(dataclasses.asdict(config.hyperparameters))
  flat.update({f'validation_{k}': v for k, v in
               dataclasses.asdict(config.validation).items()})
  return flat


# What a checkpoint from before a field existed ran with.
_LEGACY = _flat_config(dataclasses.replace(
    TrainConfig(), validation=validation.ValidationConfig()))


def train(config: TrainConfig, logdir: str, backend, resume: bool = False,
          report: Optional[Callable[[dict], None]] = None
          ) -> policies.LinearPolicy:
  """Runs (or continues) ARS; returns the final policy.

  The run holds `logdir` throughout (`atomic_files.exclusive_directory`):
  another run or resume of it is refused (DirectoryInUse, a ValueError).
  A file that cannot be written (a full disk) raises
  `atomic_files.WriteFailed` naming it; the checkpoint then holds the last
  complete iteration, and a resume goes on from there.

  Args:
    config: the run.
    logdir: the run directory.
    backend: a `rollouts` backend; it does not change the result.
    resume: continue from `logdir`'s checkpoint instead of starting.
    report: called with each iteration's figures (e.g. to print them).
  """
  checkpoint_path = os.path.join(logdir, CHECKPOINT)
  if resume and not os.path.exists(checkpoint_path):
    # Before the hold, which would make the folder.
    raise ValueError(_ERR_NO_CHECKPOINT.format(path=checkpoint_path))
  env = suite.load(suite.DOMAIN, config.task, task_kwargs={
      'action_space': config.action_space, 'gait': config.gait,
      **config.task_kwargs})
  policy = policies.new_policy(env, config.task, config.action_space,
                               config.gait, config.task_kwargs)
  env.close()
  with atomic_files.exclusive_directory(logdir):
    return _run(config, logdir, backend, resume, report, policy)


@dataclasses.dataclass
class _State:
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
  def start(cls, policy, num_directions: int) -> '_State':
    stats = normalizer.RunningStats.empty(policy.observation_size)
    return cls(0, policy.weights, stats, [],
               curriculum.initial_levels(num_directions), [], policy.weights,
               stats)


def _run(config, logdir, backend, resume, report, policy):
  """`train` in the held run directory."""
  checkpoint_path = os.path.join(logdir, CHECKPOINT)
  hyper = config.hyperparameters
  if resume:
    if not os.path.exists(checkpoint_path):
      raise ValueError(_ERR_NO_CHECKPOINT.format(path=checkpoint_path))
    state = _read_checkpoint(checkpoint_path, config, policy)
  else:
    if os.path.exists(checkpoint_path):
      raise ValueError(_ERR_EXISTS.format(logdir=logdir,
                                          checkpoint=CHECKPOINT))
    state = _State.start(policy, hyper.num_directions)
  # Before the first rollout: a run directory that cannot take the config
  # and a checkpoint (read-only, full) stops here.
  atomic_files.write_json(os.path.join(logdir, CONFIG), config.to_json())
  _write_checkpoint(checkpoint_path, state, config)
  if not state.validations and validation.due(config.validation, 0,
                                              config.iterations):
    _validate(config, policy, state, backend)
    _write_checkpoint(checkpoint_path, state, config)

  table = noise.NoiseTable(config.seed)
  episode_seconds = config.episode_length * tasks.CONTROL_TIMESTEP
  for iteration in range(state.next_iteration, config.iterations):
    began = time.perf_counter()
    frozen = _with(policy, state.weights, state.stats,
                   hyper.normalize_observations)
    difficulties = (curriculum.difficulties(
        config.schedule, config.difficulty, state.levels, config.seed,
        iteration) if config.terrain is not None else None)
    offsets, specs = iteration_rollouts(config, frozen, iteration, table.size,
                                        difficulties)
    results = backend.run(specs)
    returns = np.array([r.total_reward for r in results]).reshape(-1, 2)
    directions = np.stack([table.get(int(o), state.weights.size)
                           for o in offsets]).reshape(
                               (-1,) + state.weights.shape)
    state.weights = update.ars_update(
        state.weights, directions, returns[:, 0], returns[:, 1],
        hyper.top_directions, hyper.step_size)
    state.stats = state.stats.merged(
        rollouts.stats_of(results, policy.observation_size))
    state.history.append(_figures(
        iteration, results, returns, state.history,
        time.perf_counter() - began, difficulties, hyper.top_directions))
    if config.schedule == 'curriculum':
      distances = np.array([r.forward_distance for r in results])
      state.levels = curriculum.next_levels(
          state.levels, distances.reshape(-1, 2).mean(axis=1),
          episode_seconds, config.seed, iteration)
    state.next_iteration = iteration + 1
    if validation.due(config.validation, iteration + 1, config.iterations):
      _validate(config, policy, state, backend)
    _write_checkpoint(checkpoint_path, state, config)
    if report:
      report(dict(state.history[-1], iterations=config.iterations))
    if (iteration + 1) % _CURVES_EVERY == 0:
      write_curves(state.history, os.path.join(logdir, CURVES),
                   state.validations)
  write_curves(state.history, os.path.join(logdir, CURVES), state.validations)
  return _save_policies(config, logdir, policy, state)


def _validate(config, policy, state, backend) -> None:
  """Walks the run's current policy on the validation terrains; keeps it
  as the best where it walked farthest so far."""
  began = time.perf_counter()
  current = _with(policy, state.weights, state.stats,
                  config.hyperparameters.normalize_observations)
  difficulty = config.difficulty if config.terrain is not None else None
  results = backend.run(
      validation.specs(current, config.validation, difficulty))
  row = validation.summary(state.next_iteration, results)
  row['env_steps'] = state.history[-1]['env_steps'] if state.history else 0
  row['time_s'] = time.perf_counter() - began
  # Training's and validation's own, the run's wall clock so far.
  row['wall_time_s'] = (sum(h['wall_time_s'] for h in state.history)
                        + sum(v['time_s'] for v in state.validations)
                        + row['time_s'])
  state.validations.append(row)
  if validation.best(state.validations) == len(state.validations) - 1:
    state.best_weights, state.best_stats = state.weights, state.stats
  if state.history:
    state.history[-1]['validation_distance'] = row['distance_mean']


def _save_policies(config, logdir, policy, state) -> policies.LinearPolicy:
  """Writes the run's policy (and, where it is another iterate, the last)."""
  normalize = config.hyperparameters.normalize_observations
  metadata = {'iterations': config.iterations, 'seed': config.seed,
              'episode_length': config.episode_length,
              'final_mean_return': state.history[-1]['return_mean']
                                   if state.history else None}
  final = _with(policy, state.weights, state.stats, normalize)
  final.metadata = dict(metadata, selected_iteration=config.iterations)
  if state.validations:
    final.metadata['validation_distance'] = (
        state.validations[-1]['distance_mean'])
  if not config.validation.select:
    final.save(os.path.join(logdir, POLICY))
    return final
  row = state.validations[validation.best(state.validations)]
  chosen = _with(policy, state.best_weights, state.best_stats, normalize)
  chosen.metadata = dict(metadata, selected_iteration=row['iteration'],
                         validation_distance=row['distance_mean'])
  final.save(os.path.join(logdir, FINAL_POLICY))
  chosen.save(os.path.join(logdir, POLICY))
  return chosen


def validations(logdir: str) -> list[dict]:
  """The run's validation rows so far, from its checkpoint (none before
  its first, or from a checkpoint older than validation)."""
  path = os.path.join(logdir, CHECKPOINT)
  if not os.path.exists(path):
    return []
  with policies.open_npz(path) as fields:
    return (fields.json('validations', list) if 'validations' in fields
            else [])


def iteration_rollouts(config: TrainConfig, policy: policies.LinearPolicy,
                       iteration: int, noise_table_size: int,
                       difficulties: Optional[np.ndarray] = None
                       ) -> tuple[np.ndarray, list[rollouts.RolloutSpec]]:
  """Iteration `iteration`'s noise offsets (N,) and its 2N rollouts of
  `policy`: each direction with both signs, on the direction's terrain (at
  its difficulty, (N,), where the task has one)."""
  hyper = config.hyperparameters
  offsets, terrains = update.iteration_plan(
      config.seed, iteration, hyper.num_directions, policy.weights.size,
      noise_table_size)
  if difficulties is None:
    difficulties = [None] * len(offsets)
  specs = [rollouts.RolloutSpec(
      episode_length=config.episode_length, noise_seed=config.seed,
      policy=policy, offset=int(offset), sign=sign, noise_std=hyper.noise,
      terrain_seed=int(seed), collect_stats=hyper.normalize_observations,
      difficulty=None if difficulty is None else float(difficulty))
           for offset, seed, difficulty in zip(offsets, terrains,
                                               difficulties)
           for sign in (1, -1)]
  return offsets, specs


def _with(policy, weights, stats, normalize):
  """`policy` with these weights and (V2) this normaliser."""
  return dataclasses.replace(
      policy, weights=weights,
      obs_mean=stats.mean.copy() if normalize else policy.obs_mean,
      obs_std=stats.std.copy() if normalize else policy.obs_std)


def _figures(iteration, results, returns, history, wall_time,
             difficulties, top_directions) -> dict:
  steps = sum(r.steps for r in results)
  previous = history[-1]['env_steps'] if history else 0
  figures = {
      'iteration': iteration,
      'return_mean': float(returns.mean()),
      'return_max': float(returns.max()),
      'return_min': float(returns.min()),
      # The returns the update follows: max(r+, r-) of the b best directions.
      'return_top_mean': float(returns[update.best_directions(
          returns[:, 0], returns[:, 1], top_directions)].max(axis=1).mean()),
      'episode_length_mean': steps / len(results),
      'falls': int(sum(r.failed for r in results)),
      'diverged': int(sum(r.diverged for r in results)),
      'forward_distance_mean': float(np.mean([r.forward_distance
                                              for r in results])),
      'env_steps': previous + steps,
      'wall_time_s': wall_time,
      'env_steps_per_second': steps / wall_time,
  }
  if difficulties is not None:
    figures['difficulty_mean'] = float(np.mean(difficulties))
  for name, value in rollouts.mean_terms(results).items():
    figures[f'reward_{name}'] = value
  return figures


def curves_blueprint() -> rrb.Blueprint:
  """The run log's layout: a panel per meaning, on the iteration axis."""
  return rrb.Blueprint(rrb.Grid(
      rrb.TimeSeriesView(
          origin='return',
          name='Return: mean, max, min; mean best of the top directions'),
      rrb.TimeSeriesView(origin='episode',
                         name='Forward distance per rollout, m',
                         contents=['$origin/forward_distance']),
      rrb.TimeSeriesView(origin='episode', name='Falls and diverged rollouts',
                         contents=['$origin/falls', '$origin/diverged']),
      rrb.TimeSeriesView(origin='episode', name='Power of the 18 joints, W',
                         contents=['$origin/power']),
      rrb.TimeSeriesView(origin='reward_terms',
                         name='Reward terms, unweighted, mean per step'),
      rrb.TimeSeriesView(origin='terrain',
                         name='Terrain level (difficulty, with a curriculum)'),
      rrb.TimeSeriesView(origin='env', name='Env steps and steps per second'),
      rrb.TimeSeriesView(
          origin='validation',
          name='Validation: mean distance of the policy, m (after k '
               'iterations)'),
  ), collapse_panels=True)


def write_curves(history, path: str, validations=()) -> None:
  """The training curves as a Rerun recording (rewritten whole, atomically;
  `atomic_files.WriteFailed` naming `path` where it cannot be written)."""
  with atomic_files.atomic_path(path) as temporary, rerun_log.RunLog(
      'hexapod_suite_training', temporary,
      blueprint=curves_blueprint()) as log:
    for row in history:
      log.log_scalars(row['iteration'], {
          'return/mean': row['return_mean'], 'return/max': row['return_max'],
          'return/min': row['return_min'],
          **({'return/top_directions': row['return_top_mean']}
             if 'return_top_mean' in row else {}),
          'episode/length': row['episode_length_mean'],
          'episode/falls': row['falls'],
          'episode/diverged': row.get('diverged', 0),
          'episode/forward_distance': row['forward_distance_mean'],
          'episode/power': -row['reward_energy'],  # Eq. 10's penalty is -W.
          'env/steps': row['env_steps'],
          'env/steps_per_second': row['env_steps_per_second'],
          'time/iteration_s': row['wall_time_s'],
          **({'terrain/difficulty': row['difficulty_mean']}
             if 'difficulty_mean' in row else {}),
          **{f'reward_terms/{name}': row[f'reward_{name}']
             for name in rewards.TERM_NAMES}})
    for row in validations:
      log.log_scalars(row['iteration'], {
          'validation/distance': row['distance_mean'],
          'validation/falls': row['falls']})


def _write_checkpoint(path, state: _State, config):
  best = state.best_stats
  policies.write_npz_atomically(
      path, version=_CHECKPOINT_VERSION, next_iteration=state.next_iteration,
      levels=state.levels, weights=state.weights,
      stats_count=state.stats.count, stats_mean=state.stats.mean,
      stats_m2=state.stats.m2, history=json.dumps(state.history),
      config=json.dumps(_flat_config(config)),
      validations=json.dumps(state.validations),
      best_weights=state.best_weights, best_stats_count=best.count,
      best_stats_mean=best.mean, best_stats_m2=best.m2)


def _read_checkpoint(path, config, policy) -> _State:
  """The checkpoint's contents, each field checked (dtype, shape, range,
  finite) against this run; ValueError naming the file and the field."""
  num_directions = config.hyperparameters.num_directions
  try:
    with policies.open_npz(path) as fields:
      version = fields.integer('version')
      if version != _CHECKPOINT_VERSION:
        raise policies.FieldError('version', f'{version}, but this package '
                                  f'reads version {_CHECKPOINT_VERSION}')
      saved = fields.json('config', dict)
      _check_same_run(path, saved, config)
      # Shapes known before reading: a forged header allocates nothing.
      weights = fields.reals('weights', policy.weights.shape)
      stats = _read_stats(fields, 'stats', policy.observation_size)
      history = fields.json('history', list)
      start = fields.integer('next_iteration', low=0)
      if start != len(history):
        raise policies.FieldError('next_iteration', f'{start}, but the '
                                  f'history holds {len(history)} iterations')
      _check_history(history)
      # Checkpoints from before curricula hold no levels.
      levels = (fields.integers('levels', (num_directions,), 0,
                                curriculum.LEVELS - 1) if 'levels' in fields
                else curriculum.initial_levels(num_directions))
      # Nor those from before validation its rows and best iterate.
      if 'validations' in fields:
        validations = fields.json('validations', list)
        _check_validations(validations, start, config)
        best_weights = fields.reals('best_weights', policy.weights.shape)
        best_stats = _read_stats(fields, 'best_stats',
                                 policy.observation_size)
      else:
        validations, best_weights, best_stats = [], weights, stats
  except policies.NPZ_READ_ERRORS as error:
    if isinstance(error, _Mismatch):
      raise
    raise ValueError(_ERR_CORRUPT.format(path=path, error=error)) from error
  if config.iterations < start:
    # Going on would label `start` iterations' weights as fewer.
    raise ValueError(_ERR_FEWER.format(path=path, done=start,
                                       iterations=config.iterations))
  return _State(start, weights, stats, history, levels, validations,
                best_weights, best_stats)


def _read_stats(fields, prefix: str, size: int) -> normalizer.RunningStats:
  """The normaliser statistics stored under `prefix`_count, _mean, _m2."""
  stats = normalizer.RunningStats(
      _stats_count(fields, f'{prefix}_count'),
      fields.reals(f'{prefix}_mean', (size,)),
      fields.reals(f'{prefix}_m2', (size,), at_least=0))
  if stats.count == 0 and (stats.mean.any() or stats.m2.any()):
    raise policies.FieldError(f'{prefix}_count', '0 samples, but their '
                              f'{prefix}_mean or {prefix}_m2 is not zero')
  return stats


def _check_validations(rows, next_iteration: int, config: TrainConfig
                       ) -> None:
  """Rows of `validation.summary` (plus time and steps), one per due
  iteration up to `next_iteration`, each distance a finite number."""
  for i, row in enumerate(rows):
    if not isinstance(row, dict):
      raise policies.FieldError('validations', f'row {i} is not an object')
    distances = row.get('distances')
    terrains = config.validation.terrains
    if (not isinstance(distances, list) or len(distances) != terrains
        or not all(isinstance(d, (int, float)) and not isinstance(d, bool)
                   and np.isfinite(d) for d in distances)):
      raise policies.FieldError('validations', f'row {i} does not hold '
                                f'{terrains} finite distances')
    for name in ('iteration', 'distance_mean', 'falls', 'env_steps',
                 'time_s', 'wall_time_s'):
      value = row.get(name)
      if (not isinstance(value, (int, float)) or isinstance(value, bool)
          or not np.isfinite(value)):
        raise policies.FieldError('validations',
                                  f'row {i}: {name} is {value!r}')
  done = [row['iteration'] for row in rows]
  every = config.validation.every
  # Each multiple of `every` so far (none before the first validation);
  # a run extended with more iterations also holds its old last one.
  wanted = set(range(0, next_iteration + 1, every)) if every and done else set()
  if (done != sorted(set(done)) or not wanted <= set(done)
      or any(not 0 <= k <= next_iteration for k in done)):
    raise policies.FieldError('validations', f'rows after iterations {done}, '
                              f'but the run validates every {every} of '
                              f'{next_iteration}')


class _Mismatch(ValueError):
  """A sound checkpoint of another run."""


def _check_same_run(path, saved, config):
  wanted = _flat_config(config)
  for field in _MUST_MATCH:
    if saved.get(field, _LEGACY[field]) != wanted[field]:
      raise _Mismatch(_ERR_MISMATCH.format(path=path, field=field,
                                           saved=saved.get(field),
                                           wanted=wanted[field]))


def _stats_count(fields, field: str):
  """The normaliser's sample count: a whole number >= 0."""
  count = fields.real(field, at_least=0)
  if count != int(count):
    raise policies.FieldError(field, f'{count}, not a whole number')
  return count


# What every row of a checkpoint's history holds (`_figures`; the curves and
# the progress line read them), a real number each; NaN is kept.
_HISTORY_FIELDS = (('iteration', 'return_mean', 'return_max', 'return_min',
                    'episode_length_mean', 'falls', 'forward_distance_mean',
                    'env_steps', 'wall_time_s', 'env_steps_per_second')
                   + tuple(f'reward_{name}' for name in rewards.TERM_NAMES))
# Rows of older checkpoints may lack these.
_HISTORY_OPTIONAL = ('return_top_mean', 'diverged', 'difficulty_mean')


def _check_history(history):
  for i, row in enumerate(history):
    if not isinstance(row, dict):
      raise policies.FieldError('history', f'row {i} is not an object')
    for name in _HISTORY_FIELDS + _HISTORY_OPTIONAL:
      if name not in row and name in _HISTORY_FIELDS:
        raise policies.FieldError('history', f'row {i} has no {name}')
      value = row.get(name, 0.0)
      if not isinstance(value, (int, float)) or isinstance(value, bool):
        raise policies.FieldError(
            'history', f'row {i}: {name} is {value!r}, not a number')
    if row['iteration'] != i:
      raise policies.FieldError(
          'history', f"row {i} is iteration {row['iteration']!r}")
