r"""Measures the pure CPG gaits (zero RL-CPG action) on flat and rugged ground.

For each gait and task, one episode per seed; prints forward speed, duty
factor measured from foot contacts, drift, sway and early terminations.

    python -m agents.cpg_report --seeds=20 --output_json=cpg.json
"""

import concurrent.futures
import json
import os

from absl import app
from absl import flags

from agents import cpg_baseline
from agents import tables
from hexapod_suite import cpg

_GAITS = flags.DEFINE_list('gaits', sorted(cpg.GAITS), 'Gaits to measure.')
_TASKS = flags.DEFINE_list('tasks', ['flat_walk', 'rough_walk'],
                           'Tasks to measure.')
_SEEDS = flags.DEFINE_integer('seeds', 20, 'Episodes per gait and task.',
                              lower_bound=1)
_FIRST_SEED = flags.DEFINE_integer('first_seed', 50_000,
                                   'Seed of the first episode.')
_STEPS = flags.DEFINE_integer('steps', 5000, 'Control steps per episode.',
                              lower_bound=1)
_NUM_WORKERS = flags.DEFINE_integer('num_workers', os.cpu_count(),
                                    'Worker processes.', lower_bound=1)
_OUTPUT_JSON = flags.DEFINE_string('output_json', None,
                                   'Where to write every episode as JSON.')


def main(argv):
  del argv  # Unused.
  jobs = [(task, gait, _FIRST_SEED.value + i, _STEPS.value)
          for task in _TASKS.value for gait in _GAITS.value
          for i in range(_SEEDS.value)]
  for gait in _GAITS.value:
    cpg.gait(gait)  # Refuses an unknown gait before any work starts.
  with concurrent.futures.ProcessPoolExecutor(_NUM_WORKERS.value) as pool:
    episodes = list(pool.map(cpg_baseline.pure_cpg_episode, *zip(*jobs)))
  summary = cpg_baseline.summarise(episodes)
  print(tables.format_table(summary, cpg_baseline.SUMMARY_COLUMNS))
  if _OUTPUT_JSON.value:
    with open(_OUTPUT_JSON.value, 'w') as f:
      json.dump({'summary': summary, 'episodes': episodes}, f, indent=2)


if __name__ == '__main__':
  app.run(main)
