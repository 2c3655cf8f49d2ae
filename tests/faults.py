"""Faults for the survival tests: job functions that kill or hang their
worker once or always, a backend that runs every job through one, and
servos no simulation survives."""

import functools
import os
import time


def _first_time(marker: str) -> bool:
  """True for the first caller in any process; the marker file records it."""
  try:
    os.close(os.open(marker, os.O_CREAT | os.O_EXCL))
  except FileExistsError:
    return False
  return True


def crash_once_then(marker, function, job):
  """Kills its worker the first time any worker calls it, then runs
  `function(job)`."""
  if _first_time(marker):
    os._exit(1)  # pylint: disable=protected-access
  return function(job)


def hang_once_then(marker, function, job):
  """Stops answering (sleeps for good) the first time any worker calls it,
  then runs `function(job)`."""
  if _first_time(marker):
    time.sleep(10**6)
  return function(job)


def always_crash(function, job):
  """Kills its worker every time."""
  del function, job  # Never run.
  os._exit(1)  # pylint: disable=protected-access


class FaultyBackend:
  """`backend`, with every job run through `fault(function, job)`."""

  def __init__(self, fault, backend):
    self._fault = fault
    self._backend = backend

  @property
  def restarts(self) -> int:
    return self._backend.restarts

  def worker_pids(self) -> list[int]:
    return self._backend.worker_pids()

  def run(self, specs, function, progress=None):
    return self._backend.run(specs, functools.partial(self._fault, function),
                             progress)

  def close(self) -> None:
    self._backend.close()


def absurd_servos(model) -> None:
  """Multiplies the servos' stiffness and force by 1e9 (an `MjModel` or a
  dm_control model): in CPG space MuJoCo finds the state invalid at once,
  in joint space the robot is flung at km/s."""
  model.actuator_gainprm[:, 0] *= 1e9
  model.actuator_biasprm[:, 1] *= 1e9
  model.actuator_forcerange[:] *= 1e9
