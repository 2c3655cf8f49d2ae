"""The evaluation binary end to end: outputs and bad input."""

import csv
import dataclasses
import json
import os
import signal
import subprocess
import sys
import time

import file_size_limit
import numpy as np
import processes
import pytest

from agents.ars import policies
from agents.ars import validation
from agents.measuring import episodes
from agents.measuring import evaluation
from agents.recording import rerun_log

# Real processes, training runs or long episodes: not in `-m "not slow"`.
pytestmark = pytest.mark.slow


def _evaluate(*flags):
  return subprocess.run(
      [sys.executable, '-m', 'agents.evaluate', *flags],
      capture_output=True,
      text=True,
      timeout=600,
      env=dict(os.environ, MUJOCO_GL='egl'),
  )


def test_a_tiny_evaluation_writes_every_output(tmp_path):
  output = tmp_path / 'evaluation'
  result = _evaluate(
      '--num_terrains=2',
      '--steps=100',
      '--num_workers=2',
      f'--output_dir={output}',
  )
  assert result.returncode == 0, result.stderr
  assert 'ETA' in result.stdout
  assert sorted(os.listdir(output)) == sorted(evaluation.OUTPUT_FILES)

  with open(output / 'results.csv') as f:
    rows = list(csv.DictReader(f))
  assert [(r['controller'], r['terrain']) for r in rows] == [
      (c, str(t)) for c in evaluation.CONTROLLERS for t in range(2)
  ]
  assert set(rows[0]) == set(episodes.EPISODE_COLUMNS)
  for row in rows:
    assert int(row['steps']) == 100 or row['died'] == 'True'
  cpg_rows = [r for r in rows if r['controller'] == 'cpg']
  assert all(float(r['d_y']) > 0.05 for r in cpg_rows)  # 1 s of walking.

  with open(output / 'summary.json') as f:
    summary = json.load(f)
  assert summary['config']['num_terrains'] == 2
  assert set(summary['controllers']) == set(evaluation.CONTROLLERS)
  for entry in summary['controllers'].values():
    low, high = entry['d_y']['ci95']
    assert low <= entry['d_y']['mean'] <= high
  assert set(summary['paired_vs_cpg']) == {'rl_cpg', 'rl'}
  assert 0 <= summary['paired_vs_cpg']['rl_cpg']['d_y']['wilcoxon_p'] <= 1

  table = (output / 'table.md').read_text()
  for name in evaluation.CONTROLLERS:
    assert f'| {name} |' in table and f'| {name} (paper) |' in table

  for name in evaluation.OUTPUT_FILES:
    if name.endswith('.png'):
      assert (output / name).read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'

  rrd = str(output / 'evaluation.rrd')
  verify = subprocess.run(
      [
          os.path.join(os.path.dirname(sys.executable), 'rerun'),
          'rrd',
          'verify',
          rrd,
      ],
      capture_output=True,
      text=True,
      timeout=120,
  )
  assert verify.returncode == 0, verify.stderr
  per_terrain = rerun_log.read_scalars(rrd, timeline='terrain')
  per_step = rerun_log.read_scalars(rrd, timeline='step')
  for name in evaluation.CONTROLLERS:
    steps, distance = per_terrain[f'distance/{name}']
    np.testing.assert_array_equal(steps, [0, 1])
    np.testing.assert_allclose(
        distance, [float(r['d_y']) for r in rows if r['controller'] == name]
    )
    assert len(per_step[f'figure8/{name}/roll'][1]) == 100
    assert len(per_step[f'figure8/{name}/pitch'][1]) == 100
  assert {f'figure9/{name}/abs_roll' for name in evaluation.CONTROLLERS} <= (
      rerun_log.static_entity_paths(rrd)
  )
  views = {(kind, name) for kind, name, _ in rerun_log.read_views(rrd)}
  assert ('TimeSeries', 'Figure 8: roll and pitch on terrain 0') in views
  for name in evaluation.CONTROLLERS:
    assert ('BarChart', f'{name} |roll| (Figure 9)') in views
    assert ('BarChart', f'{name} d_y per terrain, m') in views
    (bars,) = rerun_log.read_static(
        rrd, f'{evaluation.PER_TERRAIN}/{name}/d_y'
    )['BarChart:values']
    np.testing.assert_allclose(
        bars['buffer'],
        [float(r['d_y']) for r in rows if r['controller'] == name],
    )
    assert ('3D', f'{name} on terrain 0') in views
    # Terrain 0 walked again in 3D: the same episode as the evaluation's.
    scene = f'{evaluation.SCENES}/{name}/world'
    assert 'Mesh3D:vertex_normals' in rerun_log.read_static(
        rrd, f'{scene}/terrain'
    )
    torso = rerun_log.read_columns(rrd, f'{scene}/robot/torso')
    path = np.array([row[0] for row in torso['Transform3D:translation']])
    (row,) = [r for r in rows if (r['controller'], r['terrain']) == (name, '0')]
    assert len(path) == int(row['steps']) + 1
    np.testing.assert_allclose(
        path[-1, 1] - path[0, 1], float(row['d_y']), rtol=0, atol=1e-6
    )  # Rerun keeps float32.
    assert rerun_log.read_columns(rrd, f'{scene}/foot_trails/left_front')


def _joint_policy_with_wrong_observation(path):
  policy = policies.load('rl')
  policy = dataclasses.replace(
      policy,
      weights=policy.weights[:, :-1],
      obs_mean=policy.obs_mean[:-1],
      obs_std=policy.obs_std[:-1],
  )
  policy.save(str(path))


