"""The gait report binary, end to end on a tiny setting."""

import json
import subprocess
import sys

import pytest

# A real process of the binary: not in `-m "not slow"`.
pytestmark = pytest.mark.slow


def test_the_gait_report_prints_and_writes_both_parts(tmp_path):
  output = tmp_path / 'gaits.json'
  result = subprocess.run(
      [
          sys.executable,
          '-m',
          'agents.gait_report',
          '--tasks=flat_walk',
          '--switch_points=2',
          '--episodes=1',
          '--seconds=11',
          '--selector_difficulties=0.5',
          '--selector_seeds=1',
          '--selector_steps=200',
          '--threads=1',
          f'--output_json={output}',
      ],
      capture_output=True,
      text=True,
      timeout=300,
  )
  assert result.returncode == 0, result.stderr
  assert 'flat_walk: 0 of 1 episodes ended early' in result.stdout
  assert 'selector against fixed gaits, rugged:' in result.stdout
  report = json.loads(output.read_text())
  assert len(report['rhythm']) == 6
  assert all(
      row['foot_speed_over_steady_max'] <= 1.001 for row in report['rhythm']
  )
  assert len(report['flat_walk']['segments']) == 2
  assert {row['controller'] for row in report['selector']['summary']} == {
      'cpg_tripod',
      'cpg_tetrapod',
      'cpg_wave',
      'selector',
  }
