r"""Measures how fast the suite steps, against MuJoCo's own limit.

Prints a table and optionally writes JSON. The limit is raw `mujoco.mj_step`
on the task's compiled model (same terrain, robot holding its stance);
`overhead` is how much slower a control step of a dm_env environment (the
joint-space one, and the CPG one walking) is than the physics steps it
contains.

    python -m agents.benchmark --output_json=benchmark.json
"""

import json
import statistics
import time

from absl import app
from absl import flags
import mujoco
import numpy as np

from hexapod_suite import suite

_TASKS = flags.DEFINE_list('tasks', ['rough_walk', 'flat_walk'],
                           'Tasks to measure.')
_STEPS = flags.DEFINE_integer('steps', 2000, 'Control steps per repeat.',
                              lower_bound=1)
_REPEATS = flags.DEFINE_integer('repeats', 5, 'Repeats; the median is kept.',
                                lower_bound=1)
_OUTPUT_JSON = flags.DEFINE_string('output_json', None,
                                   'Where to write the figures as JSON.')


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


def main(argv):
  del argv  # Unused.
  results = [measure_task(task, _STEPS.value, _REPEATS.value)
             for task in _TASKS.value]
  header = ('task', 'raw physics steps/s', 'raw limit ctrl steps/s',
            'joints env ctrl steps/s', 'cpg env ctrl steps/s',
            'overhead joints', 'overhead cpg')
  print(' | '.join(header))
  for r in results:
    print(f"{r['task']} | {r['raw_physics_steps_per_second']:.0f} | "
          f"{r['raw_limit_control_steps_per_second']:.0f} | "
          f"{r['joints_env_control_steps_per_second']:.0f} | "
          f"{r['cpg_env_control_steps_per_second']:.0f} | "
          f"{r['joints_env_overhead_vs_raw_physics']:.2f}x | "
          f"{r['cpg_env_overhead_vs_raw_physics']:.2f}x")
  if _OUTPUT_JSON.value:
    with open(_OUTPUT_JSON.value, 'w') as f:
      json.dump({'numpy': np.__version__, 'mujoco': mujoco.__version__,
                 'results': results}, f, indent=2)


if __name__ == '__main__':
  app.run(main)
