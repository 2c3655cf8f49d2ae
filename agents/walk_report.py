r"""Measures controllers on flat and rugged ground, one episode per seed.

The controllers are the pure CPG gaits (the zero RL-CPG action) and any
trained policies (`--policies`, shipped names or files). Prints forward
distance and speed, duty factor measured from foot contacts, drift, sway and
early terminations: the means over seeds of `episodes.measure`'s figures
(`evaluation.summarise`, whose JSON also holds their 95% intervals).

    python -m agents.walk_report --seeds=20 --output_json=walks.json
    python -m agents.walk_report --gaits=tripod --tasks=rough_walk \
        --policies=rl_cpg
    python -m agents.walk_report --tasks=flat_walk --seeds=1 \
        --gait_diagrams=docs
"""

import os
import re
import sys

from absl import app
from absl import flags
import numpy as np

from agents.ars import policies
from agents.cli import backend_flags
from agents.cli import output_flags
from agents.measuring import episodes
from agents.measuring import evaluation
from agents.measuring import figures
from agents.measuring import tables
from hexapod_suite import atomic_files
from hexapod_suite import cpg
from hexapod_suite import suite

_PROGRAM = 'agents.walk_report'

_GAITS = flags.DEFINE_list('gaits', sorted(cpg.GAITS), 'Gaits to measure.')
_TASKS = flags.DEFINE_list(
    'tasks', ['flat_walk', 'rough_walk'], 'Tasks to measure.'
)
_SEEDS = flags.DEFINE_integer(
    'seeds', 20, 'Episodes per gait and task.', lower_bound=1
)
_FIRST_SEED = flags.DEFINE_integer(
    'first_seed', 50_000, 'Seed of the first episode.'
)
_STEPS = flags.DEFINE_integer(
    'steps', 5000, 'Control steps per episode.', lower_bound=1
)
_POLICIES = flags.DEFINE_list(
    'policies',
    [],
    'Trained policies to measure too (names or '
    'files); each on its own task and gait.',
)
_PURE_CPG = flags.DEFINE_bool('pure_cpg', True, 'Measure the pure CPG gaits.')
_GAIT_DIAGRAMS = flags.DEFINE_string(
    'gait_diagrams',
    None,
    "A folder for each controller's gait diagram "
    "(three cycles of its first seed's episode, from the foot contacts).",
)
# The figures of `episodes.measure`, summarised per controller.
_COLUMNS = (
    'd_y',
    'speed',
    'duty_factor',
    'abs_d_x',
    'max_abs_heading',
    'mean_abs_roll',
    'mean_abs_pitch',
)


def _mean(column: str):
  return lambda row: row[column]['mean']


_TABLE = (
    ('controller', 'controller', ''),
    ('d_y m', _mean('d_y'), '.3f'),
    ('speed m/s', _mean('speed'), '.3f'),
    ('duty', _mean('duty_factor'), '.3f'),
    ('duty expected', 'expected_duty_factor', '.3f'),
    ('mean |d_x| m', _mean('abs_d_x'), '.3f'),
    ('max |heading| rad', _mean('max_abs_heading'), '.3f'),
    ('mean |roll| rad', _mean('mean_abs_roll'), '.4f'),
    ('mean |pitch| rad', _mean('mean_abs_pitch'), '.4f'),
    ('died', lambda row: f"{row['died']}/{row['episodes']}", ''),
    ('ends', lambda row: str(row['terminations']), ''),
)


flags.register_validator(
    'gaits',
    lambda gaits: set(gaits) <= set(cpg.GAITS),
    message=f'--gaits must name gaits among {sorted(cpg.GAITS)}.',
)
flags.register_validator(
    'tasks',
    lambda names: set(names) <= {t for _, t in suite.ALL_TASKS},
    message=f'--tasks must name tasks among '
    f'{sorted(t for _, t in suite.ALL_TASKS)}.',
)


def _diagram_path(label: str) -> str:
  """gait_<label>.png in --gait_diagrams, the label's spaces and path
  characters (a policy given as a file) made underscores."""
  return os.path.join(
      _GAIT_DIAGRAMS.value,
      'gait_' + re.sub(r'[^A-Za-z0-9_.-]', '_', label) + '.png',
  )


def _write_gait_diagrams(controllers) -> None:
  """gait_<label>.png per controller: its first seed's episode again (the
  same ground and start), three cycles after the first second."""
  for label, policy in controllers.items():
    seconds = figures.gait_diagram_seconds(policy.gait)
    steps = min(
        _STEPS.value, int(round((1.0 + seconds) / policy.control_timestep)) + 1
    )
    trajectory = episodes.record_episode(policy, _FIRST_SEED.value, steps)
    path = _diagram_path(label)
    with atomic_files.atomic_path(path) as temporary:
      figures.gait_diagram(
          temporary,
          trajectory.contacts,
          policy.control_timestep,
          f'{label}, seed {_FIRST_SEED.value}',
          seconds=seconds,
      )
    print(f'gait diagram: {path}')


def main(argv):
  del argv  # Unused.
  output_flags.check(_PROGRAM)
  if _GAIT_DIAGRAMS.value:
    try:
      os.makedirs(_GAIT_DIAGRAMS.value, exist_ok=True)
      atomic_files.check_writable(_diagram_path('check'))
    except OSError as error:
      sys.exit(f'{_PROGRAM}: --gait_diagrams: {error}')
  controllers = {}
  if _PURE_CPG.value:
    for task in _TASKS.value:
      for gait in _GAITS.value:
        controllers[f'cpg {task} {gait}'] = episodes.pure_cpg(task, gait)
  for name in _POLICIES.value:
    try:
      policy = policies.load(name)
    except ValueError as error:
      sys.exit(f'{_PROGRAM}: {error}')
    controllers[f'{name} {policy.task} {policy.gait}'] = policy
  jobs = [
      episodes.EpisodeJob(
          label,
          policy,
          terrain=i,
          seed=_FIRST_SEED.value + i,
          steps=_STEPS.value,
      )
      for label, policy in controllers.items()
      for i in range(_SEEDS.value)
  ]
  backend = backend_flags.make_backend()
  try:
    results = backend.run(jobs)
  finally:
    backend.close()
  summary = evaluation.summarise(
      results, np.random.RandomState(0), columns=_COLUMNS
  )['controllers']
  rows = [
      {
          'controller': label,
          'expected_duty_factor': cpg.GAITS[policy.gait].duty_factor,
          **summary[label],
      }
      for label, policy in controllers.items()
  ]
  print(tables.format_table(rows, _TABLE))
  # The JSON first: it holds the measurement, the diagrams only show it.
  output_flags.write(
      _PROGRAM,
      {'summary': rows, 'episodes': [result.row for result in results]},
  )
  if _GAIT_DIAGRAMS.value:
    _write_gait_diagrams(controllers)


if __name__ == '__main__':
  app.run(main)
