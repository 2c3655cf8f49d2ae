"""Worker processes on this machine: the default backend."""

import concurrent.futures
import contextlib
import multiprocessing
import os
import signal
import threading
import time
from typing import Any, Callable, Iterator, Optional, Sequence

from agents.backends import protocol


# How often a worker checks that the process that started it is alive, s.
PARENT_CHECK_S = 0.5
# A pool that returns no result for this long holds a worker that hangs: its
# workers are stopped and the jobs not yet returned run again, s. The
# longest job, a lane of 32 evaluation episodes of 5000 steps, takes ~15 s,
# and a worker's first one adds ~20 s of compiling on a fresh install.
JOB_TIMEOUT_S = 300.0


class LocalBackend:
  """Worker processes on this machine (spawned, so no GL or MuJoCo state is
  forked)."""

  def __init__(self, num_workers: int, job_timeout_s: float = JOB_TIMEOUT_S):
    self._num_workers = num_workers
    self._job_timeout_s = job_timeout_s
    self._pool = None
    self.restarts = 0  # Pools started again after a worker died or hung.

  def _start(self):
    context = multiprocessing.get_context('spawn')
    self._started = context.SimpleQueue()  # Each worker's pid, as it starts.
    self._pids = []
    self._pool = concurrent.futures.ProcessPoolExecutor(
        self._num_workers, mp_context=context, initializer=_start_worker,
        initargs=(self._started, os.getpid()))

  def worker_pids(self) -> list[int]:
    """Process ids of the workers of the pool (empty before the first run)."""
    if self._pool is None:
      return []
    while not self._started.empty():
      self._pids.append(self._started.get())
    return list(self._pids)

  def run(self, specs: Sequence[Any], function: Callable,
          progress: Optional[Callable[[int, int], None]] = None) -> list:
    """`function(spec)` for every spec, in order (`protocol.Backend`)."""
    results = [None] * len(specs)
    attempts = [0] * len(specs)
    pending = list(range(len(specs)))
    while pending:
      for i in pending:
        protocol.count_attempt(attempts, i, specs[i])
      if self._pool is None:
        self._start()
      try:
        broken = self._run_pending(specs, function, pending, results,
                                   progress)
      except BaseException:
        # Ctrl-C, SIGTERM, an error in `progress`: the jobs still out are
        # not waited for (their results would be thrown away).
        self._stop_workers()
        self._pool.shutdown(wait=False, cancel_futures=True)
        self._pool = None
        raise
      pending = [i for i in pending if results[i] is None]
      if broken:
        self._pool.shutdown(wait=False, cancel_futures=True)
        self._pool = None  # Start afresh; redo what was lost.
        self.restarts += 1
    return results

  def _run_pending(self, specs, function, pending, results, progress) -> bool:
    """Runs the `pending` jobs on the pool; whether a worker died or hung."""
    broken = False
    try:
      # Submitting spawns the workers; a Ctrl-C or SIGTERM raised halfway
      # through a spawn would leave a child reading its half-written start
      # (a traceback on stderr) that no list of the pool's names yet.
      with _interrupts_deferred():
        futures = {self._pool.submit(function, specs[i]): i for i in pending}
      waiting = set(futures)
      while waiting:
        done, waiting = concurrent.futures.wait(
            waiting, timeout=self._job_timeout_s,
            return_when=concurrent.futures.FIRST_COMPLETED)
        if not done:  # No result for the whole timeout: a worker hangs.
          self._stop_workers()
          return True
        for future in done:
          try:
            results[futures[future]] = future.result()
            protocol.report(progress, sum(r is not None for r in results),
                            len(specs))
          except concurrent.futures.process.BrokenProcessPool:
            broken = True
    except concurrent.futures.process.BrokenProcessPool:
      broken = True  # A worker died while the pool was idle.
    return broken

  def _stop_workers(self) -> None:
    # The pool's own processes too: one still starting has not said its pid,
    # and would print a traceback once its parent has gone.
    pids = set(self.worker_pids())
    try:
      pids |= set(getattr(self._pool, '_processes', None) or ())
    except RuntimeError:
      pass  # The pool's thread changed them meanwhile; the pids said suffice.
    for pid in pids:
      try:
        os.kill(pid, signal.SIGKILL)
      except ProcessLookupError:
        pass  # Already gone.

  def close(self):
    if self._pool is not None:
      self._pool.shutdown()
      self._pool = None


@contextlib.contextmanager
def _interrupts_deferred() -> Iterator[None]:
  """SIGINT and SIGTERM that arrive inside the block are raised at its end
  (in the main thread; elsewhere no handler can be set, nor need be)."""
  numbers = (signal.SIGINT, signal.SIGTERM)
  if (threading.current_thread() is not threading.main_thread()
      or None in map(signal.getsignal, numbers)):  # Handlers set outside Python.
    yield
    return
  arrived = []
  previous = {number: signal.signal(number, lambda n, _: arrived.append(n))
              for number in numbers}
  try:
    yield
  finally:
    for number, handler in previous.items():
      signal.signal(number, handler)
    for number in arrived[:1]:
      signal.raise_signal(number)


def _start_worker(started, parent: int) -> None:
  """A worker's first act: say which process it is, and leave with its
  parent, however that ends (SIGKILL included, which no handler sees)."""
  started.put(os.getpid())
  threading.Thread(target=_exit_with_parent, args=(parent,),
                   daemon=True).start()


def _exit_with_parent(parent: int) -> None:
  """Ends this process once `parent` has gone (it is then re-parented)."""
  while os.getppid() == parent:
    time.sleep(PARENT_CHECK_S)
  os._exit(1)  # pylint: disable=protected-access
