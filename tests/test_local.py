"""Local worker processes end with the process that started them."""

import os
import shutil
import signal
import subprocess
import time

import pytest

import processes


def _trainer(tmp_path, backend: str, stdout=subprocess.DEVNULL):
  """A training run with two workers, and its children once both are up:
  the workers and multiprocessing's resource tracker."""
  trainer = processes.start_trainer(
      tmp_path / 'run', backend,
      lambda pid: len(processes.children(pid)) >= 3, stdout)
  return trainer, processes.children(trainer.pid)


@pytest.mark.parametrize('backend', ['local', 'batched'])
@pytest.mark.parametrize('how', ['SIGKILL', 'SIGTERM', 'SIGINT'])
def test_workers_end_when_the_trainer_is_killed(tmp_path, backend, how):
  trainer, children = _trainer(tmp_path, backend)
  time.sleep(1.0)  # Training under way.
  os.kill(trainer.pid, getattr(signal, how))
  trainer.wait(timeout=30)
  assert not processes.wait_until_gone(children, 10)


def test_workers_end_when_the_trainers_output_closes(tmp_path):
  trainer, children = _trainer(tmp_path, 'batched', stdout=subprocess.PIPE)
  trainer.stdout.close()  # Its next progress line fails.
  trainer.wait(timeout=60)
  assert not processes.wait_until_gone(children, 10)


def test_workers_end_when_the_trainer_fails(tmp_path):
  trainer, children = _trainer(tmp_path, 'local')
  shutil.rmtree(tmp_path / 'run')  # Its next checkpoint cannot be written.
  assert trainer.wait(timeout=120) != 0
  assert not processes.wait_until_gone(children, 10)
