"""Batched lanes: jobs walked many at a time, one lane per worker process.

A job that can walk beside others of its kind (`Walkable`: ARS's rollouts,
an evaluation's episodes) says which others (`lane_key`) and how they walk
together (`walk_together`: one `hexapod_suite.batched.BatchedWalk`, with the
same driver as one episode at a time), so `BatchedBackend` returns what
`local.LocalBackend` returns for the same jobs. Any other job goes to local
worker processes as it is.
"""

import dataclasses
import os
from typing import (
    Callable,
    Hashable,
    Optional,
    Protocol,
    Sequence,
    runtime_checkable,
)

import numpy as np

from agents.backends import local
from agents.backends import protocol

# Jobs walked together at most: each has its own copy of the model (3.3 MB
# of heightfield on the rugged default).
EPISODES_PER_BATCH = 32


@runtime_checkable
class Walkable(protocol.Job, Protocol):
  """A job that can be walked together with others of its key."""

  def lane_key(self) -> Hashable:
    """Jobs of one type and key can walk together (`walk_together`)."""

  @classmethod
  def walk_together(cls, jobs: Sequence['Walkable']) -> list:
    """`job.run()` of each of `jobs` (all of one key), walked together in
    this process."""


@dataclasses.dataclass(frozen=True)
class Lane:
  """A share of the jobs of one key, walked together by one worker."""

  jobs: tuple

  def run(self) -> list:
    return type(self.jobs[0]).walk_together(self.jobs)

  def describe(self) -> str:
    return (
        f'{len(self.jobs)} episodes walked together, the first '
        f'{self.jobs[0].describe()}'
    )


class BatchedBackend:
  """Walkable jobs walked together, one lane per core.

  The jobs are grouped by key (an iteration's rollouts; an evaluation's
  episodes of one controller) and each group split into lanes (`Lane`), at
  least one per worker and at most `EPISODES_PER_BATCH` jobs each. With one
  worker the lanes run in this process; with more, in worker processes
  (`local.LocalBackend`, which also replaces a worker that dies): a lane
  alternates its physics and its numpy on one core, and processes share no
  GIL. Any other job goes to local processes. The results equal
  `local.LocalBackend`'s whatever the lanes: every simulation's arithmetic
  is the same in any batch.
  """

  def __init__(
      self, num_workers: int, job_timeout_s: float = protocol.JOB_TIMEOUT_S
  ):
    self._num_workers = max(1, num_workers)
    self._job_timeout_s = job_timeout_s
    self._workers = (
        local.LocalBackend(self._num_workers, job_timeout_s)
        if self._num_workers > 1
        else None
    )
    self._other = None  # Local processes for jobs that do not walk together.
    self.restarts = 0

  def run(
      self,
      jobs: Sequence[protocol.Job],
      progress: Optional[Callable[[int, int], None]] = None,
  ) -> list:
    if not all(isinstance(job, Walkable) for job in jobs):
      if self._other is None:
        self._other = local.LocalBackend(self._num_workers, self._job_timeout_s)
      return self._other.run(jobs, progress)
    lanes, members = self._lanes(jobs)

    def lane_progress(done, total):
      del total  # Of lanes; the jobs' is reported.
      protocol.report(progress, sum(len(m) for m in members[:done]), len(jobs))

    if self._workers is None:
      parts = []
      for lane in lanes:
        parts.append(lane.run())
        lane_progress(len(parts), len(lanes))
    else:
      parts = self._workers.run(lanes, lane_progress)
      self.restarts = self._workers.restarts
    results = [None] * len(jobs)
    for lane, part in zip(members, parts):
      for index, result in zip(lane, part):
        results[index] = result
    return results

  def _lanes(self, jobs) -> tuple[list[Lane], list[np.ndarray]]:
    """The lanes of `jobs`, and the indices of each lane's jobs."""
    groups = {}
    for index, job in enumerate(jobs):
      groups.setdefault((type(job), job.lane_key()), []).append(index)
    lanes, members = [], []
    for indices in groups.values():
      count = self._num_workers * int(
          np.ceil(len(indices) / (self._num_workers * EPISODES_PER_BATCH))
      )
      for lane in np.array_split(np.array(indices), min(count, len(indices))):
        lanes.append(Lane(tuple(jobs[i] for i in lane)))
        members.append(lane)
    return lanes, members

  def worker_pids(self) -> list[int]:
    """The worker processes, or this one when it runs the lanes itself."""
    if self._workers is None:
      return [os.getpid()]
    return self._workers.worker_pids()

  def close(self) -> None:
    for backend in (self._workers, self._other):
      if backend is not None:
        backend.close()
