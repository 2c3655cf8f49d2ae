"""The benchmark's run: every `speed` measurement in order, printed as it
comes, and the report `agents.benchmark` writes.

This machine's speed drifts by tens of percent from one second to the next:
the limit (raw `mj_step`, one core) is sampled before every measurement of
the suite's rates and after the last, and its median is the limit of them
all (`_Limits`); each rate is a fraction of it, and of raw `mj_step` on as
many cores at once.
"""

import dataclasses
import os
import tempfile
from typing import Callable, Mapping, Optional, Sequence

import mujoco
import numba
import numpy as np

from agents.measuring import speed
from agents.measuring import tables
from agents.measuring import training_speed


@dataclasses.dataclass(frozen=True)
class Settings:
  """What the benchmark measures, and for how long (`agents.benchmark`'s
  flags, which say what each is)."""

  tasks: Sequence[str] = ('rough_walk', 'flat_walk')
  steps: int = 2000
  repeats: int = 5
  training_iterations: int = 6
  training_episode_length: int = 1000
  backends: Sequence[str] = ('local', 'batched')
  evaluation_episodes: int = 32
  evaluation_steps: int = 1000
  directions: Sequence[int] = (8, 32, 128)
  episode_lengths: Sequence[int] = (100, 1000)
  sweep_episode_length: int = 1000
  recording_steps: Sequence[int] = (1000, 5000)
  lane_rollouts: int = 8
  vector_envs: Sequence[int] = (16, 32, 64)


# `agents.benchmark --quick`: the headline rows only (every environment's
# overhead, the Composer env against the quadruped, a fresh process's first
# episode, the vector env at 16 envs on every core, training on 1 worker and
# on every core with both backends), shorter.
QUICK = Settings(
    steps=1000,
    repeats=3,
    training_iterations=3,
    evaluation_episodes=0,
    directions=(),
    episode_lengths=(),
    recording_steps=(),
    lane_rollouts=0,
    vector_envs=(16,),
)


def chosen_settings(quick: bool, given: Mapping[str, object]) -> Settings:
  """`QUICK` (or the full `Settings`) with the fields `given` replaced: what
  `agents.benchmark` measures for its flags."""
  return dataclasses.replace(QUICK if quick else Settings(), **given)


_ENVIRONMENT_COLUMNS = (
    ('task', 'task', ''),
    ('raw physics steps/s', 'raw_physics_steps_per_second', '.0f'),
    ('raw limit ctrl steps/s', 'raw_limit_control_steps_per_second', '.0f'),
    ('joints env ctrl steps/s', 'joints_env_control_steps_per_second', '.0f'),
    ('cpg env ctrl steps/s', 'cpg_env_control_steps_per_second', '.0f'),
    ('overhead joints', 'joints_env_overhead_vs_raw_physics', '.2f'),
    ('overhead cpg', 'cpg_env_overhead_vs_raw_physics', '.2f'),
    (
        'batched cpg ctrl steps/s (1 thread)',
        'batched_cpg_control_steps_per_second',
        '.0f',
    ),
    ('overhead batched cpg', 'batched_cpg_overhead_vs_raw_physics', '.2f'),
)
_ANCHOR_COLUMNS = (
    ('env', 'env', ''),
    ('ctrl steps/s', 'env_control_steps_per_second', '.0f'),
    ('raw ctrl steps/s', 'raw_control_steps_per_second', '.0f'),
    ('overhead vs raw physics', 'overhead_vs_raw_physics', '.2f'),
)
_RECORDING_COLUMNS = (
    ('recorded episode steps', 'steps', 'd'),
    ('unrecorded s (fastest)', 'unrecorded_episode_s', '.3f'),
    ('recorded s (fastest)', 'recorded_episode_s', '.3f'),
    ('recording overhead', 'recording_overhead', '.2f'),
    ('unrecorded s (median)', 'unrecorded_median_s', '.3f'),
    ('recorded s (median)', 'recorded_median_s', '.3f'),
)
_RATE_COLUMNS = (
    ('what', 'what', ''),
    ('cores', 'cores', 'd'),
    ('env steps/s', 'env_steps_per_second', '.0f'),
    ('fraction of the limit', 'fraction_of_limit', '.3f'),
    ('of raw on its cores at once', 'fraction_of_raw_on_its_cores', '.3f'),
)
_STAGE_COLUMNS = (
    ('stage', 'stage', ''),
    ('us per ctrl step (fastest)', 'microseconds_per_control_step', '.0f'),
    ('added us', 'added_microseconds', '.0f'),
    ('over raw physics', 'overhead_vs_raw_physics', '.2f'),
)
_LANE_COLUMNS = (
    ('rollouts', 'rollouts', 'd'),
    ('env steps/s', 'env_steps_per_second', '.0f'),
    ('fraction of the limit', 'fraction_of_limit', '.2f'),
    ('MuJoCo us/step', 'physics_us_per_control_step', '.0f'),
    ('per simulation', 'physics_us_per_simulation_step', '.1f'),
    ('limit us/step', 'limit_us_per_control_step', '.1f'),
    (
        'engine outside MuJoCo us/step',
        'engine_outside_mujoco_us_per_control_step',
        '.0f',
    ),
    (
        'policy+statistics us/step',
        'policy_and_statistics_us_per_control_step',
        '.0f',
    ),
    ('resets s', 'resets_s', '.3f'),
)
_SWEEP_COLUMNS = (
    ('directions', 'num_directions', 'd'),
    ('episode length', 'episode_length', 'd'),
    ('env steps/s', 'env_steps_per_second', '.0f'),
    ('s per iteration', 'seconds_per_iteration', '.2f'),
    ('MiB per worker', 'worker_memory_mib', '.0f'),
)

