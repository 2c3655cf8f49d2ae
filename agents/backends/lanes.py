"""Batched lanes: ARS's rollouts and an evaluation's episodes walked many
at a time on the suite's batched engine, one lane per worker process.

A lane (`LaneJob`) is a share of a job list that one
`hexapod_suite.batched.BatchedWalk` walks together, with the same driver as
one episode at a time (`rollouts.run_rollouts`, `episodes.record_episodes`),
so `BatchedBackend` returns what `local.LocalBackend` returns for the same
jobs. Any other job goes to local worker processes.
"""

import dataclasses
import os
from typing import Any, Callable, Optional, Sequence

import numpy as np

from agents.ars import policies
from agents.ars import rollouts
from agents.backends import local
from agents.backends import worker_cache
from agents.measuring import episodes
from hexapod_suite import batched
from hexapod_suite import tasks
from hexapod_suite import wrappers

# Evaluation episodes walked together: each has its own copy of the model
# (3.3 MB of heightfield on the rugged default).
EPISODES_PER_BATCH = 32
# Engines a worker keeps (each holds a model copy per simulation: ~105 MB on
# the 641 x 641 terrains); a sweep over terrain families meets more.
_ENGINES_KEPT = 4


@dataclasses.dataclass(frozen=True)
class LaneJob:
  """A share of an iteration's rollouts (`rollouts.RolloutSpec`s) or of an
  evaluation's episodes of one controller (`episodes.EpisodeJob`s), walked
  together by one `BatchedWalk` of `engine`'s (task, action space, gait,
  episode length, phase observation, task keyword arguments)."""
  engine: tuple[str, str, str, int, bool, tuple]
  items: tuple

  def describe(self) -> str:
    return (f'{len(self.items)} episodes walked together, the first '
            f'{self.items[0].describe()}')


def run_lane(job: LaneJob) -> list:
  """The results of a lane's items, in this process (whose engines stay
  between calls, as a local worker's environments do)."""
  task, action_space, gait, length, phases, task_kwargs = job.engine
  engine = worker_cache.cached(
      ('batched', job.engine),
      lambda: batched.BatchedWalk(task, {
          **dict(task_kwargs), 'action_space': action_space, 'gait': gait,
          'phase_observation': phases,
          'time_limit': length * tasks.CONTROL_TIMESTEP}, nthread=1),
      keep=_ENGINES_KEPT)
  first = job.items[0]
  if isinstance(first, rollouts.RolloutSpec):
    return rollouts.run_rollouts(engine, job.items)
  trajectories = episodes.record_episodes(engine, first.policy,
                                 [item.seed for item in job.items],
                                 first.steps,
                                 [item.difficulty for item in job.items])
  return [episodes.measure(item, trajectory)
          for item, trajectory in zip(job.items, trajectories)]


def _engine_key(policy: policies.LinearPolicy, episode_length: int) -> tuple:
  return (policy.task, policy.action_space, policy.gait, episode_length,
          wrappers.PHASE_OBSERVATION in policy.observation_keys,
          policy.task_kwargs)


class BatchedBackend:
  """ARS rollouts and evaluation episodes on `BatchedWalk`s, one lane per
  core.

  The jobs are grouped by engine (an iteration's rollouts; an evaluation's
  episodes of one controller) and each group split into lanes
  (`LaneJob`), at least one per worker and at most `EPISODES_PER_BATCH`
  episodes each. With one worker the lanes run in this process; with more,
  in worker processes (`local.LocalBackend`, which also replaces a worker
  that dies): a lane alternates its physics and its numpy on one core, and
  processes share no GIL. Any other job goes to local processes. The results
  equal `local.LocalBackend`'s whatever the lanes: every simulation's
  arithmetic is the same in any batch.
  """

  def __init__(self, num_workers: int,
               job_timeout_s: float = local.JOB_TIMEOUT_S):
    self._num_workers = max(1, num_workers)
    self._job_timeout_s = job_timeout_s
    self._workers = (local.LocalBackend(self._num_workers, job_timeout_s)
                     if self._num_workers > 1 else None)
    self._other = None  # Local processes for jobs that are not episodes.
    self.restarts = 0

  def run(self, specs: Sequence[Any], function: Callable,
          progress: Optional[Callable[[int, int], None]] = None) -> list:
    if function is episodes.run_episode:
      keys = [(_engine_key(job.policy, episodes.episode_length(job.steps)),
               job.controller, job.steps) for job in specs]
    elif function is rollouts.run_rollout:
      keys = [(_engine_key(spec.policy, spec.episode_length),)
              for spec in specs]
    else:
      if self._other is None:
        self._other = local.LocalBackend(self._num_workers,
                                         self._job_timeout_s)
      return self._other.run(specs, function, progress)
    groups = {}
    for index, key in enumerate(keys):
      groups.setdefault(key, []).append(index)
    lanes, members = [], []
    for key, indices in groups.items():
      count = self._num_workers * int(np.ceil(
          len(indices) / (self._num_workers * EPISODES_PER_BATCH)))
      for lane in np.array_split(np.array(indices), min(count, len(indices))):
        lanes.append(LaneJob(key[0], tuple(specs[i] for i in lane)))
        members.append(lane)

    def lane_progress(done, total):
      if progress is not None:
        progress(sum(len(m) for m in members[:done]), len(specs))

    if self._workers is None:
      parts = []
      for lane in lanes:
        parts.append(run_lane(lane))
        lane_progress(len(parts), len(lanes))
    else:
      parts = self._workers.run(lanes, run_lane, lane_progress)
      self.restarts = self._workers.restarts
    results = [None] * len(specs)
    for lane, part in zip(members, parts):
      for index, result in zip(lane, part):
        results[index] = result
    return results

  def worker_pids(self) -> list[int]:
    """The worker processes, or this one when it runs the lanes itself."""
    if self._workers is None:
      return [os.getpid()]
    return self._workers.worker_pids()

  def close(self) -> None:
    for backend in (self._workers, self._other):
      if backend is not None:
        backend.close()
