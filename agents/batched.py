"""ARS's rollouts and an evaluation's episodes on the suite's batched engine.

`hexapod_suite.batched.BatchedWalk` steps many episodes together; here a
linear policy drives them (`run_rollouts`, `record_episodes`: the numbers
`rollouts.run_rollout` and `episodes.record_episode` give one at a time), and
`BatchedBackend` runs an ARS iteration's rollouts and an evaluation's episodes
on such engines, one per worker process; any other job goes to local worker
processes.
"""

import dataclasses
import os
import time
from typing import Any, Callable, Optional, Sequence

import numpy as np

from agents import episodes
from agents import normalizer
from agents import policies
from agents import rollouts
from hexapod_suite import batched
from hexapod_suite import rewards
from hexapod_suite import tasks
from hexapod_suite import wrappers

# Evaluation episodes walked together: each has its own copy of the model
# (3.3 MB of heightfield on the rugged default).
EPISODES_PER_BATCH = 32
# Engines a worker keeps (each holds a model copy per simulation: ~105 MB on
# the 641 x 641 terrains); a sweep over terrain families meets more.
_ENGINES_KEPT = 4
_NONE = int(rewards.Termination.NONE)


class _Stats:
  """`normalizer.RunningStats` of many rollouts at once, pushed with the same
  `welford_push`, so the merged statistics are the same."""

  def __init__(self, n: int, size: int):
    self.count = np.zeros(n)
    self.mean = np.zeros((n, size))
    self.m2 = np.zeros((n, size))

  def push(self, ids: np.ndarray | slice, x: np.ndarray) -> None:
    count, self.mean[ids], self.m2[ids] = normalizer.welford_push(
        self.count[ids, None], self.mean[ids], self.m2[ids], x)
    self.count[ids] = count[:, 0]

  def of(self, i: int) -> normalizer.RunningStats:
    return normalizer.RunningStats(float(self.count[i]), self.mean[i].copy(),
                                   self.m2[i].copy())


def _walk(engine: batched.BatchedWalk, policy: policies.LinearPolicy,
          weights: Sequence[np.ndarray], observation: dict[str, np.ndarray],
          max_steps: float = np.inf,
          before_step: Optional[Callable] = None,
          after_step: Optional[Callable] = None):
  """Drives `engine`'s episodes with `policy` (weights per episode), from
  their first `observation`, until each ends or has taken `max_steps`.

  The arithmetic of `run_rollout` and `record_episode`: `policy.act` and
  the action filter, batched, give each episode the numbers it would get
  alone. `before_step(ids, observations)` and `after_step(ids, result)` see
  the running episodes. Returns the return and the summed reward terms of
  each episode.
  """
  n = engine.n
  flat = policy.flatten(observation, batch_dims=1)
  weights = np.stack(weights)
  smooth = policy.action_filter(n)
  total = np.zeros(n)
  terms = np.zeros((len(rewards.TERM_NAMES), n))

  def walking():
    running = engine.running
    if max_steps == np.inf:
      return running
    return running[engine.steps[running] < max_steps]

  ids = walking()
  while len(ids):
    rows = batched.rows_index(ids, n)
    if before_step is not None:
      before_step(ids, flat[rows])
    result = engine.step(smooth(policy.act(flat[rows], weights[rows]), rows))
    total[rows] += result.reward
    for row, name in enumerate(rewards.TERM_NAMES):
      terms[row, rows] += result.terms[name]
    flat[rows] = policy.flatten(result.observation, batch_dims=1)
    if after_step is not None:
      after_step(ids, result)
    ids = walking()
  return total, dict(zip(rewards.TERM_NAMES, terms))


def run_rollouts(engine: batched.BatchedWalk,
                 specs: Sequence[rollouts.RolloutSpec]
                 ) -> list[rollouts.RolloutResult]:
  """What `rollouts.run_rollout` returns for each spec, all run at once."""
  policy = specs[0].policy
  collect = np.array([spec.collect_stats for spec in specs])
  collect_all = bool(collect.all())  # The usual case: whole rows.
  stats = _Stats(len(specs), policy.observation_size)

  def push(ids, observations):
    if collect_all:
      stats.push(batched.rows_index(ids, len(specs)), observations)
    else:
      stats.push(ids[collect[ids]], observations[collect[ids]])

  total, terms = _walk(
      engine, policy, [rollouts.perturbed_weights(spec) for spec in specs],
      engine.reset([spec.terrain_seed for spec in specs],
                   [spec.difficulty for spec in specs]), before_step=push)
  forward = engine.forward_distances
  failed = engine.failed
  return [rollouts.RolloutResult(
      total_reward=float(total[i]), steps=int(engine.steps[i]),
      failed=bool(failed[i]),
      reward_terms={name: float(terms[name][i])
                    for name in rewards.TERM_NAMES},
      forward_distance=float(forward[i]),
      stats=stats.of(i) if collect[i] else None) for i in range(len(specs))]


