r"""Measures controllers on flat and rugged ground, one episode per seed.

The controllers are the pure CPG gaits (the zero RL-CPG action) and any
trained policies (`--policies`, shipped names or files). Prints forward
distance and speed, duty factor measured from foot contacts, drift, sway and
early terminations.

    python -m agents.walk_report --seeds=20 --output_json=walks.json
    python -m agents.walk_report --gaits=tripod --tasks=rough_walk \
        --policies=rl_cpg
"""

import concurrent.futures
import json
import os
import sys

from absl import app
from absl import flags

from agents import episodes as episodes_lib
from agents import policies
from agents import tables
from hexapod_suite import cpg
from hexapod_suite import suite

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
_POLICIES = flags.DEFINE_list('policies', [],
                              'Trained policies to measure too (names or '
                              'files); each on its own task and gait.')
_PURE_CPG = flags.DEFINE_bool('pure_cpg', True,
                              'Measure the pure CPG gaits.')
_OUTPUT_JSON = flags.DEFINE_string('output_json', None,
                                   'Where to write every episode as JSON.')


flags.register_validator(
    'gaits', lambda gaits: set(gaits) <= set(cpg.GAITS),
    message=f'--gaits must name gaits among {sorted(cpg.GAITS)}.')
flags.register_validator(
    'tasks', lambda names: set(names) <= {t for _, t in suite.ALL_TASKS},
    message=f'--tasks must name tasks among '
    f'{sorted(t for _, t in suite.ALL_TASKS)}.')


def main(argv):
  del argv  # Unused.
  controllers = []
  if _PURE_CPG.value:
    controllers += [episodes_lib.pure_cpg(task, gait)
                    for task in _TASKS.value for gait in _GAITS.value]
  for name in _POLICIES.value:
    try:
      policy = policies.load(name)
    except ValueError as error:
      sys.exit(f'agents.walk_report: {error}')
    policy.metadata = dict(policy.metadata, name=name)
    controllers.append(policy)
  jobs = [(policy, _FIRST_SEED.value + i, _STEPS.value)
          for policy in controllers for i in range(_SEEDS.value)]
  with concurrent.futures.ProcessPoolExecutor(_NUM_WORKERS.value) as pool:
    episodes = list(pool.map(episodes_lib.measure_episode, *zip(*jobs)))
  summary = episodes_lib.summarise(episodes)
  print(tables.format_table(summary, episodes_lib.SUMMARY_COLUMNS))
  if _OUTPUT_JSON.value:
    with open(_OUTPUT_JSON.value, 'w') as f:
      json.dump({'summary': summary, 'episodes': episodes}, f, indent=2)


if __name__ == '__main__':
  app.run(main)
