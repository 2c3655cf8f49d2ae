"""The ladder's measurements: success, exact paired tests, the sweep binary."""

import csv
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from agents.measuring import evaluation
from agents.measuring import statistics
from agents.measuring import sweep

# Real processes, training runs or long episodes: not in `-m "not slow"`.
pytestmark = pytest.mark.slow


def test_mcnemar_counts_only_discordant_pairs():
  a = np.array([True, True, True, False, True])
  b = np.array([False, False, False, False, True])
  test = statistics.mcnemar_exact(a, b)
  assert (test['only_first'], test['only_second']) == (3, 0)
  assert test['p'] == pytest.approx(0.25)  # 2 * (1/2)^3.
  assert statistics.mcnemar_exact(a, a)['p'] == 1.0
  many = statistics.mcnemar_exact(np.ones(20, bool), np.zeros(20, bool))
  assert many['p'] == pytest.approx(2 * 0.5**20)


def test_exact_interval_of_a_proportion():
  low, high = statistics.proportion_interval(0, 10)
  assert low == 0.0 and high == pytest.approx(1 - 0.025**0.1)
  low, high = statistics.proportion_interval(5, 10)
  assert low < 0.5 < high and low == pytest.approx(1 - high)


def test_success_is_the_distance_limit_or_two_metres_alive():
  row = {'termination': 'time_limit', 'd_y': 1.99, 'died': False}
  assert not evaluation.succeeded(row)
  assert evaluation.succeeded(dict(row, d_y=2.0))
  assert evaluation.succeeded(dict(row, termination='distance', d_y=0.5))
  assert not evaluation.succeeded(
      dict(row, termination='yaw', d_y=2.5, died=True)
  )


def test_a_tiny_sweep_writes_its_table_figure_and_episodes(tmp_path):
  output = tmp_path / 'sweep'
  result = subprocess.run(
      [
          sys.executable,
          '-m',
          'agents.evaluate',
          '--sweep',
          '--families=rugged,stairs',
          '--sweep_difficulties=0,1',
          '--controllers=cpg_tripod,cpg_wave',
          '--num_terrains=2',
          '--steps=80',
          '--num_workers=2',
          f'--output_dir={output}',
      ],
      capture_output=True,
      text=True,
      timeout=600,
  )
  assert result.returncode == 0, result.stderr
  assert {
      sweep.CSV_FILE,
      sweep.EPISODES_FILE,
      sweep.JSON_FILE,
      sweep.FIGURE_FILE,
  } <= set(os.listdir(output))
  assert (output / sweep.FIGURE_FILE).read_bytes()[:4] == b'\x89PNG'
  with open(output / sweep.CSV_FILE) as f:
    cells = list(csv.DictReader(f))
  assert [
      (c['family'], float(c['difficulty']), c['controller']) for c in cells
  ] == [
      (family, d, name)
      for family in ('rugged', 'stairs')
      for d in (0.0, 1.0)
      for name in ('cpg_tripod', 'cpg_wave')
  ]
  rows = sweep.read_rows(str(output / sweep.EPISODES_FILE))
  assert len(rows) == 16
  for cell in cells:
    group = [
        r
        for r in rows
        if (r['family'], r['difficulty'], r['controller'])
        == (cell['family'], float(cell['difficulty']), cell['controller'])
    ]
    assert int(cell['died']) == sum(r['died'] for r in group)
    assert float(cell['d_y']) == pytest.approx(
        np.mean([r['d_y'] for r in group])
    )
    low, high = float(cell['d_y_low']), float(cell['d_y_high'])
    assert low <= float(cell['d_y']) <= high
    paired = cell['controller'] != sweep.BASELINE
    assert np.isnan(float(cell['died_mcnemar_p'])) != paired
  # The wave gait is slower than the tripod on the same ground.
  tripod = [r['d_y'] for r in rows if r['controller'] == 'cpg_tripod']
  wave = [r['d_y'] for r in rows if r['controller'] == 'cpg_wave']
  assert np.mean(wave) < np.mean(tripod)
  with open(output / sweep.JSON_FILE) as f:
    assert json.load(f)['config']['families'] == ['rugged', 'stairs']


def test_table_2_at_any_terrain_setting(tmp_path):
  output = tmp_path / 'steps'
  result = subprocess.run(
      [
          sys.executable,
          '-m',
          'agents.evaluate',
          '--terrain=steps',
          '--difficulty=0.8',
          '--controllers=rl_cpg,cpg',
          '--num_terrains=2',
          '--steps=60',
          '--num_workers=1',
          f'--output_dir={output}',
      ],
      capture_output=True,
      text=True,
      timeout=600,
  )
  assert result.returncode == 0, result.stderr
  with open(output / 'summary.json') as f:
    summary = json.load(f)
  assert summary['config']['task'] == 'terrain_walk'
  assert (summary['config']['terrain'], summary['config']['difficulty']) == (
      'steps',
      0.8,
  )
  assert set(summary['mcnemar_vs_cpg']['rl_cpg']) == {'died', 'success'}
  assert summary['controllers']['cpg']['success'] == 0  # 0.6 s: not 2 m.
  table = (output / 'table.md').read_text()
  assert '| Success |' in table and 'exact McNemar' in table
