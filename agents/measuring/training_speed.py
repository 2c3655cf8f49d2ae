"""Training and evaluation rates of the suite, measured: a training lane
part by part, ARS training's env steps/s, evaluation's episodes per minute.
"""

import dataclasses
import statistics
import tempfile
import time
from typing import Mapping

import numpy as np

from agents.ars import noise
from agents.ars import policies
from agents.ars import rollouts
from agents.ars import training
from agents.ars import update
from agents.backends import factory
from agents.measuring import evaluation
from agents.measuring import speed
from hexapod_suite import batched as batched_engine
from hexapod_suite import tasks


def lane_step_costs(
    rollouts_per_lane: int = 8,
    episode_length: int = 1000,
    repeats: int = 3,
    policy: str = 'rl_cpg',
    seed: int = 0,
) -> dict:
  """Where a training lane's control step goes.

  A lane is one worker's share of an ARS iteration (the default run's 16
  rollouts on 2 workers: 8), here the shipped `policy` perturbed as training
  perturbs it, on training terrains, walked by the batched engine in this
  process. Per control step of the lane: MuJoCo (and per simulation), the
  engine outside MuJoCo, and the policy, filter and statistics around it; the
  resets; the lane's env steps/s against the limit sampled before and after
  it.
  Medians over `repeats` lanes after one that warms up.
  """
  if rollouts_per_lane < 2 or rollouts_per_lane % 2:
    raise ValueError(
        'A lane walks both signs of each direction: '
        'rollouts_per_lane must be even, got '
        f'{rollouts_per_lane}.'
    )
  walker_policy = policies.load(policy)
  raw = speed.RawPhysics(walker_policy.task, seed)
  engine = _TimedWalk(
      walker_policy.task,
      {
          **dict(walker_policy.task_kwargs),
          'action_space': walker_policy.action_space,
          'gait': walker_policy.gait,
          'time_limit': episode_length * tasks.CONTROL_TIMESTEP,
      },
      nthread=1,
  )
  config = _train_config(episode_length, rollouts_per_lane // 2, seed=seed)
  samples = []
  for repeat in range(repeats + 1):
    _, specs = training.iteration_rollouts(
        config, walker_policy, repeat, noise.DEFAULT_SIZE
    )
    limit = raw.control_rate(episode_length)
    engine.seconds = dict.fromkeys(engine.seconds, 0.0)
    start = time.perf_counter()
    results = rollouts.run_rollouts(engine, specs)
    wall = time.perf_counter() - start
    limit = (limit + raw.control_rate(episode_length)) / 2
    samples.append(_lane_figures(results, wall, engine.seconds, limit))
  engine.close()
  timed = samples[1:] or samples
  figures = {
      key: statistics.median(sample[key] for sample in timed)
      for key in timed[0]
  }
  return dict(
      figures,
      rollouts=rollouts_per_lane,
      episode_length=episode_length,
      samples=timed,
  )


class _TimedWalk(batched_engine.BatchedWalk):
  """The batched engine, timed: `seconds` sums the wall time of its resets,
  of its steps, and of MuJoCo within the steps."""

  def __init__(self, *args, **kwargs):
    super().__init__(*args, **kwargs)
    self.seconds = {'reset': 0.0, 'step': 0.0, 'physics': 0.0}

  def _timed(self, part: str, function, *args, **kwargs):
    start = time.perf_counter()
    try:
      return function(*args, **kwargs)
    finally:
      self.seconds[part] += time.perf_counter() - start

  def reset(self, *args, **kwargs):
    return self._timed('reset', super().reset, *args, **kwargs)

  def step(self, actions):
    return self._timed('step', super().step, actions)

  def _step_physics(self, ids, rows):
    return self._timed('physics', super()._step_physics, ids, rows)


def _lane_figures(
    results, wall: float, seconds: Mapping[str, float], limit: float
) -> dict:
  """One lane's figures from its rollouts' `results`, its `wall` time and
  the engine's (`_TimedWalk.seconds`), against `limit` (control steps/s)."""
  simulation_steps = sum(result.steps for result in results)
  control_steps = max(result.steps for result in results)
  rate = simulation_steps / wall
  return {
      'limit_control_steps_per_second': limit,
      'env_steps_per_second': rate,
      'fraction_of_limit': rate / limit,
      'physics_us_per_simulation_step': 1e6
      * seconds['physics']
      / simulation_steps,
      'limit_us_per_control_step': 1e6 / limit,
      'physics_us_per_control_step': 1e6 * seconds['physics'] / control_steps,
      'engine_outside_mujoco_us_per_control_step': 1e6
      * (seconds['step'] - seconds['physics'])
      / control_steps,
      'policy_and_statistics_us_per_control_step': 1e6
      * (wall - seconds['reset'] - seconds['step'])
      / control_steps,
      'resets_s': seconds['reset'],
  }


def _train_config(
    episode_length: int, num_directions: int, **fields
) -> training.TrainConfig:
  """The default run's training settings but for its episode length, its
  directions (every one of them in each update) and `fields`."""
  return dataclasses.replace(
      training.TrainConfig(),
      episode_length=episode_length,
      hyperparameters=dataclasses.replace(
          update.ARSConfig(),
          num_directions=num_directions,
          top_directions=num_directions,
      ),
      **fields,
  )


def _resident_mib(pid: int) -> float:
  """Resident memory of process `pid` (Linux /proc), MiB; NaN elsewhere."""
  try:
    with open(f'/proc/{pid}/status') as f:
      for line in f:
        if line.startswith('VmRSS:'):
          return int(line.split()[1]) / 1024
  except OSError:
    pass
  return float('nan')


def training_rate(
    num_workers: int,
    iterations: int = 3,
    episode_length: int = 1000,
    backend: str = 'local',
    num_directions: int = 8,
) -> dict:
  """Env steps/s of ARS training with the default run's settings.

  The median over iterations (this machine's iterations vary by tens of
  percent) and the mean; the first iteration (worker start-up) is left
  out. Also the resident memory of each worker at the end (this process
  when it runs the rollouts itself), MiB.
  """
  config = _train_config(episode_length, num_directions, iterations=iterations)
  figures = []
  runner = factory.make_backend(backend, num_workers)
  try:
    with tempfile.TemporaryDirectory() as logdir:
      training.train(config, logdir, runner, report=figures.append)
    memory = [_resident_mib(pid) for pid in runner.worker_pids()]
  finally:
    runner.close()
  timed = figures[1:] or figures
  steps = sum(f['env_steps_per_second'] * f['wall_time_s'] for f in timed)
  return {
      'num_workers': num_workers,
      'backend': backend,
      'num_directions': num_directions,
      'episode_length': episode_length,
      'env_steps_per_second': statistics.median(
          f['env_steps_per_second'] for f in timed
      ),
      'mean_env_steps_per_second': steps / sum(f['wall_time_s'] for f in timed),
      'seconds_per_iteration': float(
          np.mean([f['wall_time_s'] for f in timed])
      ),
      'worker_memory_mib': float(np.mean(memory)) if memory else None,
  }


def evaluation_rate(
    num_workers: int, episodes: int, steps: int, backend: str = 'local'
) -> dict:
  """Episodes per minute of `agents.evaluation` (pure CPG, rugged terrains).

  The workers are started before the clock does, as in a long evaluation.
  """
  controllers = evaluation.make_controllers(['cpg'], 'rough_walk', 'tripod', {})
  name = backend
  backend = factory.make_backend(name, num_workers)
  try:
    evaluation.evaluate(
        controllers, evaluation.terrain_seeds(1, num_workers), 1, backend
    )
    start = time.perf_counter()
    results = evaluation.evaluate(
        controllers, evaluation.terrain_seeds(0, episodes), steps, backend
    )
    elapsed = time.perf_counter() - start
  finally:
    backend.close()
  env_steps = sum(r.row['steps'] for r in results)
  return {
      'backend': name,
      'num_workers': num_workers,
      'episodes': episodes,
      'steps': steps,
      'episodes_per_minute': 60 * episodes / elapsed,
      'env_steps_per_second': env_steps / elapsed,
      'episodes_per_minute_at_5000_steps': 60
      * env_steps
      / elapsed
      / tasks.EPISODE_STEPS,
  }
