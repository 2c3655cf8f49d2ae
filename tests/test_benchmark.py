"""The benchmark binary prints and writes every figure."""

import dataclasses
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from agents.measuring import speed_report


# A real benchmark run, short: not in `-m "not slow"`.
@pytest.mark.slow
def test_the_benchmark_prints_and_writes_every_figure(tmp_path):
  output = tmp_path / 'benchmark.json'
  result = subprocess.run(
      [
          sys.executable,
          '-m',
          'agents.benchmark',
          '--tasks=rough_walk',
          '--steps=20',
          '--repeats=1',
          '--training_iterations=2',
          '--training_episode_length=20',
          '--evaluation_episodes=2',
          '--evaluation_steps=20',
          '--directions=8',
          '--episode_lengths=20',
          '--sweep_episode_length=20',
          '--recording_steps=20',
          f'--output_json={output}',
      ],
      capture_output=True,
      text=True,
      timeout=600,
      env=dict(os.environ, MUJOCO_GL='egl'),
  )
  assert result.returncode == 0, result.stderr
  assert 'fraction of the limit' in result.stdout
  assert 'where a Composer control step goes' in result.stdout
  figures = json.loads(output.read_text())
  assert len(figures['composer_step_costs']) == 6
  assert "where a training lane's control step goes" in result.stdout
  assert figures['lane_step_costs'][0]['rollouts'] == 8
  assert figures['limit_control_steps_per_second_per_core'] > 0
  limit = figures['limit_control_steps_per_second_per_core']
  cores = figures['cores']
  # One sample with the environments, one before each of 3 vector-env
  # measurements on every core, 4 training and 2 evaluation measurements,
  # one after the last.
  vector_on_cores = 3 if cores > 1 else 0
  assert len(figures['limit_samples']) == 8 + vector_on_cores
  assert limit == np.median(figures['limit_samples'])
  whats = [rate['what'] for rate in figures['rates']]
  assert whats[:4] == [
      'rough_walk joint-space env',
      'rough_walk CPG env',
      'rough_walk CPG, batched engine (16 episodes)',
      'rough_walk vector env (make_vec, 16 envs, ' 'num_threads=1)',
  ]
  vector = [rate for rate in figures['rates'] if 'vector env' in rate['what']]
  assert len(vector) == 1 + vector_on_cores
  assert all(rate['env_steps_per_second'] > 0 for rate in vector)
  anchors = figures['anchors']
  assert [a['env'][:13] for a in anchors] == ['dm_control su'] + [
      'rough_walk CP'
  ] * 3
  # How far above 1 each ratio lies is a timing, the benchmark's to print:
  # on a loaded machine the raw sample can land slower than the env's.
  assert all(a['overhead_vs_raw_physics'] > 0 for a in anchors)
  assert "against dm_control's quadruped" in result.stdout
  assert 'training local, workers=1' in whats and (
      'training batched, workers=1' in whats
  )
  together = figures['raw_on_all_cores_control_steps_per_second']
  if cores > 1:
    # MuJoCo on every core at once, sampled with each of the limit's
    # samples after the first.
    assert len(figures['raw_on_all_cores_samples']) == 7 + vector_on_cores
    assert together == np.median(figures['raw_on_all_cores_samples']) > 0
    assert 'raw mj_step on' in result.stdout
  for rate in figures['rates']:
    assert rate['fraction_of_limit'] == pytest.approx(
        rate['env_steps_per_second'] / (limit * rate['cores'])
    )
    assert rate['fraction_of_raw_on_its_cores'] == pytest.approx(
        rate['env_steps_per_second']
        / (limit if rate['cores'] == 1 else together)
    )
  assert [e['backend'] for e in figures['evaluation']] == ['local', 'batched']
  assert all(e['episodes_per_minute'] > 0 for e in figures['evaluation'])
  assert [
      (s['num_directions'], s['episode_length']) for s in figures['scaling']
  ] == [(8, 20), (8, 20)]
  assert all(s['worker_memory_mib'] > 50 for s in figures['scaling'])
  assert figures['recording'][0]['recording_overhead'] > 0


def test_quick_is_the_headline_preset_and_given_settings_still_apply():
  assert speed_report.chosen_settings(False, {}) == speed_report.Settings()
  quick = speed_report.chosen_settings(True, {})
  assert quick == speed_report.QUICK
  # The headline rows stay, the rest goes.
  assert quick.training_iterations and quick.backends == ('local', 'batched')
  assert list(quick.vector_envs) == [16] and quick.tasks[1] == 'flat_walk'
  assert not (
      quick.directions or quick.recording_steps or quick.evaluation_episodes
  )
  assert speed_report.chosen_settings(
      True, {'steps': 7, 'vector_envs': [16, 32]}
  ) == dataclasses.replace(speed_report.QUICK, steps=7, vector_envs=[16, 32])
