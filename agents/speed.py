"""Step rates of the suite against MuJoCo's own limit, measured."""

import dataclasses
import statistics
import tempfile
import time

import mujoco
import numpy as np

from agents import rollouts
from agents import training
from hexapod_suite import suite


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


def training_rate(num_workers: int, iterations: int = 3,
                  episode_length: int = 1000, backend: str = 'local') -> dict:
  """Env steps/s of ARS training with the default run's settings.

  The first iteration (worker start-up) is left out of the rate.
  """
  config = dataclasses.replace(training.TrainConfig(),
                               iterations=iterations,
                               episode_length=episode_length)
  figures = []
  runner = rollouts.make_backend(backend, num_workers)
  try:
    with tempfile.TemporaryDirectory() as logdir:
      training.train(config, logdir, runner, report=figures.append)
  finally:
    runner.close()
  timed = figures[1:] or figures
  steps = sum(f['env_steps_per_second'] * f['wall_time_s'] for f in timed)
  return {'num_workers': num_workers, 'backend': backend,
          'env_steps_per_second': steps / sum(f['wall_time_s'] for f in timed),
          'seconds_per_iteration': float(np.mean([f['wall_time_s']
                                                  for f in timed]))}
