"""The evaluation harness: metrics, statistics and the binary end to end."""

import csv
import dataclasses
import functools
import json
import os
import subprocess
import sys

import numpy as np
import pytest

import crash_once
from agents.ars import policies
from agents.ars import update
from agents.backends import lanes
from agents.backends import local
from agents.measuring import episodes
from agents.measuring import evaluation
from agents.measuring import metrics
from agents.measuring import statistics
from agents.recording import rerun_log
from hexapod_suite import suite


def test_metrics_of_a_known_path():
  steps = np.arange(101)[:, None]
  # 2 m forward, 0.3 m to the right, rising 1 cm: a straight line.
  positions = np.hstack([0.003 * steps, 0.02 * steps, 0.1 + 1e-4 * steps])
  assert metrics.forward_distance(positions) == pytest.approx(2.0)
  assert metrics.lateral_offset(positions) == pytest.approx(0.3)
  assert metrics.horizontal_displacement(positions) == pytest.approx(
      np.hypot(2.0, 0.3))
  time = np.arange(100) * 0.01
  attitudes = np.stack([0.02 * np.sin(2 * np.pi * time),
                        np.full(100, -0.01), np.zeros(100)], axis=1)
  roll, pitch, heading = metrics.mean_absolute(attitudes)
  # Mean |sin| over whole periods is 2/pi.
  assert roll == pytest.approx(0.02 * 2 / np.pi, rel=1e-2)
  assert pitch == pytest.approx(0.01)
  assert heading == 0


def test_energy_and_cost_of_transport():
  work = metrics.energy(np.full(500, 6.0), 0.01)  # 6 W for 5 s.
  assert work == pytest.approx(30.0)
  assert metrics.cost_of_transport(work, mass=2.0, distance=1.5) == (
      pytest.approx(30.0 / (2.0 * 9.81 * 1.5)))
  assert metrics.cost_of_transport(work, mass=2.0, distance=0.0) == np.inf


def test_bootstrap_interval_covers_the_mean_and_narrows_with_data():
  rng = np.random.RandomState(0)
  few = rng.normal(1.0, 1.0, size=20)
  many = rng.normal(1.0, 1.0, size=2000)
  low, high = statistics.bootstrap_interval(few, np.random.RandomState(1))
  assert low < np.mean(few) < high
  low_many, high_many = statistics.bootstrap_interval(
      many, np.random.RandomState(1))
  assert low_many < 1.0 < high_many
  assert high_many - low_many < (high - low) / 5


def test_weighted_mean_counts_steps():
  # Two episodes: 100 steps at 0.01 rad, 300 steps at 0.03 rad.
  assert statistics.weighted_mean([0.01, 0.03], [100, 300]) == (
      pytest.approx(0.025))


def test_paired_difference_and_wilcoxon():
  rng = np.random.RandomState(0)
  base = rng.normal(2.0, 0.5, size=30)
  better = base + 0.2 + rng.normal(0, 0.05, size=30)
  test = statistics.paired_difference(better, base, np.random.RandomState(0))
  assert test['mean'] == pytest.approx(0.2, abs=0.03)
  assert test['ci95'][0] > 0
  assert test['wilcoxon_p'] < 1e-4
  assert test['greater'] == 30 and test['pairs'] == 30
  assert statistics.wilcoxon_p_value(np.zeros(5)) == 1.0


def test_terrain_seeds_are_distinct_and_never_trained_on():
  seeds = evaluation.terrain_seeds(0, 1000)
  assert len(set(seeds.tolist())) == 1000
  assert seeds.max() < update.TRAINING_SEEDS[0]
  np.testing.assert_array_equal(seeds, evaluation.terrain_seeds(0, 1000))
  assert not np.array_equal(seeds, evaluation.terrain_seeds(1, 1000))


def test_every_controller_starts_on_the_same_ground_at_the_same_place():
  starts = []
  for action_space in ('cpg', 'joints'):
    env = suite.load('hexapod', 'rough_walk',
                     task_kwargs={'random': 123, 'action_space': action_space})
    env.reset()
    starts.append((np.array(env.physics.model.hfield_data),
                   np.array(env.physics.bind(
                       env.task.walker.root_body).xpos)))
    env.close()
  np.testing.assert_array_equal(starts[0][0], starts[1][0])
  np.testing.assert_array_equal(starts[0][1], starts[1][1])


