"""The difficulty sweep: every terrain family x difficulty x controller.

Each (family, difficulty) is an evaluation of Section 4.2's kind: every
controller walks the same terrains from the same start. Per cell it reports
the distance with a bootstrap interval, Died (Section 3.3's failures) and
success (`evaluation.succeeded`) with exact intervals, the termination
reasons, and exact McNemar tests of Died and success against the pure
tripod CPG on the same terrains. Used before training to calibrate the
ladder, and after it to compare controllers across it.
"""

import collections
import csv
import json
import os
from typing import Callable, Mapping, Optional, Sequence

import numpy as np

from agents.measuring import episodes
from agents.measuring import evaluation
from agents.measuring import figures
from agents.measuring import statistics
from hexapod_suite import atomic_files
from hexapod_suite import terrain_families

FAMILIES = tuple(terrain_families.FAMILIES)
DIFFICULTIES = (0.0, 0.2, 0.4, 0.6, 0.8, 1.0)
# The ladder's calibration: the pure gaits and the paper's RL-CPG.
CALIBRATION = ('cpg_tripod', 'cpg_tetrapod', 'cpg_wave', 'rl_cpg')
BASELINE = 'cpg_tripod'
TASK = 'terrain_walk'
CSV_FILE = 'difficulty_sweep.csv'
EPISODES_FILE = 'difficulty_sweep_episodes.csv'
JSON_FILE = 'difficulty_sweep.json'
FIGURE_FILE = 'difficulty_sweep.png'
_EPISODE_COLUMNS = (
    ('family', 'difficulty') + episodes.EPISODE_COLUMNS + ('success',)
)
_CELL_COLUMNS = (
    'family',
    'difficulty',
    'controller',
    'episodes',
    'd_y',
    'd_y_low',
    'd_y_high',
    'energy_j',
    'energy_j_low',
    'energy_j_high',
    'died',
    'died_low',
    'died_high',
    'success',
    'success_low',
    'success_high',
    'terminations',
    'died_mcnemar_p',
    'success_mcnemar_p',
)


def run(
    controller_names: Sequence[str],
    families: Sequence[str],
    difficulties: Sequence[float],
    seeds: Sequence[int],
    steps: int,
    backend,
    policy_paths: Optional[Mapping[str, str]] = None,
    progress: Optional[Callable[[int, int], None]] = None,
) -> list[dict]:
  """Every controller on every seed of every (family, difficulty): one row
  per episode, `evaluation`'s figures plus family, difficulty, success."""
  cells = []
  for family in families:
    controllers = evaluation.make_controllers(
        controller_names,
        TASK,
        'tripod',
        policy_paths or {},
        {'terrain': family},
    )
    for difficulty in difficulties:
      cell = {'family': family, 'difficulty': float(difficulty)}
      cells.append((cell, controllers, float(difficulty)))
  return evaluation.walk_cells(cells, seeds, steps, backend, progress)


