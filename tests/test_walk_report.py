"""The walk report binary end to end."""

import json
import os
import subprocess
import sys

import pytest

from agents.ars import policies

# Real processes, training runs or long episodes: not in `-m "not slow"`.
pytestmark = pytest.mark.slow


def test_the_walk_report_summarises_every_controller(tmp_path):
  output = tmp_path / 'walks.json'
  result = subprocess.run(
      [
          sys.executable,
          '-m',
          'agents.walk_report',
          '--seeds=2',
          '--steps=200',
          '--gaits=tripod',
          '--tasks=flat_walk',
          '--num_workers=1',
          f'--output_json={output}',
      ],
      capture_output=True,
      text=True,
      timeout=300,
  )
  assert result.returncode == 0, result.stderr
  assert 'cpg flat_walk tripod' in result.stdout
  report = json.loads(output.read_text())
  (row,) = report['summary']
  assert row['episodes'] == 2 and row['died'] == 0
  assert row['speed']['mean'] > 0.05
  assert row['terminations'] == {'step budget': 2}
  assert len(report['episodes']) == 2


def test_gait_diagrams_of_a_policy_file_and_its_json(tmp_path):
  """A policy given as a path labels its diagram by the path: the file name
  must not follow the path's folders."""
  policy = tmp_path / 'run' / 'policy.npz'
  policy.parent.mkdir()
  policies.load('rl_cpg').save(str(policy))
  output = tmp_path / 'walks.json'
  diagrams = tmp_path / 'diagrams'
  result = subprocess.run(
      [
          sys.executable,
          '-m',
          'agents.walk_report',
          '--seeds=1',
          '--steps=60',
          '--nopure_cpg',
          f'--policies={policy}',
          '--num_workers=1',
          f'--gait_diagrams={diagrams}',
          f'--output_json={output}',
      ],
      capture_output=True,
      text=True,
      timeout=300,
  )
  assert result.returncode == 0, result.stderr
  assert len(json.loads(output.read_text())['episodes']) == 1
  (name,) = os.listdir(diagrams)
  assert name.startswith('gait_') and name.endswith('.png')
  assert (diagrams / name).read_bytes()[:4] == b'\x89PNG'


def test_an_output_json_that_cannot_be_written_fails_before_walking(tmp_path):
  result = subprocess.run(
      [
          sys.executable,
          '-m',
          'agents.walk_report',
          '--seeds=1',
          '--steps=60',
          '--gaits=tripod',
          '--tasks=flat_walk',
          '--num_workers=1',
          f'--output_json={tmp_path}/missing/walks.json',
      ],
      capture_output=True,
      text=True,
      timeout=300,
  )
  assert result.returncode != 0
  assert 'Traceback' not in result.stderr
  assert result.stderr.strip().splitlines()[-1] == (
      f'agents.walk_report: --output_json: Cannot write '
      f"'{tmp_path}/missing/walks.json': No such file or directory."
  )
  assert 'cpg flat_walk tripod' not in result.stdout  # Nothing was walked.