def test_results_do_not_depend_on_the_backend_or_the_workers():
  controllers = evaluation.make_controllers(
      ['cpg', 'rl_cpg', 'rl'], 'rough_walk', 'tripod',
      {'rl_cpg': 'rl_cpg', 'rl': 'rl'})
  seeds = evaluation.terrain_seeds(3, 2)
  rows, attitudes = [], []
  for backend in (local.LocalBackend(1), local.LocalBackend(2),
                  lanes.BatchedBackend(2)):
    results = evaluation.evaluate(controllers, seeds, 40, backend)
    rows.append([r.row for r in results])
    attitudes.append(np.concatenate([r.attitudes for r in results]))
    backend.close()
  assert rows[0] == rows[1] == rows[2]
  np.testing.assert_array_equal(attitudes[0], attitudes[2])
  assert [(r['controller'], r['terrain']) for r in rows[0]] == [
      ('cpg', 0), ('cpg', 1), ('rl_cpg', 0), ('rl_cpg', 1), ('rl', 0),
      ('rl', 1)]


def _evaluate(*flags):
  return subprocess.run(
      [sys.executable, '-m', 'agents.evaluate', *flags],
      capture_output=True, text=True, timeout=600,
      env=dict(os.environ, MUJOCO_GL='egl'))


def test_a_tiny_evaluation_writes_every_output(tmp_path):
  output = tmp_path / 'evaluation'
  result = _evaluate('--num_terrains=2', '--steps=100', '--num_workers=2',
                     f'--output_dir={output}')
  assert result.returncode == 0, result.stderr
  assert 'ETA' in result.stdout
  assert sorted(os.listdir(output)) == sorted(evaluation.OUTPUT_FILES)

  with open(output / 'results.csv') as f:
    rows = list(csv.DictReader(f))
  assert [(r['controller'], r['terrain']) for r in rows] == [
      (c, str(t)) for c in evaluation.CONTROLLERS for t in range(2)]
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
  verify = subprocess.run([os.path.join(os.path.dirname(sys.executable),
                                        'rerun'), 'rrd', 'verify', rrd],
                          capture_output=True, text=True, timeout=120)
  assert verify.returncode == 0, verify.stderr
  per_terrain = rerun_log.read_scalars(rrd, timeline='terrain')
  per_step = rerun_log.read_scalars(rrd, timeline='step')
  for name in evaluation.CONTROLLERS:
    steps, distance = per_terrain[f'distance/{name}']
    np.testing.assert_array_equal(steps, [0, 1])
    np.testing.assert_allclose(
        distance, [float(r['d_y']) for r in rows if r['controller'] == name])
    assert len(per_step[f'figure8/{name}/roll'][1]) == 100
    assert len(per_step[f'figure8/{name}/pitch'][1]) == 100
  assert {f'figure9/{name}/abs_roll' for name in evaluation.CONTROLLERS} <= (
      rerun_log.static_entity_paths(rrd))


def _joint_policy_with_wrong_observation(path):
  policy = policies.load('rl')
  policy = dataclasses.replace(
      policy, weights=policy.weights[:, :-1], obs_mean=policy.obs_mean[:-1],
      obs_std=policy.obs_std[:-1])
  policy.save(str(path))


@pytest.mark.parametrize('case', ['unknown controller', 'missing file',
                                  'wrong action space', 'wrong observation',
                                  'no terrains'])
def test_bad_input_fails_clearly_and_writes_nothing(tmp_path, case):
  output = tmp_path / 'evaluation'
  wrong = tmp_path / 'wrong.npz'
  _joint_policy_with_wrong_observation(wrong)
  flags, message = {
      'unknown controller': (['--controllers=rl_cpg,ppo'], '--controllers'),
      'missing file': ([f'--rl_cpg_policy={tmp_path}/none.npz'],
                       'none.npz'),
      'wrong action space': (['--rl_cpg_policy=rl'], 'action space'),
      'wrong observation': ([f'--rl_policy={wrong}'], 'observation'),
      'no terrains': (['--num_terrains=0'], 'num_terrains'),
  }[case]
  result = _evaluate(*flags, '--steps=10', f'--output_dir={output}')
  assert result.returncode != 0
  assert message in result.stderr
  assert 'Traceback' not in result.stderr
  assert not output.exists()


class _CrashOnceBackend(local.LocalBackend):

  def run(self, specs, function, progress=None):
    return super().run(
        specs, functools.partial(crash_once.crash_once_then, function),
        progress)


def test_a_killed_episode_worker_is_replaced_and_its_episode_redone(
    tmp_path, monkeypatch):
  monkeypatch.setenv(crash_once.MARKER, str(tmp_path / 'crashed'))
  controllers = evaluation.make_controllers(['cpg'], 'flat_walk', 'tripod', {})
  backend = _CrashOnceBackend(2)
  results = evaluation.evaluate(controllers, [5, 6], 30, backend)
  backend.close()
  assert (tmp_path / 'crashed').exists()
  assert backend.restarts == 1
  assert [r.row['seed'] for r in results] == [5, 6]
  assert [r.row['steps'] for r in results] == [30, 30]
