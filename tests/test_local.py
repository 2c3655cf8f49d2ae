"""Local worker processes end with the process that started them."""

import contextlib
import dataclasses
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time

import processes
import pytest

# Real processes, training runs or long episodes: not in `-m "not slow"`.
pytestmark = pytest.mark.slow


@pytest.fixture
def start_trainer(tmp_path):
  """start_trainer(backend, stdout): a training run with two workers, and
  the processes under it once both are up (multiprocessing's resource
  tracker, its fork server, and the workers forked from that). A run a
  failed test left going is killed after it."""
  started = []

  def start(backend: str, stdout=subprocess.DEVNULL):
    trainer = processes.start_trainer(
        tmp_path / 'run',
        backend,
        lambda pid: len(processes.descendants(pid)) >= 4,
        stdout,
    )
    started.append(trainer)
    return trainer, processes.descendants(trainer.pid)

  yield start
  for trainer in started:
    if trainer.poll() is None:
      trainer.kill()
      trainer.wait()


@pytest.mark.parametrize('backend', ['local', 'batched'])
@pytest.mark.parametrize('how', ['SIGKILL', 'SIGTERM', 'SIGINT'])
def test_workers_end_when_the_trainer_is_killed(start_trainer, backend, how):
  trainer, children = start_trainer(backend)
  time.sleep(1.0)  # Training under way.
  os.kill(trainer.pid, getattr(signal, how))
  trainer.wait(timeout=30)
  assert not processes.wait_until_gone(children, 10)


def test_workers_end_when_the_trainers_output_closes(start_trainer):
  trainer, children = start_trainer('batched', stdout=subprocess.PIPE)
  trainer.stdout.close()  # Its next progress line fails.
  trainer.wait(timeout=60)
  assert not processes.wait_until_gone(children, 10)


def test_workers_end_when_the_trainer_fails(tmp_path, start_trainer):
  trainer, children = start_trainer('local')
  shutil.rmtree(tmp_path / 'run')  # Its next checkpoint cannot be written.
  assert trainer.wait(timeout=120) != 0
  assert not processes.wait_until_gone(children, 10)


@dataclasses.dataclass(frozen=True)
class _Absolute:
  """A job: the absolute value of a number."""

  number: int

  def run(self) -> int:
    return abs(self.number)

  def describe(self) -> str:
    return f'abs({self.number})'


# Ctrl-C after the fork server has made a worker, before the worker's start
# has been written to it; in a process of its own, whose fork server (and so
# every worker's stderr) is this test's.
_INTERRUPTED_WHILE_A_WORKER_STARTS = """
import json, signal, sys
from multiprocessing import forkserver
sys.path.insert(0, sys.argv[1])
import processes
import test_local
from agents.backends import local

connect = forkserver.connect_to_new_process

def connect_then_interrupt(fds):
  answer = connect(fds)
  signal.raise_signal(signal.SIGINT)
  return answer

forkserver.connect_to_new_process = connect_then_interrupt
backend = local.LocalBackend(2)
try:
  backend.run([test_local._Absolute(n) for n in (1, -2, 3)])
except KeyboardInterrupt:
  workers = backend.worker_pids()
  print(json.dumps([len(workers), processes.wait_until_gone(workers, 10)]))
"""


def test_an_interrupt_while_a_worker_starts_leaves_no_traceback():
  tests = os.path.dirname(os.path.abspath(__file__))
  done = subprocess.run(
      [sys.executable, '-c', _INTERRUPTED_WHILE_A_WORKER_STARTS, tests],
      capture_output=True,
      text=True,
      timeout=120,
  )
  assert done.returncode == 0, done.stderr
  started, left = json.loads(done.stdout.splitlines()[-1])
  assert started >= 1 and left == []
  assert 'Traceback' not in done.stderr


def test_closing_kills_a_worker_that_cannot_leave():
  """As one blocked on the pool's queue lock does, once a sibling was killed
  holding it: the pool's own shutdown waited for it for ever, and a run's
  last close with it (seen in CI)."""
  from agents.backends import local  # noqa: PLC0415

  backend = local.LocalBackend(2)
  assert backend.run([_Absolute(-1), _Absolute(2)]) == [1, 2]
  workers = backend.worker_pids()
  os.kill(workers[0], signal.SIGSTOP)  # It cannot leave.
  closer = threading.Thread(target=backend.close, daemon=True)
  closer.start()
  try:
    closer.join(30)
    assert not closer.is_alive()
    assert not processes.wait_until_gone(workers, 10)
  finally:
    with contextlib.suppress(ProcessLookupError):
      os.kill(workers[0], signal.SIGKILL)
