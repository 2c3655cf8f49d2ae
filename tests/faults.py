"""Faults for the survival tests: jobs that kill or hang their worker once
or always, a backend that runs every job through one, and servos no
simulation survives."""

import dataclasses
import os
import time
from typing import Any, Callable


def _first_time(marker: str) -> bool:
  """True for the first caller in any process; the marker file records it."""
  try:
    os.close(os.open(marker, os.O_CREAT | os.O_EXCL))
  except FileExistsError:
    return False
  return True


def crash_once_then(marker, job):
  """Kills its worker the first time any worker calls it, then runs `job`."""
  if _first_time(marker):
    os._exit(1)
  return job.run()


def hang_once_then(marker, job):
  """Stops answering (sleeps for good) the first time any worker calls it,
  then runs `job`."""
  if _first_time(marker):
    time.sleep(10**6)
  return job.run()


def always_crash(job):
  """Kills its worker every time."""
  del job  # Never run.
  os._exit(1)


@dataclasses.dataclass(frozen=True)
class FaultyJob:
  """`job`, run through `fault(job)`."""

  fault: Callable[[Any], Any]
  job: Any

  def run(self):
    return self.fault(self.job)

  def describe(self) -> str:
    return self.job.describe()


class FaultyBackend:
  """`backend`, with every job run through `fault(job)`."""

  def __init__(self, fault, backend):
    self._fault = fault
    self._backend = backend

  @property
  def restarts(self) -> int:
    return self._backend.restarts

  def worker_pids(self) -> list[int]:
    return self._backend.worker_pids()

  def run(self, jobs, progress=None):
    return self._backend.run(
        [FaultyJob(self._fault, job) for job in jobs], progress
    )

  def close(self) -> None:
    self._backend.close()


def absurd_servos(model) -> None:
  """Multiplies the servos' stiffness and force by 1e9 (an `MjModel` or a
  dm_control model): in CPG space MuJoCo finds the state invalid at once,
  in joint space the robot is flung at km/s."""
  model.actuator_gainprm[:, 0] *= 1e9
  model.actuator_biasprm[:, 1] *= 1e9
  model.actuator_forcerange[:] *= 1e9