# A measured rate: what, on how many cores, env steps/s.
_Measured = tuple[str, int, float]


class _Limits:
  """The limit of `task` sampled whenever asked, from the samples `first`
  on, and with it raw `mj_step` on every core at once."""

  def __init__(self, task: str, first: Sequence[float], cores: int, steps: int):
    self._raw = speed.RawPhysics(task)
    self._steps, self.cores = steps, cores
    self.samples, self.together_samples = list(first), []
    # Daemons: an error before close() ends them with this process.
    self._together = speed.RawOnCores(task, cores) if cores > 1 else None

  def sample(self) -> None:
    self.samples.append(self._raw.control_rate(self._steps))
    if self._together is not None:
      self.together_samples.append(self._together.rate(self._steps))

  def close(self) -> tuple[float, dict[int, float]]:
    """The last sample taken; the limit, and raw `mj_step` control steps/s
    by cores (1 and every core)."""
    self.sample()
    if self._together is not None:
      self._together.close()
    limit = float(np.median(self.samples))
    return limit, {
        1: limit,
        self.cores: (
            float(np.median(self.together_samples))
            if self.together_samples
            else limit
        ),
    }


def _rate(
    what: str,
    cores: int,
    env_steps_per_second: float,
    limit: float,
    raw_on_cores: dict[int, float],
) -> dict:
  return {
      'what': what,
      'cores': cores,
      'env_steps_per_second': env_steps_per_second,
      'fraction_of_limit': env_steps_per_second / (limit * cores),
      'fraction_of_raw_on_its_cores': env_steps_per_second
      / raw_on_cores[cores],
  }


def _anchors(limit_task: dict, settings: Settings) -> list[dict]:
  """The Composer environment against dm_control's quadruped: steady
  state, and a fresh process's first episode."""
  task = limit_task['task']
  anchors = [
      speed.quadruped_overhead(settings.steps, settings.repeats),
      {
          'env': f'{task} CPG env, steady state',
          'env_control_steps_per_second': limit_task[
              'cpg_env_control_steps_per_second'
          ],
          'raw_control_steps_per_second': limit_task[
              'raw_limit_control_steps_per_second'
          ],
          'overhead_vs_raw_physics': limit_task[
              'cpg_env_overhead_vs_raw_physics'
          ],
      },
  ]
  with tempfile.TemporaryDirectory() as cache:
    for state in ('rhythm cache empty', 'rhythm cache filled'):
      anchors.append(
          dict(
              speed.first_episode_overhead(task, cache),
              env=f"{task} CPG env, a fresh process's first "
              f'episode, {state}',
          )
      )
  return anchors


