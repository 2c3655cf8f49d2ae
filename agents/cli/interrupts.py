"""How a binary stops on Ctrl-C, SIGTERM or a write that fails: one line
saying what happened and what to do next, a non-zero status, no traceback.

Defined for binaries only: it installs a signal handler.
"""

import contextlib
import signal
import sys
from typing import Iterator

from hexapod_suite import atomic_files

INTERRUPTED_STATUS = 130  # The shell's status for a process ended by SIGINT.
WRITE_FAILED_STATUS = 1


@contextlib.contextmanager
def stopped_cleanly(program: str, advice: str) -> Iterator[None]:
  """Inside the block SIGTERM (a scheduler's stop) ends it as Ctrl-C does;
  either prints `program: interrupted; advice` and exits with status 130.
  A file that cannot be written (a full disk, a size limit) prints
  `program: Cannot write PATH: reason. advice` and exits with status 1.
  Whatever the block writes atomically is then left whole or absent."""
  previous = signal.signal(signal.SIGTERM, signal.default_int_handler)
  try:
    yield
  except KeyboardInterrupt:
    print(f'{program}: interrupted; {advice}', file=sys.stderr)
    sys.exit(INTERRUPTED_STATUS)
  except atomic_files.WriteFailed as error:
    print(
        f'{program}: {error} {advice[:1].upper()}{advice[1:]}', file=sys.stderr
    )
    sys.exit(WRITE_FAILED_STATUS)
  finally:
    signal.signal(signal.SIGTERM, previous)