def summarise(
    rows: Sequence[dict],
    random_state: np.random.RandomState,
    baseline: str = BASELINE,
) -> list[dict]:
  """One entry per (family, difficulty, controller), in the rows' order."""
  cells = collections.defaultdict(list)
  for row in rows:
    cells[row['family'], row['difficulty'], row['controller']].append(row)
  entries = []
  for (family, difficulty, name), group in cells.items():
    group = sorted(group, key=lambda r: r['terrain'])
    reference = sorted(
        cells.get((family, difficulty, baseline), []),
        key=lambda r: r['terrain'],
    )
    distances = np.array([r['d_y'] for r in group])
    died = np.array([bool(r['died']) for r in group])
    success = np.array([bool(r['success']) for r in group])
    entry = {
        'family': family,
        'difficulty': difficulty,
        'controller': name,
        'episodes': len(group),
        'd_y': float(distances.mean()),
    }
    entry['d_y_low'], entry['d_y_high'] = statistics.bootstrap_interval(
        distances, random_state
    )
    work = np.array([r['energy_j'] for r in group])
    entry['energy_j'] = float(work.mean())
    entry['energy_j_low'], entry['energy_j_high'] = (
        statistics.bootstrap_interval(work, random_state)
    )
    for outcome, values in (('died', died), ('success', success)):
      entry[outcome] = int(values.sum())
      entry[f'{outcome}_low'], entry[f'{outcome}_high'] = (
          statistics.proportion_interval(int(values.sum()), len(values))
      )
      paired = (
          name != baseline
          and len(reference) == len(group)
          and [r['terrain'] for r in reference] == [r['terrain'] for r in group]
      )
      entry[f'{outcome}_mcnemar_p'] = (
          statistics.mcnemar_exact(
              values, [bool(r[outcome]) for r in reference]
          )['p']
          if paired
          else float('nan')
      )
    entry['terminations'] = dict(
        collections.Counter(r['termination'] for r in group)
    )
    entries.append(entry)
  return entries


def write_outputs(
    output_dir: str, rows: Sequence[dict], summary: Sequence[dict], config: dict
) -> None:
  """The per-cell CSV, the per-episode CSV, the JSON and the figure, all or
  none (`atomic_files.atomic_paths`, the JSON last)."""
  os.makedirs(output_dir, exist_ok=True)
  with atomic_files.atomic_paths(
      [
          os.path.join(output_dir, name)
          for name in (JSON_FILE, EPISODES_FILE, CSV_FILE, FIGURE_FILE)
      ]
  ) as (json_path, episodes_path, cells_path, figure_path):
    evaluation.write_table(episodes_path, _EPISODE_COLUMNS, rows)
    evaluation.write_table(
        cells_path,
        _CELL_COLUMNS,
        [dict(e, terminations=json.dumps(e['terminations'])) for e in summary],
    )
    with open(json_path, 'w') as f:
      json.dump({'config': config, 'cells': summary}, f, indent=2)
    figures.difficulty_sweep(figure_path, summary)


def read_rows(path: str) -> list[dict]:
  """Per-episode rows of an `EPISODES_FILE`, typed as `run` returns them
  (so sweeps of different controllers can be summarised together)."""
  with open(path, newline='') as f:
    rows = list(csv.DictReader(f))
  for row in rows:
    for key in (
        'difficulty',
        'd_y',
        'd_x',
        'abs_d_x',
        'mean_abs_roll',
        'mean_abs_pitch',
        'energy_j',
        'cost_of_transport',
        'return',
    ):
      row[key] = float(row[key])
    for key in ('terrain', 'seed', 'steps'):
      row[key] = int(row[key])
    for key in ('died', 'success'):
      row[key] = row[key] == 'True'
  return rows


def markdown(summary: Sequence[dict], controllers: Sequence[str]) -> str:
  """A table per family: distance, Died, success and energy of each
  controller at each difficulty."""
  lines = []
  by_family = collections.defaultdict(list)
  for entry in summary:
    by_family[entry['family']].append(entry)
  for family, entries in by_family.items():
    lines += [
        '',
        f'**{family}**',
        '',
        '| difficulty | ' + ' | '.join(controllers) + ' |',
        '| --- |' + ' --- |' * len(controllers),
    ]
    cells = {(e['difficulty'], e['controller']): e for e in entries}
    for difficulty in sorted({e['difficulty'] for e in entries}):
      row = [f'{difficulty:.1f}']
      for name in controllers:
        e = cells.get((difficulty, name))
        row.append(
            ''
            if e is None
            else f"{e['d_y']:.2f} m, died {e['died']}, ok {e['success']}"
            f"/{e['episodes']}, {e['energy_j'] / 1000:.2f} kJ"
        )
      lines.append('| ' + ' | '.join(row) + ' |')
  return '\n'.join(lines[1:]) + '\n'