def _one_core_rates(limit_task: dict) -> list[_Measured]:
  """The environments' rates `speed.measure_task` measured."""
  task, episodes = limit_task['task'], limit_task['batched_episodes']
  measured = [
      (
          f'{task} joint-space env',
          1,
          limit_task['joints_env_control_steps_per_second'],
      ),
      (f'{task} CPG env', 1, limit_task['cpg_env_control_steps_per_second']),
      (
          f'{task} CPG, batched engine ({episodes} episodes)',
          1,
          limit_task['batched_cpg_control_steps_per_second'],
      ),
  ]
  if 'vector_env_steps_per_second' in limit_task:
    measured.append(
        (
            f'{task} vector env (make_vec, {episodes} envs, ' 'num_threads=1)',
            1,
            limit_task['vector_env_steps_per_second'],
        )
    )
  return measured


def _vector_rates_on_cores(
    task: str, settings: Settings, limits: _Limits
) -> list[_Measured]:
  measured = []
  for num_envs in settings.vector_envs if limits.cores > 1 else ():
    limits.sample()
    measured.append(
        (
            f'{task} vector env ({num_envs} envs, num_threads={limits.cores})',
            limits.cores,
            speed.vector_rate_on_cores(
                task, num_envs, limits.cores, settings.steps // 4
            ),
        )
    )
  return measured


def _training_rates(settings: Settings, limits: _Limits) -> list[dict]:
  """Training with each backend on 1 worker and on every core."""
  training = []
  for backend in settings.backends if settings.training_iterations else ():
    for workers in sorted({1, limits.cores}):
      limits.sample()
      training.append(
          training_speed.training_rate(
              workers,
              iterations=settings.training_iterations,
              episode_length=settings.training_episode_length,
              backend=backend,
          )
      )
  return training


def _evaluation_rates(settings: Settings, limits: _Limits) -> list[dict]:
  evaluations = []
  for backend in settings.backends if settings.evaluation_episodes else ():
    limits.sample()
    evaluations.append(
        training_speed.evaluation_rate(
            limits.cores,
            settings.evaluation_episodes,
            settings.evaluation_steps,
            backend,
        )
    )
  return evaluations


def _show_limits(
    limits: _Limits,
    limit: float,
    raw_on_cores: dict[int, float],
    task: str,
    show: Callable[[str], None],
) -> None:
  samples, together, cores = (
      limits.samples,
      limits.together_samples,
      limits.cores,
  )
  show(
      f'\nlimit: {limit:.0f} control steps/s per core ({task}, raw '
      f'mj_step; median of {len(samples)} samples, {min(samples):.0f} to '
      f'{max(samples):.0f})'
  )
  if together:
    show(
        f'raw mj_step on {cores} cores at once: '
        f'{raw_on_cores[cores]:.0f} control steps/s '
        f'({raw_on_cores[cores] / (cores * limit):.2f} of {cores} x the '
        f'limit; median of {len(together)}, {min(together):.0f} to '
        f'{max(together):.0f})'
    )


def _show_comparisons(
    training: list[dict],
    evaluations: list[dict],
    backends: Sequence[str],
    cores: int,
    show: Callable[[str], None],
) -> None:
  """Training's scaling over cores and between backends; evaluation's
  episodes per minute."""

  def rate(backend: str, workers: int) -> Optional[float]:
    return next(
        (
            t['env_steps_per_second']
            for t in training
            if t['backend'] == backend and t['num_workers'] == workers
        ),
        None,
    )

  for backend in backends if cores > 1 else ():
    one, every = rate(backend, 1), rate(backend, cores)
    if one is not None and every is not None:
      show(
          f'training scaling ({backend}), {cores} workers over 1: '
          f'{every / one:.2f}x'
      )
  if training and len(backends) > 1:
    first, last = backends[0], backends[-1]
    show(
        f'training on {cores} cores, {last} over {first}: '
        f'{rate(last, cores) / rate(first, cores):.2f}x'
    )
  for evaluation in evaluations:
    show(
        f"evaluation ({evaluation['backend']}): "
        f"{evaluation['episodes_per_minute']:.1f} episodes/min of "
        f"{evaluation['steps']} steps, "
        f"{evaluation['episodes_per_minute_at_5000_steps']:.1f}/min at "
        '5000 steps'
    )


