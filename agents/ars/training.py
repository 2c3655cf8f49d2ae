"""The ARS training loop: a run's configuration, its iterations and resume.

`train` is what `python -m agents.train` runs. A run directory holds
`config.json`, `checkpoint.npz` (`checkpoints`: rewritten atomically after
every iteration, so a crash loses at most the iteration in flight),
`policy.npz` (the run's policy: the last iterate, or with
`validation.select` the one that walked farthest on the validation
terrains, the last then in `final_policy.npz`) and, where `train` is given
a writer of them, `training.rrd` (the curves, for the Rerun viewer:
`recording.training_curves`); one process at a time holds it, from the
first check to the last write.
"""

import dataclasses
import json
import os
import time
from typing import Callable, Mapping, Optional, Sequence

import numpy as np

from agents.ars import checkpoints
from agents.ars import curriculum
from agents.ars import noise
from agents.ars import policies
from agents.ars import rollouts
from agents.ars import update
from agents.ars import validation
from hexapod_suite import arguments
from hexapod_suite import atomic_files
from hexapod_suite import cpg
from hexapod_suite import damage
from hexapod_suite import randomization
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
_CURVES_EVERY = 10  # Iterations between rewrites of the curves.
# What writes a run's curves: (path, history, validation rows), the file
# rewritten whole from all the rows so far.
CurvesWriter = Callable[[str, Sequence[dict], Sequence[dict]], None]

