"""Job functions that kill or hang their worker process once, for the
survival tests."""

import os
import time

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