def _scaling(settings: Settings, backend: str, cores: int) -> list[dict]:
  """Training throughput on every core by directions, then by episode
  length."""
  by_directions = [
      training_speed.training_rate(
          cores,
          iterations=3,
          episode_length=settings.sweep_episode_length,
          num_directions=directions,
          backend=backend,
      )
      for directions in settings.directions
  ]
  return by_directions + [
      training_speed.training_rate(
          cores, iterations=3, episode_length=length, backend=backend
      )
      for length in settings.episode_lengths
  ]


def run(settings: Settings, show: Callable[[str], None] = print) -> dict:
  """Measures everything `agents.benchmark` reports, printing each table
  (through `show`) as it is measured; returns the report."""
  cores = os.cpu_count()
  environments = [
      speed.measure_task(task, settings.steps, settings.repeats)
      for task in settings.tasks
  ]
  show(tables.format_table(environments, _ENVIRONMENT_COLUMNS))
  limit_task = environments[0]
  task = limit_task['task']
  anchors = _anchors(limit_task, settings)
  show(
      "\nthe Composer environment against dm_control's quadruped "
      '(control steps/s over raw mj_step of the same model)'
  )
  show(tables.format_table(anchors, _ANCHOR_COLUMNS))
  stages = speed.composer_step_costs(
      task, settings.steps // 2, 2 * settings.repeats
  )
  show(f'\nwhere a Composer control step goes ({task})')
  show(tables.format_table(stages, _STAGE_COLUMNS))
  lanes = []
  if settings.lane_rollouts:
    lanes.append(
        training_speed.lane_step_costs(
            settings.lane_rollouts, episode_length=settings.sweep_episode_length
        )
    )
    show(
        "\nwhere a training lane's control step goes (one worker's "
        'rollouts, shipped rl_cpg perturbed, in this process; median of 3)'
    )
    show(tables.format_table(lanes, _LANE_COLUMNS))
  limits = _Limits(task, limit_task['raw_limit_samples'], cores, settings.steps)
  measured = _one_core_rates(limit_task)
  if 'vector_env_steps_per_second' in limit_task:
    measured += _vector_rates_on_cores(task, settings, limits)
  training = _training_rates(settings, limits)
  measured += [
      (
          f"training {t['backend']}, workers={t['num_workers']}",
          t['num_workers'],
          t['env_steps_per_second'],
      )
      for t in training
  ]
  evaluations = _evaluation_rates(settings, limits)
  measured += [
      (
          f"evaluation {e['backend']}, workers={cores}",
          cores,
          e['env_steps_per_second'],
      )
      for e in evaluations
  ]
  limit, raw_on_cores = limits.close()
  rates = [
      _rate(what, used, rate, limit, raw_on_cores)
      for what, used, rate in measured
  ]
  _show_limits(limits, limit, raw_on_cores, task, show)
  show(tables.format_table(rates, _RATE_COLUMNS))
  _show_comparisons(training, evaluations, settings.backends, cores, show)
  backend = settings.backends[-1] if settings.backends else 'local'
  scaling = _scaling(settings, backend, cores)
  if scaling:
    show(
        f'\ntraining throughput ({backend}) on {cores} workers, by '
        'directions and episode length (median of 2 timed iterations each)'
    )
    show(tables.format_table(scaling, _SWEEP_COLUMNS))
  recordings = [
      speed.recording_overhead(
          'rl_cpg', settings.tasks[0], steps, settings.repeats
      )
      for steps in settings.recording_steps
  ]
  if recordings:
    show('\n' + tables.format_table(recordings, _RECORDING_COLUMNS))
  return {
      'numpy': np.__version__,
      'numba': numba.__version__,
      'mujoco': mujoco.__version__,
      'cores': cores,
      'limit_control_steps_per_second_per_core': limit,
      'limit_samples': limits.samples,
      'raw_on_all_cores_control_steps_per_second': raw_on_cores[cores],
      'raw_on_all_cores_samples': limits.together_samples,
      'environments': environments,
      'anchors': anchors,
      'composer_step_costs': stages,
      'lane_step_costs': lanes,
      'rates': rates,
      'training': training,
      'evaluation': evaluations,
      'scaling': scaling,
      'recording': recordings,
  }