_ERR_EXISTS = (
    '{logdir!r} already holds a run ({checkpoint}); pass --resume '
    'to continue it or choose another --logdir.'
)
_ERR_NO_CHECKPOINT = 'Nothing to resume: {path!r} does not exist.'
# Task keywords that shape a ground, which `second_ground` replaces.
_GROUND_KEYWORDS = (
    'terrain',
    'difficulty',
    'max_height',
    'bump_size',
    'terrain_size',
    'terrain_spacing',
)
_ERR_HYPERPARAMETERS = 'hyperparameters must be an update.ARSConfig, got {!r}.'
# Training's own task keywords (`TrainConfig.conditions`), each read as the
# task reads it: what the robot meets in training, not what it is.
CONDITIONS = {'damage': damage.parse, 'randomization': randomization.parse}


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
  # A second ground that a share of each iteration's directions walk instead
  # of the task's own: a `terrain_walk` family at its difficulty. One run
  # then learns both grounds, as Isaac Lab's terrain proportions give each
  # robot its terrain type; the policy's own environment stays the task's.
  second_terrain: Optional[str] = None
  second_difficulty: float = 0.5
  second_share: float = 0.5
  # Validation episodes during training, and whether they pick the policy.
  validation: 'validation.ValidationConfig' = validation.ValidationConfig()
  # The damage reflex in the policy's own environment (`cpg` only): saved
  # with the policy, which then walks with it wherever it is loaded.
  damage_reflex: bool = False
  # With it, the policy observes the legs the reflex found (its biases for
  # each damaged leg are then its own weights).
  reflex_observation: bool = False
  # Task keywords of `CONDITIONS` that training's rollouts and validations
  # walk and the saved policy's environment does not, e.g. {'damage':
  # {'kinds': ['lost'], 'probability': 0.5, 'at': [0, 20]}}: a policy
  # trained under damage is evaluated on the robot it will meet.
  conditions: Mapping[str, object] = dataclasses.field(default_factory=dict)

  def __post_init__(self):
    """Refuses a run that could not go through, before anything is written."""
    # As plain Python numbers, which config.json and the checkpoint hold.
    for name, low in (
        ('iterations', 0),
        ('episode_length', 1),
        # As the noise table and the run's np.random take it.
        ('seed', 0),
    ):
      object.__setattr__(
          self, name, arguments.checked_integer(getattr(self, name), name, low)
      )
    if not isinstance(self.hyperparameters, update.ARSConfig):
      # It checks its own fields.
      raise TypeError(_ERR_HYPERPARAMETERS.format(self.hyperparameters))
    if not isinstance(self.validation, validation.ValidationConfig):
      raise TypeError(
          'validation must be a validation.ValidationConfig, '
          f'got {self.validation!r}.'
      )
    if not isinstance(self.task, str) or (
        (suite.DOMAIN, self.task) not in suite.ALL_TASKS
    ):
      raise ValueError(
          f'Unknown task {self.task!r}; valid: '
          f'{[name for _, name in suite.ALL_TASKS]}.'
      )
    cpg.gait(self.gait)
    if self.action_space not in suite.ACTION_SPACES:
      raise ValueError(
          f'Unknown action_space {self.action_space!r}; valid: '
          f'{list(suite.ACTION_SPACES)}.'
      )
    curriculum.check_schedule(self.schedule)
    for name in ('damage_reflex', 'reflex_observation'):
      if not isinstance(getattr(self, name), bool):
        raise TypeError(f'{name} must be a bool, got {getattr(self, name)!r}.')
    if self.reflex_observation and not self.damage_reflex:
      raise ValueError('reflex_observation needs damage_reflex.')
    if self.damage_reflex and self.action_space != 'cpg':
      raise ValueError(
          "damage_reflex needs action_space='cpg': the reflex changes the gait."
      )
    self._check_conditions()
    # Checked with or without a terrain: the checkpoint compares it.
    terrain.check_difficulty(self.difficulty)
    if (self.terrain is None) != (self.task != 'terrain_walk'):
      raise ValueError(
          'A terrain family goes with the terrain_walk task, and '
          f'only with it; got task {self.task!r} and terrain '
          f'{self.terrain!r}.'
      )
    if self.terrain is not None:
      terrain_families.family(self.terrain)
    elif self.schedule != 'fixed':
      raise ValueError(
          f'The {self.schedule!r} schedule needs a terrain '
          'family (terrain_walk).'
      )
    self._check_second_ground()

  def _check_second_ground(self) -> None:
    terrain.check_difficulty(self.second_difficulty)
    object.__setattr__(
        self,
        'second_share',
        arguments.checked_real(
            self.second_share,
            'second_share',
            'in (0, 1]',
            lambda value: 0 < value <= 1,
        ),
    )
    if self.second_terrain is None:
      return
    terrain_families.family(self.second_terrain)
    if self.schedule != 'fixed':
      raise ValueError(
          'A second ground goes with the fixed schedule: a curriculum '
          'would move its directions by the other ground.'
      )
    num, top = (
        self.hyperparameters.num_directions,
        self.hyperparameters.top_directions,
    )
    update.ground_tops(np.zeros(num), np.zeros(num), top, grounds(self))

  def _check_conditions(self) -> None:
    """Reads every condition as the task will; keeps them as JSON holds
    them, which is how config.json and the checkpoint compare them."""
    if not isinstance(self.conditions, Mapping):
      raise TypeError(f'conditions must be a dict, got {self.conditions!r}.')
    unknown = sorted(set(self.conditions) - set(CONDITIONS))
    if unknown:
      raise ValueError(
          f'Unknown training conditions {unknown}; valid: {list(CONDITIONS)}.'
      )
    for name, value in self.conditions.items():
      CONDITIONS[name](value)
    object.__setattr__(
        self, 'conditions', json.loads(json.dumps(dict(self.conditions)))
    )

  @property
  def task_kwargs(self) -> dict:
    """The task's keyword arguments beyond action space and gait: the
    policy's own environment."""
    kwargs = {}
    if self.terrain is not None:
      kwargs.update(terrain=self.terrain, difficulty=self.difficulty)
    if self.damage_reflex:
      kwargs['damage_reflex'] = True
    if self.reflex_observation:
      kwargs['reflex_observation'] = True
    return kwargs

  @property
  def condition_kwargs(self) -> dict:
    """`conditions` as task keywords (hashable: engines are keyed by
    them)."""
    return {
        name: CONDITIONS[name](value) for name, value in self.conditions.items()
    }

  def to_json(self) -> dict:
    return dataclasses.asdict(self)

  def flat(self) -> dict:
    """The fields in one level (hyperparameters' by their names,
    validation's prefixed; conditions as one JSON value), as the
    checkpoint holds them."""
    flat = {
        k: v
        for k, v in self.to_json().items()
        if k not in ('hyperparameters', 'validation')
    }
    flat.update(dataclasses.asdict(self.hyperparameters))
    flat.update(
        {
            f'validation_{k}': v
            for k, v in dataclasses.asdict(self.validation).items()
        }
    )
    return flat