def record_episodes(engine: batched.BatchedWalk, policy: policies.LinearPolicy,
                    seeds: Sequence[int], steps: int,
                    difficulties: Optional[Sequence[Optional[float]]] = None
                    ) -> list[episodes.Trajectory]:
  """What `episodes.record_episode` returns for each seed (and terrain
  difficulty), all run at once.

  `engine` must run `policy`'s task, action space and gait with an episode
  length of `episodes.episode_length(steps)`.
  """
  start = time.perf_counter()
  n = len(seeds)
  observation = engine.reset(seeds, difficulties)
  # Running episodes are all at the same step: rows are steps, columns
  # episodes.
  positions = np.empty((steps + 1, n, 3))
  positions[0] = engine.torso_positions
  attitudes = np.empty((steps, n, 3))
  contacts = np.empty((steps, n, observation['walker/foot_contacts'].shape[1]))
  power = np.empty((steps, n))

  def record(ids, result):
    step = engine.steps[ids[0]]
    seen = result.observation
    positions[step, ids] = engine.torso_positions[ids]
    attitudes[step - 1, ids] = seen['walker/attitude']
    contacts[step - 1, ids] = seen['walker/foot_contacts']
    power[step - 1, ids] = -result.terms['energy']

  total, terms = _walk(engine, policy, [policy.weights] * n, observation,
                       max_steps=steps, after_step=record)
  elapsed = time.perf_counter() - start
  failed = engine.failed
  all_steps = max(int(engine.steps.sum()), 1)
  trajectories = []
  for i in range(n):
    taken = int(engine.steps[i])
    trajectories.append(episodes.Trajectory(
        positions=positions[:taken + 1, i].copy(),
        attitudes=attitudes[:taken, i].copy(),
        contacts=contacts[:taken, i].copy(), power=power[:taken, i].copy(),
        reward_terms={name: float(terms[name][i])
                      for name in rewards.TERM_NAMES},
        total_reward=float(total[i]),
        termination=(rewards.Termination(int(engine.termination[i])).name
                     .lower() if engine.termination[i] != _NONE
                     else 'step budget'),
        failed=bool(failed[i]), control_timestep=engine.control_timestep,
        mass=engine.mass, elapsed=elapsed * taken / all_steps))
  return trajectories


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
  engine = rollouts.cached(
      ('batched', job.engine),
      lambda: batched.BatchedWalk(task, {
          **dict(task_kwargs), 'action_space': action_space, 'gait': gait,
          'phase_observation': phases,
          'time_limit': length * tasks.CONTROL_TIMESTEP}, nthread=1),
      keep=_ENGINES_KEPT)
  first = job.items[0]
  if isinstance(first, rollouts.RolloutSpec):
    return run_rollouts(engine, job.items)
  trajectories = record_episodes(engine, first.policy,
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
  in worker processes (`rollouts.LocalBackend`, which also replaces a worker
  that dies): a lane alternates its physics and its numpy on one core, and
  processes share no GIL. Any other job goes to local processes. The results
  equal `rollouts.LocalBackend`'s whatever the lanes: every simulation's
  arithmetic is the same in any batch.
  """

  def __init__(self, num_workers: int):
    self._num_workers = max(1, num_workers)
    self._workers = (rollouts.LocalBackend(self._num_workers)
                     if self._num_workers > 1 else None)
    self._other = None  # Local processes for jobs that are not episodes.
    self.restarts = 0

  def run(self, specs: Sequence[Any], function: Optional[Callable] = None,
          progress: Optional[Callable[[int, int], None]] = None) -> list:
    if function is episodes.run_episode:
      keys = [(_engine_key(job.policy, episodes.episode_length(job.steps)),
               job.controller, job.steps) for job in specs]
    elif function in (None, rollouts.run_rollout):
      keys = [(_engine_key(spec.policy, spec.episode_length),)
              for spec in specs]
    else:
      if self._other is None:
        self._other = rollouts.LocalBackend(self._num_workers)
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
