"""The walk report binary end to end."""

import json
import subprocess
import sys




def test_the_walk_report_summarises_every_controller(tmp_path):
  output = tmp_path / 'walks.json'
  result = subprocess.run(
      [sys.executable, '-m', 'agents.walk_report', '--seeds=2', '--steps=200',
       '--gaits=tripod', '--tasks=flat_walk', '--num_workers=1',
       f'--output_json={output}'], capture_output=True, text=True,
      timeout=300)
  assert result.returncode == 0, result.stderr
  assert 'cpg flat_walk tripod' in result.stdout
  report = json.loads(output.read_text())
  (row,) = report['summary']
  assert row['episodes'] == 2 and row['died'] == 0
  assert row['speed']['mean'] > 0.05
  assert row['terminations'] == {'step budget': 2}
  assert len(report['episodes']) == 2
