"""How a binary stops on Ctrl-C or SIGTERM: one line saying what to do next,
exit status 130, no traceback.

Defined for binaries only: it installs a signal handler.
"""

import contextlib
import signal
import sys
from typing import Iterator


@contextlib.contextmanager
def stopped_cleanly(program: str, advice: str) -> Iterator[None]:
  """Inside the block SIGTERM (a scheduler's stop) ends it as Ctrl-C does;
  either prints `program: interrupted; advice` and exits with status 130.
  Whatever the block writes atomically is then left whole or absent."""
  previous = signal.signal(signal.SIGTERM, signal.default_int_handler)
  try:
    yield
  except KeyboardInterrupt:
    print(f'{program}: interrupted; {advice}', file=sys.stderr)
    sys.exit(130)
  finally:
    signal.signal(signal.SIGTERM, previous)
