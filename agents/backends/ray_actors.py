"""Ray actors: the workers of a cluster (`--backend=ray`)."""

import os
from typing import Callable, Optional, Sequence

from agents.backends import protocol


class RayBackend:
  """The same workers as Ray actors, for a cluster (`address`) or locally."""

  def __init__(
      self,
      num_workers: int,
      address: Optional[str] = None,
      job_timeout_s: float = protocol.JOB_TIMEOUT_S,
  ):
    import ray  # noqa: PLC0415

    self._ray = ray
    if not ray.is_initialized():
      if address:
        ray.init(address=address, log_to_driver=False)
      else:
        ray.init(
            num_cpus=num_workers, log_to_driver=False, include_dashboard=False
        )
    self._actor_class = ray.remote(num_cpus=1)(_RolloutActor)
    self._actors = [self._actor_class.remote() for _ in range(num_workers)]
    # Asked at once, so they are answered before any job, not after it.
    self._pids = [actor.pid.remote() for actor in self._actors]
    self._job_timeout_s = job_timeout_s
    self.restarts = 0  # Actors started again after one died or hung.

  def worker_pids(self) -> list[int]:
    """Process ids of the actors (on this machine or the cluster's)."""
    return self._ray.get(self._pids)

  def run(
      self,
      jobs: Sequence[protocol.Job],
      progress: Optional[Callable[[int, int], None]] = None,
  ) -> list:
    """As `LocalBackend.run`."""
    ray = self._ray
    results = [None] * len(jobs)
    attempts = [0] * len(jobs)
    queue = list(range(len(jobs)))
    running = {}  # Object ref -> (job index, actor slot).
    idle = list(range(len(self._actors)))
    while queue or running:
      while queue and idle:
        slot, index = idle.pop(), queue.pop(0)
        protocol.count_attempt(attempts, index, jobs[index])
        running[self._actors[slot].run.remote(jobs[index])] = (index, slot)
      done, _ = ray.wait(
          list(running), num_returns=1, timeout=self._job_timeout_s
      )
      if not done:  # No result for the whole timeout: an actor hangs.
        for index, slot in running.values():
          self._replace(slot)
          queue.insert(0, index)
          idle.append(slot)
        running.clear()
        continue
      index, slot = running.pop(done[0])
      try:
        results[index] = ray.get(done[0])
        protocol.report(
            progress, sum(r is not None for r in results), len(jobs)
        )
      except ray.exceptions.RayActorError:
        self._replace(slot)  # Gone or unreachable.
        queue.insert(0, index)
      idle.append(slot)
    return results

  def _replace(self, slot: int) -> None:
    self._ray.kill(self._actors[slot])
    self._actors[slot] = self._actor_class.remote()
    self._pids[slot] = self._actors[slot].pid.remote()
    self.restarts += 1

  def close(self):
    for actor in self._actors:
      self._ray.kill(actor)
    self._actors = []


class _RolloutActor:

  def pid(self) -> int:
    return os.getpid()

  def run(self, job: protocol.Job):
    return job.run()
