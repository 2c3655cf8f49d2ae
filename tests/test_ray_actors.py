"""Ray actors end with the driver that started them."""

import os
import signal

import processes
import pytest

# Real processes, training runs or long episodes: not in `-m "not slow"`.
pytestmark = pytest.mark.slow


def _named(pids: list[int], *names: str) -> list[int]:
  return [
      pid
      for pid in pids
      if any(name in processes.command(pid) for name in names)
  ]


def test_a_killed_drivers_actors_and_ray_end(tmp_path):
  pytest.importorskip('ray')

  def actors(pid):
    return _named(processes.descendants(pid), 'ray::_RolloutActor')

  trainer = processes.start_trainer(
      tmp_path / 'run', 'ray', lambda pid: len(actors(pid)) == 2
  )
  ray_processes = processes.descendants(trainer.pid)
  os.kill(trainer.pid, signal.SIGKILL)
  trainer.wait(timeout=30)
  # The actors and the node's servers go at once; Ray's two agents try to
  # tell the (dead) GCS first, which takes them ~60 s.
  assert not processes.wait_until_gone(
      _named(ray_processes, 'ray::_RolloutActor', 'raylet', 'gcs_server'), 15
  )
  assert not processes.wait_until_gone(ray_processes, 120)
