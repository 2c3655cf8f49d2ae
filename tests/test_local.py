"""Local worker processes end with the process that started them."""

import os
import signal
import subprocess
import sys
import time

import pytest


def _children(pid: int) -> list[int]:
  """Live (not zombie) processes whose parent is `pid`."""
  found = []
  for entry in os.listdir('/proc'):
    if not entry.isdigit():
      continue
    try:
      with open(f'/proc/{entry}/stat') as f:
        fields = f.read().rsplit(')', 1)[1].split()
    except OSError:
      continue
    state, parent = fields[0], int(fields[1])
    if parent == pid and state != 'Z':
      found.append(int(entry))
  return found


def _alive(pids: list[int]) -> list[int]:
  alive = []
  for pid in pids:
    try:
      with open(f'/proc/{pid}/stat') as f:
        if f.read().rsplit(')', 1)[1].split()[0] != 'Z':
          alive.append(pid)
    except OSError:
      pass
  return alive


def _trainer(tmp_path, backend: str, stdout=subprocess.DEVNULL):
  """A training run with two workers, once both workers are up."""
  trainer = subprocess.Popen(
      [sys.executable, '-m', 'agents.train', f'--logdir={tmp_path / "run"}',
       '--iterations=1000', '--episode_length=200', f'--backend={backend}',
       '--num_workers=2'], stdout=stdout, stderr=subprocess.DEVNULL)
  deadline = time.time() + 120
  while time.time() < deadline:
    # Two workers and multiprocessing's resource tracker.
    children = _children(trainer.pid)
    if len(children) >= 3:
      return trainer, children
    time.sleep(0.2)
  trainer.kill()
  pytest.fail('the workers did not start')


@pytest.mark.parametrize('backend', ['local', 'batched'])
@pytest.mark.parametrize('how', ['SIGKILL', 'SIGTERM', 'SIGINT'])
def test_workers_end_when_the_trainer_is_killed(tmp_path, backend, how):
  trainer, children = _trainer(tmp_path, backend)
  time.sleep(1.0)  # Training under way.
  os.kill(trainer.pid, getattr(signal, how))
  trainer.wait(timeout=30)
  deadline = time.time() + 10
  while _alive(children) and time.time() < deadline:
    time.sleep(0.2)
  assert not _alive(children)


def test_workers_end_when_the_trainers_output_closes(tmp_path):
  trainer, children = _trainer(tmp_path, 'batched', stdout=subprocess.PIPE)
  trainer.stdout.close()  # Its next progress line fails.
  trainer.wait(timeout=60)
  deadline = time.time() + 10
  while _alive(children) and time.time() < deadline:
    time.sleep(0.2)
  assert not _alive(children)
