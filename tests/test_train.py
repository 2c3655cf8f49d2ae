"""The training binary: stopped by Ctrl-C or SIGTERM, or by a write that
fails, and resumed; one process per run directory."""

import json
import os
import signal
import subprocess
import sys
import time

import file_size_limit as file_size_limit_module
import numpy as np
import pytest

from agents.ars import policies
from agents.ars import training
from agents.recording import rerun_log

# Real processes, training runs or long episodes: not in `-m "not slow"`.
pytestmark = pytest.mark.slow

_FLAGS = (
    '--iterations=12',
    '--episode_length=100',
    '--num_directions=2',
    '--top_directions=2',
    '--num_workers=2',
    '--backend=local',
    '--validate_every=0',
)


def _train(logdir, *flags, **kwargs):
  return subprocess.Popen(
      [
          sys.executable,
          '-m',
          'agents.train',
          f'--logdir={logdir}',
          *_FLAGS,
          *flags,
      ],
      stdout=subprocess.DEVNULL,
      stderr=subprocess.PIPE,
      text=True,
      **kwargs,
  )


@pytest.mark.parametrize('how', ['SIGINT', 'SIGTERM'])
def test_an_interrupted_run_stops_soon_says_how_to_resume_and_resumes(
    tmp_path, how
):
  reference = _train(tmp_path / 'reference')
  run = tmp_path / 'run'
  trainer = _train(run)
  checkpoint = run / training.CHECKPOINT
  deadline = time.time() + 120
  while not checkpoint.exists() and time.time() < deadline:
    time.sleep(0.1)
  assert checkpoint.exists(), 'no iteration finished'
  sent = time.time()
  os.kill(trainer.pid, getattr(signal, how))
  _, stderr = trainer.communicate(timeout=30)
  assert time.time() - sent < 10
  assert trainer.returncode == 130
  assert 'Traceback' not in stderr
  assert '--resume' in stderr and len(stderr.strip().splitlines()) == 1
  assert not (run / training.POLICY).exists()
  resumed = _train(run, '--resume')
  assert resumed.wait(timeout=300) == 0, resumed.stderr.read()
  assert reference.wait(timeout=300) == 0, reference.stderr.read()
  np.testing.assert_array_equal(
      policies.read(str(run / training.POLICY)).weights,
      policies.read(str(tmp_path / 'reference' / training.POLICY)).weights,
  )


def _wait_for(path, process, seconds=120):
  deadline = time.time() + seconds
  while (
      not path.exists() and process.poll() is None and (time.time() < deadline)
  ):
    time.sleep(0.1)
  assert path.exists(), process.stderr.read() if process.poll() else path


def test_a_second_process_on_a_held_run_directory_is_refused(tmp_path):
  run = tmp_path / 'run'
  holder = _train(run, '--iterations=100000')  # Until it is stopped.
  _wait_for(run / training.CHECKPOINT, holder)
  for flags in (['--resume'], []):
    second = _train(run, *flags)
    _, stderr = second.communicate(timeout=120)
    assert second.returncode == 1
    assert 'Traceback' not in stderr
    assert len(stderr.strip().splitlines()) == 1, stderr
    assert f'in use by process {holder.pid}' in stderr
    assert 'agents/train.py' in stderr and '--iterations=100000' in stderr
  assert holder.poll() is None
  holder.send_signal(signal.SIGINT)
  _, stderr = holder.communicate(timeout=60)
  assert holder.returncode == 130, stderr
  with np.load(run / training.CHECKPOINT) as data:
    done = int(data['next_iteration'])
    history = json.loads(str(data['history']))
  # Only the holder wrote: one iteration after the other.
  assert [row['iteration'] for row in history] == list(range(done))
  # The hold ends with its process: the run can be continued.
  resumed = _train(run, '--resume', f'--iterations={done + 1}')
  assert resumed.wait(timeout=300) == 0, resumed.stderr.read()


_SHORT = (
    '--iterations=6',
    '--episode_length=50',
    '--num_directions=2',
    '--top_directions=2',
    '--num_workers=2',
    '--backend=local',
    '--validate_every=0',
)


def _run_short(logdir, *flags, file_size_limit=None):
  flags = [f'--logdir={logdir}', *_SHORT, *flags]
  if file_size_limit:
    return file_size_limit_module.run_module(
        'agents.train', flags, file_size_limit
    )
  return subprocess.run(
      [sys.executable, '-m', 'agents.train', *flags],
      capture_output=True,
      text=True,
      timeout=600,
  )


@pytest.fixture(scope='module')
def short_run(tmp_path_factory):
  """The short run, whole: the policy a stopped and resumed one must end
  with."""
  run = tmp_path_factory.mktemp('short') / 'run'
  result = _run_short(run)
  assert result.returncode == 0, result.stderr
  return policies.read(str(run / training.POLICY))


