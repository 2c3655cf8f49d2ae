"""Worker processes on this machine: the default backend."""

import concurrent.futures
import multiprocessing
import os
import threading
import time
from typing import Any, Callable, Optional, Sequence

from agents.backends import protocol


# How often a worker checks that the process that started it is alive, s.
PARENT_CHECK_S = 0.5


class LocalBackend:
  """Worker processes on this machine (spawned, so no GL or MuJoCo state is
  forked)."""

  def __init__(self, num_workers: int):
    self._num_workers = num_workers
    self._pool = None
    self.restarts = 0  # Pools started again after a worker died.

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
      broken = False
      try:
        futures = {self._pool.submit(function, specs[i]): i for i in pending}
        for future in concurrent.futures.as_completed(futures):
          try:
            results[futures[future]] = future.result()
            protocol.report(progress, sum(r is not None for r in results),
                            len(specs))
          except concurrent.futures.process.BrokenProcessPool:
            broken = True
      except concurrent.futures.process.BrokenProcessPool:
        broken = True  # A worker died while the pool was idle.
      pending = [i for i in pending if results[i] is None]
      if broken:
        self._pool.shutdown(wait=False, cancel_futures=True)
        self._pool = None  # A worker died: start afresh, redo what was lost.
        self.restarts += 1
    return results

  def close(self):
    if self._pool is not None:
      self._pool.shutdown()
      self._pool = None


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
