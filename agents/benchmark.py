r"""Measures how fast the suite steps, against MuJoCo's own limit.

Prints a table and optionally writes JSON. The limit is raw `mujoco.mj_step`
on the task's compiled model (same terrain, robot holding its stance);
`overhead` is how much slower a control step of a dm_env environment (the
joint-space one, and the CPG one walking) is than the physics steps it
contains. Then the env steps/s of ARS training (the default run's settings)
with one worker and with every core, and the scaling between them.

    python -m agents.benchmark --output_json=benchmark.json
"""

import json
import os

from absl import app
from absl import flags
import mujoco
import numpy as np

from agents import speed
from agents import tables

_TASKS = flags.DEFINE_list('tasks', ['rough_walk', 'flat_walk'],
                           'Tasks to measure.')
_STEPS = flags.DEFINE_integer('steps', 2000, 'Control steps per repeat.',
                              lower_bound=1)
_REPEATS = flags.DEFINE_integer('repeats', 5, 'Repeats; the median is kept.',
                                lower_bound=1)
_TRAINING_ITERATIONS = flags.DEFINE_integer(
    'training_iterations', 4,
    'ARS iterations of the default run timed with 1 worker and with every '
    'core (the first is start-up and not counted); 0 skips it.',
    lower_bound=0)
_OUTPUT_JSON = flags.DEFINE_string('output_json', None,
                                   'Where to write the figures as JSON.')

_TRAINING_COLUMNS = (
    ('training workers', lambda r: r['num_workers'], 'd'),
    ('env steps/s', lambda r: r['env_steps_per_second'], '.0f'),
    ('s per iteration', lambda r: r['seconds_per_iteration'], '.2f'),
)

_COLUMNS = (
    ('task', lambda r: r['task'], ''),
    ('raw physics steps/s', lambda r: r['raw_physics_steps_per_second'], '.0f'),
    ('raw limit ctrl steps/s',
     lambda r: r['raw_limit_control_steps_per_second'], '.0f'),
    ('joints env ctrl steps/s',
     lambda r: r['joints_env_control_steps_per_second'], '.0f'),
    ('cpg env ctrl steps/s',
     lambda r: r['cpg_env_control_steps_per_second'], '.0f'),
    ('overhead joints', lambda r: r['joints_env_overhead_vs_raw_physics'],
     '.2f'),
    ('overhead cpg', lambda r: r['cpg_env_overhead_vs_raw_physics'], '.2f'),
)


def main(argv):
  del argv  # Unused.
  results = [speed.measure_task(task, _STEPS.value, _REPEATS.value)
             for task in _TASKS.value]
  print(tables.format_table(results, _COLUMNS))
  training_rates = []
  if _TRAINING_ITERATIONS.value:
    for workers in sorted({1, os.cpu_count()}):
      training_rates.append(speed.training_rate(
          workers, iterations=_TRAINING_ITERATIONS.value))
    print(tables.format_table(training_rates, _TRAINING_COLUMNS))
    if len(training_rates) > 1:
      scaling = (training_rates[-1]['env_steps_per_second']
                 / training_rates[0]['env_steps_per_second'])
      print(f'training scaling, {os.cpu_count()} workers over 1: '
            f'{scaling:.2f}x')
  if _OUTPUT_JSON.value:
    with open(_OUTPUT_JSON.value, 'w') as f:
      json.dump({'numpy': np.__version__, 'mujoco': mujoco.__version__,
                 'environments': results, 'training': training_rates}, f,
                indent=2)


if __name__ == '__main__':
  app.run(main)