@pytest.mark.parametrize(
    'case',
    [
        'unknown controller',
        'missing file',
        'wrong action space',
        'wrong observation',
        'no path',
        'unknown policy name',
        'a policy twice',
        'no terrains',
    ],
)
def test_bad_input_fails_clearly_and_writes_nothing(tmp_path, case):
  output = tmp_path / 'evaluation'
  wrong = tmp_path / 'wrong.npz'
  _joint_policy_with_wrong_observation(wrong)
  flags, message = {
      'unknown controller': (['--controllers=rl_cpg,ppo'], '--controllers'),
      'missing file': ([f'--policy=rl_cpg={tmp_path}/none.npz'], 'none.npz'),
      # --rl_cpg_policy and --rl_policy: --policy=rl_cpg=, --policy=rl=.
      'wrong action space': (['--rl_cpg_policy=rl'], 'action space'),
      'wrong observation': ([f'--rl_policy={wrong}'], 'observation'),
      'no path': (['--policy=rl_cpg'], '--policy=rl_cpg: expected NAME=PATH'),
      'unknown policy name': (['--policy=ppo=rl'], '--policy=ppo=rl:'),
      'a policy twice': (
          ['--policy=rl=rl', '--rl_policy=rl'],
          "'rl' controller's policy is given twice",
      ),
      'no terrains': (['--num_terrains=0'], 'num_terrains'),
  }[case]
  result = _evaluate(*flags, '--steps=10', f'--output_dir={output}')
  assert result.returncode != 0
  assert message in result.stderr
  assert 'Traceback' not in result.stderr
  assert not output.exists()


@pytest.mark.parametrize('how', ['SIGINT', 'SIGTERM'])
def test_an_interrupted_evaluation_says_so_and_writes_nothing(tmp_path, how):
  output = tmp_path / 'evaluation'
  evaluator = subprocess.Popen(
      [
          sys.executable,
          '-m',
          'agents.evaluate',
          '--num_terrains=50',
          # Its first lane, 25 episodes, then five more: the signal comes
          # in mid-run (10 s to the first line here, 30 s more to the end).
          '--steps=500',
          '--num_workers=2',
          f'--output_dir={output}',
      ],
      stdout=subprocess.PIPE,
      stderr=subprocess.PIPE,
      text=True,
      env=dict(os.environ, MUJOCO_GL='egl'),
  )
  evaluator.stdout.readline()  # Its first progress line: episodes walking.
  sent = time.time()
  os.kill(evaluator.pid, getattr(signal, how))
  _, stderr = evaluator.communicate(timeout=30)
  assert time.time() - sent < 10
  assert evaluator.returncode == 130
  assert 'Traceback' not in stderr and 'interrupted' in stderr
  assert not output.exists() or not os.listdir(output)


def test_a_second_evaluation_into_a_held_folder_is_refused(tmp_path):
  output = tmp_path / 'evaluation'
  holder = processes.hold_directory(output)  # As a running evaluation does.
  try:
    second = _evaluate(
        '--num_terrains=1', '--steps=10', f'--output_dir={output}'
    )
    assert second.returncode != 0
    assert 'Traceback' not in second.stderr
    assert f'in use by process {holder.pid}' in second.stderr
    assert 'ETA' not in second.stdout  # Refused before its first episode.
  finally:
    holder.kill()
    holder.wait()


def test_an_output_dir_that_cannot_be_made_fails_before_any_episode(tmp_path):
  (tmp_path / 'file').write_text('')
  result = _evaluate(
      '--num_terrains=1',
      '--steps=10',
      f'--output_dir={tmp_path}/file/evaluation',
  )
  assert result.returncode != 0
  assert 'Traceback' not in result.stderr
  assert (
      result.stderr.strip()
      .splitlines()[-1]
      .startswith('agents.evaluate: --output_dir:')
  )
  assert 'ETA' not in result.stdout


def test_a_file_size_limit_is_one_line_and_leaves_no_partial_outputs(tmp_path):
  output = tmp_path / 'evaluation'
  output.mkdir()
  (output / 'results.csv').write_text('an earlier run')
  result = file_size_limit.run_module(
      'agents.evaluate',
      [
          '--num_terrains=2',
          '--steps=50',
          '--num_workers=1',
          f'--output_dir={output}',
      ],
      limit_bytes=20_000,
  )
  assert result.returncode == 1, result.stderr
  assert 'Traceback' not in result.stderr
  last = result.stderr.strip().splitlines()[-1]
  assert last.startswith(f"agents.evaluate: Cannot write '{output}/")
  assert 'File too large' in last
  assert os.listdir(output) == ['results.csv']
  assert (output / 'results.csv').read_text() == 'an earlier run'


def test_validation_terrains_are_for_choosing_and_say_so(tmp_path):
  result = _evaluate(
      '--validation_terrains',
      '--num_terrains=2',
      '--steps=20',
      '--controllers=cpg',
      '--noscenes',
      '--num_workers=1',
      f'--output_dir={tmp_path}',
  )
  assert result.returncode == 0, result.stderr
  with open(tmp_path / 'summary.json') as f:
    seeds = json.load(f)['config']['terrain_seeds']
  assert seeds == [int(s) for s in validation.terrain_seeds(2)]
  assert not set(seeds) & set(evaluation.terrain_seeds(0, 100))
