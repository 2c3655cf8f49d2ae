"""Step rates of the suite against MuJoCo's own limit, measured."""

import statistics
import time

import mujoco
import numpy as np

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
