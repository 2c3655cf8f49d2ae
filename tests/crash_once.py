"""Job functions that kill or hang their worker process once, for the
survival tests."""

import functools
import os
import time

from agents.backends import local

MARKER = 'HEXAPOD_TEST_CRASH_MARKER'  # The environment names a marker file.


def crash_once_then(function, job):
  """Kills its worker the first time any worker calls it, then runs
  `function(job)`; the marker file records that the crash happened."""
  try:
    os.close(os.open(os.environ[MARKER], os.O_CREAT | os.O_EXCL))
  except FileExistsError:
    return function(job)
  os._exit(1)  # pylint: disable=protected-access


def hang_once_then(function, job):
  """Stops answering (sleeps for good) the first time any worker calls it,
  then runs `function(job)`; the marker file records that it hung."""
  try:
    os.close(os.open(os.environ[MARKER], os.O_CREAT | os.O_EXCL))
  except FileExistsError:
    return function(job)
  time.sleep(10**6)


def always_crash(function, job):
  """Kills its worker every time."""
  del function, job  # Never run.
  os._exit(1)  # pylint: disable=protected-access


class FaultyBackend(local.LocalBackend):
  """Local workers that run every job through `fault(function, job)`."""

  def __init__(self, fault, *args, **kwargs):
    super().__init__(*args, **kwargs)
    self._fault = fault

  def run(self, specs, function, progress=None):
    return super().run(specs, functools.partial(self._fault, function),
                       progress)
