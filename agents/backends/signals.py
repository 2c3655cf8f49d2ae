"""Acts that a Ctrl-C or SIGTERM must not cut in two, nor be lost in."""

import contextlib
import signal
import threading
from typing import Iterator


@contextlib.contextmanager
def interrupts_deferred() -> Iterator[None]:
  """SIGINT and SIGTERM that arrive inside the block are raised at its end.

  Two uses: a worker's start that, cut halfway, leaves it reading its
  half-written start; and a finaliser (`__del__`) run inside the block,
  where Python prints the KeyboardInterrupt and drops it, so the process
  would go on as if never stopped. Only the main thread can set handlers;
  elsewhere, or where handlers were set outside Python, the block runs as
  it is.
  """
  numbers = (signal.SIGINT, signal.SIGTERM)
  if threading.current_thread() is not threading.main_thread() or None in map(
      signal.getsignal, numbers
  ):
    yield
    return
  arrived = []
  previous = {
      number: signal.signal(number, lambda n, _: arrived.append(n))
      for number in numbers
  }
  try:
    yield
  finally:
    for number, handler in previous.items():
      signal.signal(number, handler)
    for number in arrived[:1]:
      signal.raise_signal(number)
