"""The studies' record: every finished seed's tables, kept in the repository.

A study's run folders hold every checkpoint and are not committed, so they
end with the machine that ran them. The record keeps what the report reads
of each finished seed, its validation curve and its evaluation episodes, in
a folder shaped as a study's tables are (`<record>/<config>/curves.csv` and
`results.csv`, `runner`'s columns). A seed the record holds is not trained
again: a study goes on from the record on any machine, and the report can
be rebuilt from it alone.
"""

import csv
import os
from typing import Callable, Optional, Sequence

from agents.studies import configs
from agents.studies import runner
from hexapod_suite import atomic_files

ARCHIVE_DIR = os.path.join('docs', 'study_runs')
# The column naming a row's training seed in each table.
SEED_COLUMNS = {runner.CURVES: 'seed', runner.RESULTS: 'training_seed'}
_COLUMNS = {
    runner.CURVES: runner.CURVE_COLUMNS,
    runner.RESULTS: runner.RESULT_COLUMNS,
}


def read_table(folder: str, name: str, table: str) -> list[dict]:
  """The rows of configuration `name`'s `table` in a study or record
  folder; none where it has no such table."""
  path = os.path.join(folder, name, table)
  if not os.path.exists(path):
    return []
  with open(path, newline='') as f:
    return list(csv.DictReader(f))


def merged_table(folders: Sequence[str], name: str, table: str) -> list[dict]:
  """`table` of configuration `name` over `folders`: each training seed's
  rows from the last folder that holds the seed."""
  by_seed = {}
  for folder in folders:
    rows = read_table(folder, name, table)
    for seed in dict.fromkeys(row[SEED_COLUMNS[table]] for row in rows):
      by_seed[seed] = [r for r in rows if r[SEED_COLUMNS[table]] == seed]
  return [row for rows in by_seed.values() for row in rows]


def seeds(record: str, config: configs.StudyConfig) -> set[int]:
  """The training seeds whose episodes the record holds."""
  return {
      int(row['training_seed'])
      for row in read_table(record, config.name, runner.RESULTS)
  }


def store(
    record: str, study: str, config: configs.StudyConfig, seed: int
) -> None:
  """Copies `seed`'s rows of the study's tables into the record, in place
  of any it held of that seed (each table written whole or not at all)."""
  folder = os.path.join(record, config.name)
  os.makedirs(folder, exist_ok=True)
  for table, column in SEED_COLUMNS.items():
    kept = [
        row
        for row in read_table(record, config.name, table)
        if row[column] != str(seed)
    ]
    new = [
        row
        for row in read_table(study, config.name, table)
        if row[column] == str(seed)
    ]
    # Sorting is stable: each seed's rows keep their order.
    rows = sorted(kept + new, key=lambda row: int(row[column]))
    with atomic_files.atomic_path(os.path.join(folder, table)) as temporary:
      with open(temporary, 'w', newline='') as f:
        writer = csv.DictWriter(f, fieldnames=_COLUMNS[table])
        writer.writeheader()
        writer.writerows(rows)


def run(
    record: str,
    study: str,
    config: configs.StudyConfig,
    seeds_to_run: Sequence[int],
    backend,
    plan: runner.Plan = runner.Plan(),
    report: Optional[Callable[[str], None]] = None,
    **options,
) -> None:
  """`runner.run` of each of `seeds_to_run` the record lacks, each stored
  in the record as soon as it is measured; `options` go to `runner.run`."""
  held = seeds(record, config)
  for seed in [0] if not config.trains else seeds_to_run:
    if seed in held:
      if report is not None:
        report(f'{config.name} seed {seed}: measured, in {record}')
      continue
    runner.run(study, config, [seed], backend, plan, report, **options)
    store(record, study, config, seed)
