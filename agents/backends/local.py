"""Worker processes on this machine: the default backend."""

import concurrent.futures
import multiprocessing
from multiprocessing import connection
import os
import threading
import time
from typing import Callable, Optional, Sequence

from agents.backends import protocol
from agents.backends import signals

# How often a worker checks that the process that started it is alive, s.
PARENT_CHECK_S = 0.5
# What the fork server imports once, so that a worker forked from it does
# not import them again.
_PRELOAD = ('hexapod_suite.batched', 'hexapod_suite.suite')
# How long `close` waits for the workers to leave before it kills them, s.
CLOSE_TIMEOUT_S = 5.0


class LocalBackend:
  """Worker processes on this machine.

  They fork from multiprocessing's fork server, a fresh interpreter that
  has imported the simulator and holds no GL or MuJoCo state. A pool of two
  that runs one rollout each started and finished in 0.5-0.8 s, against
  2.1-2.4 s with spawned workers, which each import the simulator again,
  and again at every restart after a fault.
  """

  def __init__(
      self, num_workers: int, job_timeout_s: float = protocol.JOB_TIMEOUT_S
  ):
    self._num_workers = num_workers
    self._job_timeout_s = job_timeout_s
    self._pool = None
    self._workers = []  # The pool's processes, in the order they started.
    self.restarts = 0  # Pools started again after a worker died or hung.

  def _start(self):
    self._workers = []
    self._pool = concurrent.futures.ProcessPoolExecutor(
        self._num_workers,
        mp_context=_context(),
        initializer=_start_worker,
        initargs=(os.getpid(), dict(os.environ)),
    )

  def worker_pids(self) -> list[int]:
    """Process ids of the workers of the pool (empty before the first run)."""
    return [worker.pid for worker in self._workers]

  def run(
      self,
      jobs: Sequence[protocol.Job],
      progress: Optional[Callable[[int, int], None]] = None,
  ) -> list:
    """`job.run()` for every job, in order (`protocol.Backend`)."""
    results = [None] * len(jobs)
    attempts = [0] * len(jobs)
    pending = list(range(len(jobs)))
    while pending:
      for i in pending:
        protocol.count_attempt(attempts, i, jobs[i])
      if self._pool is None:
        self._start()
      try:
        broken = self._run_pending(jobs, pending, results, progress)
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

  def _run_pending(self, jobs, pending, results, progress) -> bool:
    """Runs the `pending` jobs on the pool; whether a worker died or hung."""
    broken = False
    try:
      futures = self._submit(jobs, pending)
      waiting = set(futures)
      while waiting:
        done, waiting = concurrent.futures.wait(
            waiting,
            timeout=self._job_timeout_s,
            return_when=concurrent.futures.FIRST_COMPLETED,
        )
        if not done:  # No result for the whole timeout: a worker hangs.
          self._stop_workers()
          return True
        for future in done:
          try:
            results[futures[future]] = future.result()
            protocol.report(
                progress, sum(r is not None for r in results), len(jobs)
            )
          except concurrent.futures.process.BrokenProcessPool:
            broken = True
    except concurrent.futures.process.BrokenProcessPool:
      broken = True  # A worker died while the pool was idle.
    return broken

  def _submit(self, jobs, pending) -> dict:
    """The future of each `pending` job, by its index.

    Submitting starts the pool's workers (one per job submitted, up to
    `num_workers`), in this thread: those that appear among multiprocessing's
    children of this process meanwhile (forked by its server or not) are the
    pool's, which `_stop_workers` can end even before they have started (and
    would print a traceback once their parent has gone). A Ctrl-C or SIGTERM
    is deferred to the end: raised halfway through a start, it would leave a
    child reading its half-written start.
    """
    with signals.interrupts_deferred():
      before = set(multiprocessing.active_children())
      futures = {self._pool.submit(jobs[i].run): i for i in pending}
      self._workers += [
          child
          for child in multiprocessing.active_children()
          if child not in before
      ]
    return futures

  def _stop_workers(self) -> None:
    for worker in self._workers:
      worker.kill()  # SIGKILL; nothing where it has gone already.

  def close(self):
    """Ends the pool; a worker that has not left `CLOSE_TIMEOUT_S` later is
    killed. One can wait for ever: a sibling killed (say by the OOM killer)
    while it held the pool's queue lock leaves the others blocked on it,
    and the pool's own shutdown would wait for them."""
    if self._pool is None:
      return
    self._pool.shutdown(wait=False, cancel_futures=True)
    _wait_for_exit(self._workers, CLOSE_TIMEOUT_S)
    self._stop_workers()
    self._pool.shutdown()  # Joins the pool's thread; its workers are gone.
    self._pool = None


def _wait_for_exit(workers: Sequence, seconds: float) -> None:
  """Returns once every one of `workers` has ended, or `seconds` later."""
  pending = [worker.sentinel for worker in workers]
  deadline = time.monotonic() + seconds
  while pending and (left := deadline - time.monotonic()) > 0:
    ended = connection.wait(pending, left)
    pending = [sentinel for sentinel in pending if sentinel not in ended]


def _context():
  """The fork server where the platform has one (not Windows), else spawn."""
  if 'forkserver' not in multiprocessing.get_all_start_methods():
    return multiprocessing.get_context('spawn')
  context = multiprocessing.get_context('forkserver')
  context.set_forkserver_preload(list(_PRELOAD))
  return context


def _start_worker(trainer: int, environ: dict) -> None:
  """A worker's first act: take the trainer's environment as it is now (a
  spawned worker would), and leave with the trainer, however that ends
  (SIGKILL included, which no handler sees)."""
  os.environ.clear()
  os.environ.update(environ)
  threading.Thread(
      target=_exit_with_parent, args=(trainer, os.getppid()), daemon=True
  ).start()


def _exit_with_parent(trainer: int, parent: int) -> None:
  """Ends this process once `trainer` has gone. Its fork server leaves with
  it, and this process is then re-parented."""
  while os.getppid() == parent and _alive(trainer):
    time.sleep(PARENT_CHECK_S)
  os._exit(1)


def _alive(pid: int) -> bool:
  try:
    os.kill(pid, 0)
  except ProcessLookupError:
    return False
  except PermissionError:
    pass
  return True
