"""Local worker processes end with the process that started them."""

import contextlib
import dataclasses
import os
import shutil
import signal
import subprocess
import threading
import time

import processes
import pytest

# Real processes, training runs or long episodes: not in `-m "not slow"`.
pytestmark = pytest.mark.slow


@pytest.fixture
def start_trainer(tmp_path):
  """start_trainer(backend, stdout): a training run with two workers, and
  its children once both are up (the workers and multiprocessing's
  resource tracker). A run a failed test left going is killed after it."""
  started = []

  def start(backend: str, stdout=subprocess.DEVNULL):
    trainer = processes.start_trainer(
        tmp_path / 'run',
        backend,
        lambda pid: len(processes.children(pid)) >= 3,
        stdout,
    )
    started.append(trainer)
    return trainer, processes.children(trainer.pid)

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


def test_an_interrupt_while_a_worker_spawns_leaves_no_traceback(
    monkeypatch, capfd
):
  from multiprocessing import util  # noqa: PLC0415

  from agents.backends import local  # noqa: PLC0415

  spawn = util.spawnv_passfds

  def spawn_then_interrupt(path, args, passfds):
    # Ctrl-C after a worker exists, before its start has been written to it.
    pid = spawn(path, args, passfds)
    if 'spawn_main' in ' '.join(map(os.fsdecode, args)):  # Not the tracker.
      signal.raise_signal(signal.SIGINT)
    return pid

  monkeypatch.setattr(util, 'spawnv_passfds', spawn_then_interrupt)
  backend = local.LocalBackend(2)
  with pytest.raises(KeyboardInterrupt):
    backend.run([_Absolute(1), _Absolute(-2), _Absolute(3)])
  monkeypatch.undo()
  workers = [
      pid
      for pid in processes.children(os.getpid())
      if 'spawn_main' in processes.command(pid)
  ]
  assert not processes.wait_until_gone(workers, 10)
  assert 'Traceback' not in capfd.readouterr().err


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
