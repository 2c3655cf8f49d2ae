"""The agents' measuring functions, on the real simulator."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from agents.measuring import episodes
from agents.measuring import speed


def test_a_pure_cpg_episode_walks_and_is_measured():
  policy = episodes.pure_cpg('flat_walk', 'tripod')
  job = episodes.EpisodeJob('cpg', policy, terrain=0, seed=0, steps=300)
  row = episodes.run_episode(job).row
  assert row['steps'] == 300
  assert row['termination'] == 'step budget'
  assert not row['died']
  assert row['d_y'] > 0.2 and row['speed'] == pytest.approx(row['d_y'] / 3)
  assert abs(row['duty_factor'] - 0.5) < 0.08  # The tripod's.
  assert row['return'] > 0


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


def test_speed_measures_both_environments():
  figures = speed.measure_task('flat_walk', steps=50, repeats=1)
  assert figures['substeps_per_control_step'] == 2
  for key in ('raw_physics_steps_per_second',
              'joints_env_control_steps_per_second',
              'cpg_env_control_steps_per_second',
              'batched_cpg_control_steps_per_second'):
    assert figures[key] > 0
  assert len(figures['raw_limit_samples']) == 1


def test_the_composer_step_costs_add_up_stage_by_stage():
  rows = speed.composer_step_costs('flat_walk', steps=30, repeats=1)
  assert [row['stage'] for row in rows][0] == 'raw mj_step'
  assert rows[-1]['stage'] == '+ CPGAction: the CPG environment'
  assert len(rows) == 6
  assert rows[0]['overhead_vs_raw_physics'] == 1.0
  total = rows[0]['microseconds_per_control_step']
  for row in rows[1:]:
    total += row['added_microseconds']
    assert row['microseconds_per_control_step'] == pytest.approx(total)
  # Composer and the suite's code add time to the physics they step.
  assert rows[-1]['overhead_vs_raw_physics'] > 1.0


def test_a_training_lane_is_timed_part_by_part():
  figures = speed.lane_step_costs(rollouts_per_lane=2, episode_length=20,
                                  repeats=1)
  assert figures['rollouts'] == 2 and len(figures['samples']) == 1
  for key in ('env_steps_per_second', 'physics_us_per_simulation_step',
              'engine_outside_mujoco_us_per_control_step',
              'policy_and_statistics_us_per_control_step', 'resets_s'):
    assert figures[key] > 0
  # Both rollouts walk all 20 steps: MuJoCo steps two simulations a step.
  assert figures['physics_us_per_control_step'] == pytest.approx(
      2 * figures['physics_us_per_simulation_step'])
  with pytest.raises(ValueError, match='even'):
    speed.lane_step_costs(rollouts_per_lane=3)


def test_the_benchmark_prints_and_writes_every_figure(tmp_path):
  output = tmp_path / 'benchmark.json'
  result = subprocess.run(
      [sys.executable, '-m', 'agents.benchmark', '--tasks=rough_walk',
       '--steps=20', '--repeats=1', '--training_iterations=2',
       '--evaluation_episodes=2', '--evaluation_steps=20', '--directions=8',
       '--episode_lengths=20', '--sweep_episode_length=20',
       '--recording_steps=20', f'--output_json={output}'],
      capture_output=True, text=True, timeout=600,
      env=dict(os.environ, MUJOCO_GL='egl'))
  assert result.returncode == 0, result.stderr
  assert 'fraction of the limit' in result.stdout
  assert 'where a Composer control step goes' in result.stdout
  figures = json.loads(output.read_text())
  assert len(figures['composer_step_costs']) == 6
  assert "where a training lane's control step goes" in result.stdout
  assert figures['lane_step_costs'][0]['rollouts'] == 8
  assert figures['limit_control_steps_per_second_per_core'] > 0
  limit = figures['limit_control_steps_per_second_per_core']
  # One sample with the environments, one before each of 4 training and 2
  # evaluation measurements, one after the last.
  assert len(figures['limit_samples']) == 8
  assert limit == np.median(figures['limit_samples'])
  whats = [rate['what'] for rate in figures['rates']]
  assert whats[:3] == ['rough_walk joint-space env', 'rough_walk CPG env',
                       'rough_walk CPG, batched engine (16 episodes)']
  assert 'training local, workers=1' in whats and (
      'training batched, workers=1' in whats)
  cores = figures['cores']
  together = figures['raw_on_all_cores_control_steps_per_second']
  if cores > 1:
    # MuJoCo on every core at once, sampled with each of the limit's
    # samples after the first.
    assert len(figures['raw_on_all_cores_samples']) == 7
    assert together == np.median(figures['raw_on_all_cores_samples']) > 0
    assert 'raw mj_step on' in result.stdout
  for rate in figures['rates']:
    assert rate['fraction_of_limit'] == pytest.approx(
        rate['env_steps_per_second'] / (limit * rate['cores']))
    assert rate['fraction_of_raw_on_its_cores'] == pytest.approx(
        rate['env_steps_per_second']
        / (limit if rate['cores'] == 1 else together))
  assert [e['backend'] for e in figures['evaluation']] == ['local', 'batched']
  assert all(e['episodes_per_minute'] > 0 for e in figures['evaluation'])
  assert [(s['num_directions'], s['episode_length'])
          for s in figures['scaling']] == [(8, 20), (8, 20)]
  assert all(s['worker_memory_mib'] > 50 for s in figures['scaling'])
  assert figures['recording'][0]['recording_overhead'] > 0