# Bytes: less than config.json (~350); than the checkpoint after a few of the
# 6 iterations (~12.5 kB + 2 kB an iteration); than training.rrd (~90 kB),
# but more than the last checkpoint (~25 kB).
@pytest.mark.parametrize(
    'limit, name, done',
    [
        (200, training.CONFIG, None),
        (17_000, training.CHECKPOINT, 'some'),
        (40_000, training.CURVES, 6),
        (None, training.POLICY, 6),
    ],
)
def test_a_write_that_fails_is_one_line_and_the_run_resumes(
    tmp_path, short_run, limit, name, done
):
  run = tmp_path / 'run'
  if name == training.POLICY:  # A directory in the way: os.replace fails.
    (run / name).mkdir(parents=True)
  result = _run_short(run, file_size_limit=limit)
  assert result.returncode == 1
  assert 'Traceback' not in result.stderr
  lines = result.stderr.strip().splitlines()
  assert len(lines) == 1, result.stderr
  assert lines[0].startswith(f"agents.train: Cannot write '{run / name}': ")
  assert ('File too large' if limit else 'Is a directory') in lines[0]
  assert '--resume' in lines[0]
  assert not [p for p in os.listdir(run) if 'partial' in p]
  if done is None:
    assert not (run / training.CHECKPOINT).exists()
    return
  with np.load(run / training.CHECKPOINT) as data:
    iterations = int(data['next_iteration'])
  assert 0 < iterations < 6 if done == 'some' else iterations == done
  if name == training.POLICY:
    (run / name).rmdir()
  resumed = _run_short(run, '--resume')
  assert resumed.returncode == 0, resumed.stderr
  np.testing.assert_array_equal(
      policies.read(str(run / training.POLICY)).weights, short_run.weights
  )
  curves = rerun_log.read_scalars(str(run / training.CURVES))
  np.testing.assert_array_equal(curves['return/mean'][0], np.arange(6))


@pytest.mark.parametrize(
    'flags, name',
    [
        (['--seed=-1'], 'seed'),
        (['--step_size=inf'], 'step_size'),
        (['--noise=nan'], 'noise'),
    ],
)
def test_a_bad_setting_is_refused_before_anything_is_written(
    tmp_path, flags, name
):
  run = tmp_path / 'run'
  result = subprocess.run(
      [sys.executable, '-m', 'agents.train', f'--logdir={run}', *flags],
      capture_output=True,
      text=True,
      timeout=120,
  )
  assert result.returncode != 0 and name in result.stderr
  assert 'Traceback' not in result.stderr
  assert not run.exists()


def test_the_default_command_validates_and_keeps_the_farthest_iterate(tmp_path):
  run = tmp_path / 'run'
  flags = [
      f'--logdir={run}',
      '--iterations=4',
      '--episode_length=30',
      '--num_directions=5',
      '--num_workers=1',
      '--validation_terrains=2',
      '--validation_steps=40',
  ]
  result = subprocess.run(
      [sys.executable, '-m', 'agents.train', *flags],
      capture_output=True,
      text=True,
      timeout=600,
  )
  assert result.returncode == 0, result.stderr
  with open(run / training.CONFIG) as f:
    config = json.load(f)
  assert config['hyperparameters']['top_directions'] == 4
  assert config['validation']['every'] == 25 and config['validation']['select']
  rows = training.validations(str(run))
  assert [row['iteration'] for row in rows] == [0, 4]  # Start and end.
  kept = policies.read(str(run / training.POLICY))
  best = max(rows, key=lambda row: row['distance_mean'])
  assert kept.metadata['selected_iteration'] == best['iteration']


def test_a_run_with_an_intact_policy_writes_the_pair_switched_on_damage(
    tmp_path,
):
  run = tmp_path / 'run'
  result = subprocess.run(
      [
          sys.executable,
          '-m',
          'agents.train',
          f'--logdir={run}',
          '--iterations=1',
          '--episode_length=20',
          '--num_directions=1',
          '--top_directions=1',
          '--num_workers=1',
          '--validate_every=0',
          '--damage_reflex',
          '--intact_policy=rl_cpg',
          '--train_damage={"kinds": ["locked"], "probability": 1}',
      ],
      capture_output=True,
      text=True,
      timeout=600,
  )
  assert result.returncode == 0, result.stderr
  trained = policies.read(str(run / training.POLICY))
  switched = policies.read(str(run / 'switched_policy.npz'))
  intact = policies.load('rl_cpg')
  np.testing.assert_array_equal(switched.weights[:, :-6], intact.weights)
  np.testing.assert_array_equal(
      switched.damaged_weights[:, :-6], trained.weights
  )
  refused = subprocess.run(
      [
          sys.executable,
          '-m',
          'agents.train',
          f'--logdir={tmp_path / "other"}',
          '--intact_policy=rl_cpg',
      ],
      capture_output=True,
      text=True,
      timeout=120,
  )
  assert refused.returncode != 0 and 'damage_reflex' in refused.stderr
  assert not (tmp_path / 'other').exists()
