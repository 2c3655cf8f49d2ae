"""The training binary stopped by Ctrl-C or SIGTERM, and resumed."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from agents.ars import policies
from agents.ars import training

_FLAGS = ('--iterations=12', '--episode_length=100', '--num_directions=2',
          '--top_directions=2', '--num_workers=2', '--backend=local')


def _train(logdir, *flags, **kwargs):
  return subprocess.Popen(
      [sys.executable, '-m', 'agents.train', f'--logdir={logdir}', *_FLAGS,
       *flags], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
      **kwargs)


@pytest.mark.parametrize('how', ['SIGINT', 'SIGTERM'])
def test_an_interrupted_run_stops_soon_says_how_to_resume_and_resumes(
    tmp_path, how):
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
      policies.read(str(tmp_path / 'reference' / training.POLICY)).weights)
