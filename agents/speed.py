"""Step rates of the suite against MuJoCo's own limit, measured."""

import dataclasses
import statistics
import tempfile
import time

import mujoco
import numpy as np

from agents import ars
from agents import episodes
from agents import evaluation
from agents import recording
from agents import rerun_log
from agents import rollouts
from agents import training
from hexapod_suite import suite
from hexapod_suite import tasks

_SETTLE_S = 0.3  # s between timed episodes.


def _control_rate(env, action, steps: int) -> float:
  env.reset()
  start = time.perf_counter()
  for _ in range(steps):
    if env.step(action).last():
      env.reset()
  return steps / (time.perf_counter() - start)


def measure_task(task: str, steps: int, repeats: int, seed: int = 0) -> dict:
  """Median raw physics and control step rates of one task (steps/s).

  The joint-space environment holds the standing pose; the CPG environment
  walks the pure tripod gait (zero action).
  """
  joints = suite.load(suite.DOMAIN, task,
                      task_kwargs={'random': seed, 'action_space': 'joints'})
  walking = suite.load(suite.DOMAIN, task, task_kwargs={'random': seed})
  substeps = int(round(joints.control_timestep()
                       / joints.physics.model.opt.timestep))
  stand = joints.task.walker.standing_joint_angles
  zero = np.zeros(walking.action_spec().shape)
  raw_rates, joint_rates, cpg_rates = [], [], []
  for _ in range(repeats):
    joints.reset()
    model = joints.physics.model.ptr
    data = mujoco.MjData(model)
    data.qpos[:] = joints.physics.data.qpos
    data.ctrl[:] = joints.physics.data.ctrl
    physics_steps = steps * substeps
    start = time.perf_counter()
    for _ in range(physics_steps):
      mujoco.mj_step(model, data)
    raw_rates.append(physics_steps / (time.perf_counter() - start))
    joint_rates.append(_control_rate(joints, stand, steps))
    cpg_rates.append(_control_rate(walking, zero, steps))
  raw = statistics.median(raw_rates)
  joint_rate = statistics.median(joint_rates)
  cpg_rate = statistics.median(cpg_rates)
  return {
      'task': task,
      'substeps_per_control_step': substeps,
      'raw_physics_steps_per_second': raw,
      'raw_limit_control_steps_per_second': raw / substeps,
      'joints_env_control_steps_per_second': joint_rate,
      'cpg_env_control_steps_per_second': cpg_rate,
      'joints_env_overhead_vs_raw_physics': raw / substeps / joint_rate,
      'cpg_env_overhead_vs_raw_physics': raw / substeps / cpg_rate,
  }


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


def training_rate(num_workers: int, iterations: int = 3,
                  episode_length: int = 1000, backend: str = 'local',
                  num_directions: int = 8) -> dict:
  """Env steps/s of ARS training with the default run's settings.

  The first iteration (worker start-up) is left out of the rate. Also the
  resident memory of each worker at the end (the one process of a batched
  run), MiB.
  """
  config = dataclasses.replace(
      training.TrainConfig(), iterations=iterations,
      episode_length=episode_length,
      hyperparameters=dataclasses.replace(
          ars.ARSConfig(), num_directions=num_directions,
          top_directions=num_directions))
  figures = []
  runner = rollouts.make_backend(backend, num_workers)
  try:
    with tempfile.TemporaryDirectory() as logdir:
      training.train(config, logdir, runner, report=figures.append)
    memory = [_resident_mib(pid) for pid in runner.worker_pids()]
  finally:
    runner.close()
  timed = figures[1:] or figures
  steps = sum(f['env_steps_per_second'] * f['wall_time_s'] for f in timed)
  return {'num_workers': num_workers, 'backend': backend,
          'num_directions': num_directions, 'episode_length': episode_length,
          'env_steps_per_second': steps / sum(f['wall_time_s'] for f in timed),
          'seconds_per_iteration': float(np.mean([f['wall_time_s']
                                                  for f in timed])),
          'worker_memory_mib': float(np.mean(memory)) if memory else None}


def evaluation_rate(num_workers: int, episodes: int, steps: int,
                    backend: str = 'local') -> dict:
  """Episodes per minute of `agents.evaluation` (pure CPG, rugged terrains).

  The workers are started before the clock does, as in a long evaluation.
  """
  controllers = evaluation.make_controllers(['cpg'], 'rough_walk', 'tripod',
                                            {})
  name = backend
  backend = rollouts.make_backend(name, num_workers)
  try:
    evaluation.evaluate(controllers, evaluation.terrain_seeds(1, num_workers),
                        1, backend)
    start = time.perf_counter()
    results = evaluation.evaluate(
        controllers, evaluation.terrain_seeds(0, episodes), steps, backend)
    elapsed = time.perf_counter() - start
  finally:
    backend.close()
  env_steps = sum(r.row['steps'] for r in results)
  return {'backend': name, 'num_workers': num_workers, 'episodes': episodes,
          'steps': steps, 'episodes_per_minute': 60 * episodes / elapsed,
          'env_steps_per_second': env_steps / elapsed,
          'episodes_per_minute_at_5000_steps':
              60 * env_steps / elapsed / tasks.EPISODE_STEPS}


def _plain_episode(policy, seed: int, steps: int) -> None:
  env = episodes.walk_environment(policy, seed, steps)
  time_step = env.reset()
  for _ in range(steps):
    time_step = env.step(policy(time_step))
    if time_step.last():
      break
  env.close()


def recording_overhead(controller: str, task: str, steps: int,
                       repeats: int, seed: int = 0) -> dict:
  """Wall time of a recorded episode (to a finished .rrd) over the same
  episode unrecorded, both from building the environment on.

  The two alternate, each after a pause that lets Rerun's writer threads
  finish, and the fastest of each is compared: on a shared machine single
  runs vary by tens of percent, and the minimum is what the work costs.
  """
  policy = episodes.controller(controller, task, 'tripod')
  plain, recorded = [], []
  with tempfile.TemporaryDirectory() as directory:
    for _ in range(repeats):
      time.sleep(_SETTLE_S)
      start = time.perf_counter()
      _plain_episode(policy, seed, steps)
      plain.append(time.perf_counter() - start)
      time.sleep(_SETTLE_S)
      start = time.perf_counter()
      with rerun_log.RunLog('benchmark', f'{directory}/episode.rrd',
                            timeline='step') as log:
        recording.record(policy, seed, steps, log)
      recorded.append(time.perf_counter() - start)
  return {'controller': controller, 'task': task, 'steps': steps,
          'unrecorded_episode_s': min(plain),
          'recorded_episode_s': min(recorded),
          'unrecorded_median_s': statistics.median(plain),
          'recorded_median_s': statistics.median(recorded),
          'recording_overhead': min(recorded) / min(plain)}