def train(
    config: TrainConfig,
    logdir: str,
    backend,
    resume: bool = False,
    report: Optional[Callable[[dict], None]] = None,
    curves: Optional[CurvesWriter] = None,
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
    backend: a `protocol.Backend`; it does not change the result.
    resume: continue from `logdir`'s checkpoint instead of starting.
    report: called with each iteration's figures (e.g. to print them).
    curves: writes the run's curves (`CURVES`) every `_CURVES_EVERY`
      iterations and at the end; none are written without it.
  """
  checkpoint_path = os.path.join(logdir, CHECKPOINT)
  if resume and not os.path.exists(checkpoint_path):
    # Before the hold, which would make the folder.
    raise ValueError(_ERR_NO_CHECKPOINT.format(path=checkpoint_path))
  policy = policies.zero_policy(
      config.task, config.action_space, config.gait, config.task_kwargs
  )
  with atomic_files.exclusive_directory(logdir):
    return _run(config, logdir, backend, resume, report, curves, policy)


def _run(config, logdir, backend, resume, report, curves, policy):
  """`train` in the held run directory."""
  checkpoint_path = os.path.join(logdir, CHECKPOINT)
  hyper = config.hyperparameters
  if resume:
    if not os.path.exists(checkpoint_path):
      raise ValueError(_ERR_NO_CHECKPOINT.format(path=checkpoint_path))
    state = checkpoints.read(checkpoint_path, config.flat(), policy)
  else:
    if os.path.exists(checkpoint_path):
      raise ValueError(_ERR_EXISTS.format(logdir=logdir, checkpoint=CHECKPOINT))
    state = checkpoints.State.start(policy, hyper.num_directions)
  # Before the first rollout: a run directory that cannot take the config
  # and a checkpoint (read-only, full) stops here.
  atomic_files.write_json(os.path.join(logdir, CONFIG), config.to_json())
  checkpoints.write(checkpoint_path, state, config.flat())
  if not state.validations and validation.due(
      config.validation, 0, config.iterations
  ):
    _validate(config, policy, state, backend)
    checkpoints.write(checkpoint_path, state, config.flat())

  def write_curves():
    if curves is not None:
      curves(os.path.join(logdir, CURVES), state.history, state.validations)

  table = noise.NoiseTable(config.seed)
  episode_seconds = config.episode_length * tasks.CONTROL_TIMESTEP
  for iteration in range(state.next_iteration, config.iterations):
    began = time.perf_counter()
    frozen = _with(
        policy, state.weights, state.stats, hyper.normalize_observations
    )
    difficulties = (
        curriculum.difficulties(
            config.schedule,
            config.difficulty,
            state.levels,
            config.seed,
            iteration,
        )
        if config.terrain is not None
        else None
    )
    offsets, specs = iteration_rollouts(
        config, frozen, iteration, table.size, difficulties
    )
    results = backend.run(specs)
    returns = np.array([r.total_reward for r in results]).reshape(-1, 2)
    directions = np.stack(
        [table.get(int(o), state.weights.size) for o in offsets]
    ).reshape((-1,) + state.weights.shape)
    state.weights = update.ars_update(
        state.weights,
        directions,
        returns[:, 0],
        returns[:, 1],
        hyper.top_directions,
        hyper.step_size,
        grounds(config),
    )
    state.stats = state.stats.merged(
        rollouts.stats_of(results, policy.observation_size)
    )
    state.history.append(
        _figures(
            iteration,
            results,
            returns,
            state.history,
            time.perf_counter() - began,
            difficulties,
            update.ground_tops(
                returns[:, 0],
                returns[:, 1],
                hyper.top_directions,
                grounds(config),
            ),
        )
    )
    if config.schedule == 'curriculum':
      distances = np.array([r.forward_distance for r in results])
      state.levels = curriculum.next_levels(
          state.levels,
          distances.reshape(-1, 2).mean(axis=1),
          episode_seconds,
          config.seed,
          iteration,
      )
    state.next_iteration = iteration + 1
    if validation.due(config.validation, iteration + 1, config.iterations):
      _validate(config, policy, state, backend)
    checkpoints.write(checkpoint_path, state, config.flat())
    if report:
      report(dict(state.history[-1], iterations=config.iterations))
    if (iteration + 1) % _CURVES_EVERY == 0:
      write_curves()
  write_curves()
  return _save_policies(config, logdir, policy, state)


def _validate(config, policy, state, backend) -> None:
  """Walks the run's current policy on the validation terrains; keeps it
  as the best where it walked farthest so far."""
  began = time.perf_counter()
  current = _with(
      policy,
      state.weights,
      state.stats,
      config.hyperparameters.normalize_observations,
  )
  difficulty = config.difficulty if config.terrain is not None else None
  results = backend.run(
      validation.specs(
          conditioned(config, current), config.validation, difficulty
      )
  )
  row = validation.summary(state.next_iteration, results)
  row['env_steps'] = state.history[-1]['env_steps'] if state.history else 0
  row['time_s'] = time.perf_counter() - began
  # Training's and validation's own, the run's wall clock so far.
  row['wall_time_s'] = (
      sum(h['wall_time_s'] for h in state.history)
      + sum(v['time_s'] for v in state.validations)
      + row['time_s']
  )
  state.validations.append(row)
  if validation.best(state.validations) == len(state.validations) - 1:
    state.best_weights, state.best_stats = state.weights, state.stats
  if state.history:
    state.history[-1]['validation_distance'] = row['distance_mean']


def _save_policies(config, logdir, policy, state) -> policies.LinearPolicy:
  """Writes the run's policy (and, where it is another iterate, the last)."""
  normalize = config.hyperparameters.normalize_observations
  metadata = {
      'iterations': config.iterations,
      'seed': config.seed,
      'episode_length': config.episode_length,
      'final_mean_return': state.history[-1]['return_mean']
      if state.history
      else None,
  }
  final = _with(policy, state.weights, state.stats, normalize)
  final.metadata = dict(metadata, selected_iteration=config.iterations)
  if state.validations:
    final.metadata['validation_distance'] = state.validations[-1][
        'distance_mean'
    ]
  if not config.validation.select:
    final.save(os.path.join(logdir, POLICY))
    return final
  row = state.validations[validation.best(state.validations)]
  chosen = _with(policy, state.best_weights, state.best_stats, normalize)
  chosen.metadata = dict(
      metadata,
      selected_iteration=row['iteration'],
      validation_distance=row['distance_mean'],
  )
  final.save(os.path.join(logdir, FINAL_POLICY))
  chosen.save(os.path.join(logdir, POLICY))
  return chosen


def validations(logdir: str) -> list[dict]:
  """The run's validation rows so far, from its checkpoint (none before
  its first)."""
  path = os.path.join(logdir, CHECKPOINT)
  if not os.path.exists(path):
    return []
  return checkpoints.validations(path)


def iteration_rollouts(
    config: TrainConfig,
    policy: policies.LinearPolicy,
    iteration: int,
    noise_table_size: int,
    difficulties: Optional[np.ndarray] = None,
) -> tuple[np.ndarray, list[rollouts.RolloutSpec]]:
  """Iteration `iteration`'s noise offsets (N,) and its 2N rollouts of
  `policy`: each direction with both signs, on the direction's terrain (at
  its difficulty, (N,), where the task has one), under the run's
  conditions."""
  hyper = config.hyperparameters
  policy = conditioned(config, policy)
  offsets, terrains = update.iteration_plan(
      config.seed,
      iteration,
      hyper.num_directions,
      policy.weights.size,
      noise_table_size,
  )
  walkers = [policy] * len(offsets)
  if difficulties is None:
    difficulties = [None] * len(offsets)
  if config.second_terrain is not None:
    second = second_ground(config, policy)
    difficulties = list(difficulties)
    for k in np.flatnonzero(grounds(config)):
      walkers[k], difficulties[k] = second, config.second_difficulty
  specs = [
      rollouts.RolloutSpec(
          episode_length=config.episode_length,
          noise_seed=config.seed,
          policy=walker,
          offset=int(offset),
          sign=sign,
          noise_std=hyper.noise,
          terrain_seed=int(seed),
          collect_stats=hyper.normalize_observations,
          difficulty=None if difficulty is None else float(difficulty),
      )
      for offset, seed, difficulty, walker in zip(
          offsets, terrains, difficulties, walkers
      )
      for sign in (1, -1)
  ]
  return offsets, specs


def grounds(config: TrainConfig) -> Optional[np.ndarray]:
  """Which ground (0: the task's, 1: the second) each direction walks;
  None with one ground."""
  if config.second_terrain is None:
    return None
  return curriculum.second_ground_slots(
      config.hyperparameters.num_directions, config.second_share
  ).astype(int)


def second_ground(
    config: TrainConfig, policy: policies.LinearPolicy
) -> policies.LinearPolicy:
  """`policy` walking the run's second ground: `terrain_walk` on
  `second_terrain`, with the task's other keywords (a family replaces the
  task's own ground and its shape)."""
  kwargs = {
      name: value
      for name, value in policy.task_kwargs
      if name not in _GROUND_KEYWORDS
  }
  kwargs.update(
      terrain=config.second_terrain, difficulty=config.second_difficulty
  )
  return dataclasses.replace(
      policy,
      task='terrain_walk',
      task_kwargs=policies.task_kwargs_tuple(kwargs),
  )


def conditioned(
    config: TrainConfig, policy: policies.LinearPolicy
) -> policies.LinearPolicy:
  """`policy` in training's environment: its own task keywords and the
  run's conditions."""
  if not config.conditions:
    return policy
  return dataclasses.replace(
      policy,
      task_kwargs=policies.task_kwargs_tuple(
          {**dict(policy.task_kwargs), **config.condition_kwargs}
      ),
  )


def _with(policy, weights, stats, normalize):
  """`policy` with these weights and (V2) this normaliser."""
  return dataclasses.replace(
      policy,
      weights=weights,
      obs_mean=stats.mean.copy() if normalize else policy.obs_mean,
      obs_std=stats.std.copy() if normalize else policy.obs_std,
  )


def _figures(
    iteration,
    results,
    returns,
    history,
    wall_time,
    difficulties,
    tops,
) -> dict:
  steps = sum(r.steps for r in results)
  previous = history[-1]['env_steps'] if history else 0
  figures = {
      'iteration': iteration,
      'return_mean': float(returns.mean()),
      'return_max': float(returns.max()),
      'return_min': float(returns.min()),
      # The returns the update follows: max(r+, r-) of the b best directions.
      'return_top_mean': float(
          returns[np.concatenate(tops)].max(axis=1).mean()
      ),
      'episode_length_mean': steps / len(results),
      'falls': int(sum(r.failed for r in results)),
      'diverged': int(sum(r.diverged for r in results)),
      'forward_distance_mean': float(
          np.mean([r.forward_distance for r in results])
      ),
      'env_steps': previous + steps,
      'wall_time_s': wall_time,
      'env_steps_per_second': steps / wall_time,
  }
  if difficulties is not None:
    figures['difficulty_mean'] = float(np.mean(difficulties))
  for name, value in rollouts.mean_terms(results).items():
    figures[f'reward_{name}'] = value
  return figures
