"""Rollouts of perturbed linear policies, on local processes or Ray actors.

A rollout is described by a small `RolloutSpec` (base weights, a noise-table
offset and sign, the frozen normaliser, a terrain seed) and computed by
`run_rollout` in a worker that keeps its environment and noise table between
calls. Both backends run the same function and return results in the order
of the specs, so the weights of a run do not depend on the backend or the
number of workers. A worker that dies is replaced and its rollouts redone.
"""

import concurrent.futures
import dataclasses
import multiprocessing
import os
from typing import Any, Callable, Optional, Sequence

from dm_control import composer
from dm_control.rl import control
import numpy as np

from agents import noise
from agents import normalizer
from agents import policies
from hexapod_suite import rewards
from hexapod_suite import tasks


@dataclasses.dataclass(frozen=True)
class RolloutSpec:
  """One episode: W + sign * nu * delta(offset), on terrain `terrain_seed`.

  The policy names its environment (task, action space, gait, task keyword
  arguments); the episode lasts at most `episode_length` control steps, on
  ground of terrain difficulty `difficulty` (None: the task's own).
  """
  episode_length: int
  noise_seed: int
  policy: policies.LinearPolicy
  offset: int
  sign: int  # +1, -1, or 0 for the unperturbed weights.
  noise_std: float
  terrain_seed: int
  collect_stats: bool
  difficulty: Optional[float] = None

  def describe(self) -> str:
    return (f'terrain seed {self.terrain_seed}, noise offset {self.offset}, '
            f'sign {self.sign}, difficulty {self.difficulty}')


@dataclasses.dataclass
class RolloutResult:
  total_reward: float
  steps: int
  failed: bool
  reward_terms: dict[str, float]  # Sums over the episode, unweighted.
  forward_distance: float
  stats: Optional[normalizer.RunningStats]


_WORKER_CACHE = {}  # Per process: environments and noise tables.
# A rollout whose worker dies this many times stops the run: it is not the
# worker but the rollout (or the machine) that is broken.
MAX_ATTEMPTS = 3
_ERR_GIVE_UP = ('A job killed its worker {attempts} times ({job}); '
                'giving up.')


def cached(key, make, keep: Optional[int] = None):
  """This process's object for `key`, made on first use and kept.

  With `keep`, at most that many objects of this key's kind (`key[0]`) stay:
  the least recently used is closed and dropped.
  """
  if key in _WORKER_CACHE:
    _WORKER_CACHE[key] = _WORKER_CACHE.pop(key)  # The most recent now.
    return _WORKER_CACHE[key]
  if keep is not None:
    same_kind = [k for k in _WORKER_CACHE if k[0] == key[0]]
    for old in same_kind[:max(0, len(same_kind) - keep + 1)]:
      dropped = _WORKER_CACHE.pop(old)
      if hasattr(dropped, 'close'):
        dropped.close()
  _WORKER_CACHE[key] = make()
  return _WORKER_CACHE[key]


def perturbed_weights(spec: RolloutSpec) -> np.ndarray:
  """W + sign * nu * delta(offset): the weights the rollout acts with."""
  weights = spec.policy.weights
  if spec.sign:
    table = cached(('noise', spec.noise_seed),
                   lambda: noise.NoiseTable(spec.noise_seed))
    direction = table.get(spec.offset, weights.size).reshape(weights.shape)
    weights = weights + spec.sign * spec.noise_std * direction
  return weights


def run_rollout(spec: RolloutSpec) -> RolloutResult:
  """Runs one episode in this process."""
  policy = spec.policy
  env = cached(
      ('env', policy.task, policy.action_space, policy.gait,
       spec.episode_length, policy.task_kwargs),
      lambda: policy.make_environment(
          time_limit=spec.episode_length * tasks.CONTROL_TIMESTEP))
  weights = perturbed_weights(spec)
  env.task.arena.difficulty = spec.difficulty
  env.random_state.seed(spec.terrain_seed)
  stats = (normalizer.RunningStats.empty(policy.observation_size)
           if spec.collect_stats else None)
  terms = dict.fromkeys(rewards.TERM_NAMES, 0.0)
  total, steps, diverged = 0.0, 0, False
  smooth = policy.action_filter()
  try:
    time_step = env.reset()
    while not time_step.last():
      observation = policy.flatten(time_step.observation)
      if stats is not None:
        stats.push(observation)
      time_step = env.step(smooth(policy.act(observation, weights)))
      total += time_step.reward
      steps += 1
      for name, value in env.task.reward_terms.items():
        terms[name] += value
  except (control.PhysicsError, composer.EpisodeInitializationError):
    # A perturbed policy that breaks the simulation has failed; the same
    # rollout would fail again on resume, so it must not stop training.
    diverged = True
  torso = env.physics.bind(env.task.walker.root_body).xpos
  return RolloutResult(
      total_reward=total, steps=steps,
      failed=diverged or env.task.termination.is_failure,
      reward_terms=terms,
      forward_distance=float(torso[1] - env.task.start_position[1]),
      stats=stats)


def _count_attempt(attempts: list[int], index: int, job):
  """Counts one more try of job `index`; gives up after MAX_ATTEMPTS."""
  attempts[index] += 1
  if attempts[index] > MAX_ATTEMPTS:
    raise RuntimeError(_ERR_GIVE_UP.format(attempts=MAX_ATTEMPTS,
                                           job=job.describe()))


def _report(progress: Optional[Callable[[int, int], None]], done: int,
            total: int) -> None:
  if progress is not None:
    progress(done, total)


class LocalBackend:
  """Worker processes on this machine (spawned, so no GL or MuJoCo state is
  forked)."""

  rollout_function = staticmethod(run_rollout)

  def __init__(self, num_workers: int):
    self._num_workers = num_workers
    self._pool = None
    self.restarts = 0  # Pools started again after a worker died.

  def _start(self):
    self._pool = concurrent.futures.ProcessPoolExecutor(
        self._num_workers, mp_context=multiprocessing.get_context('spawn'))

  def worker_pids(self) -> list[int]:
    """Process ids of the live workers (empty before the first run)."""
    if self._pool is None:
      return []
    return [p.pid for p in self._pool._processes.values()]  # pylint: disable=protected-access

  def run(self, specs: Sequence[Any], function: Optional[Callable] = None,
          progress: Optional[Callable[[int, int], None]] = None) -> list:
    """`function(spec)` for every spec (default `run_rollout`), in order.

    `progress(done, total)` is called as results arrive.
    """
    function = function or self.rollout_function
    results = [None] * len(specs)
    attempts = [0] * len(specs)
    pending = list(range(len(specs)))
    while pending:
      for i in pending:
        _count_attempt(attempts, i, specs[i])
      if self._pool is None:
        self._start()
      broken = False
      try:
        futures = {self._pool.submit(function, specs[i]): i for i in pending}
        for future in concurrent.futures.as_completed(futures):
          try:
            results[futures[future]] = future.result()
            _report(progress, sum(r is not None for r in results), len(specs))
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


class RayBackend:
  """The same workers as Ray actors, for a cluster (`address`) or locally."""

  def __init__(self, num_workers: int, address: Optional[str] = None):
    import ray  # pylint: disable=g-import-not-at-top
    self._ray = ray
    if not ray.is_initialized():
      if address:
        ray.init(address=address, log_to_driver=False)
      else:
        ray.init(num_cpus=num_workers, log_to_driver=False,
                 include_dashboard=False)
    self._actor_class = ray.remote(num_cpus=1)(_RolloutActor)
    self._actors = [self._actor_class.remote() for _ in range(num_workers)]

  def worker_pids(self) -> list[int]:
    """Process ids of the actors (on this machine or the cluster's)."""
    return self._ray.get([actor.pid.remote() for actor in self._actors])

  def run(self, specs: Sequence[Any], function: Optional[Callable] = None,
          progress: Optional[Callable[[int, int], None]] = None) -> list:
    """As `LocalBackend.run`."""
    function = function or run_rollout
    ray = self._ray
    results = [None] * len(specs)
    attempts = [0] * len(specs)
    queue = list(range(len(specs)))
    running = {}  # Object ref -> (spec index, actor slot).
    idle = list(range(len(self._actors)))
    while queue or running:
      while queue and idle:
        slot, index = idle.pop(), queue.pop(0)
        _count_attempt(attempts, index, specs[index])
        running[self._actors[slot].run.remote(function, specs[index])] = (
            index, slot)
      done, _ = ray.wait(list(running), num_returns=1)
      index, slot = running.pop(done[0])
      try:
        results[index] = ray.get(done[0])
        _report(progress, sum(r is not None for r in results), len(specs))
      except ray.exceptions.RayActorError:
        ray.kill(self._actors[slot])  # Gone or unreachable: replace it.
        self._actors[slot] = self._actor_class.remote()
        queue.insert(0, index)
      idle.append(slot)
    return results

  def close(self):
    for actor in self._actors:
      self._ray.kill(actor)
    self._actors = []


class _RolloutActor:

  def pid(self) -> int:
    return os.getpid()

  def run(self, function: Callable, spec):
    return function(spec)


BACKENDS = ('local', 'ray', 'batched')


def make_backend(name: str, num_workers: int,
                 ray_address: Optional[str] = None):
  """'local' processes, 'ray' actors, or 'batched': the episodes of a job
  list walked together, one `mujoco.batch.Batch` per worker process."""
  if name == 'local':
    return LocalBackend(num_workers)
  if name == 'ray':
    return RayBackend(num_workers, ray_address)
  if name == 'batched':
    from agents import batched  # pylint: disable=g-import-not-at-top
    return batched.BatchedBackend(num_workers)
  raise ValueError(f'Unknown backend {name!r}; valid: {list(BACKENDS)}.')


def stats_of(results: Sequence[RolloutResult], size: int):
  """The merged normaliser statistics of `results`, in their order."""
  merged = normalizer.RunningStats.empty(size)
  for result in results:
    if result.stats is not None:
      merged = merged.merged(result.stats)
  return merged


def mean_terms(results: Sequence[RolloutResult]) -> dict[str, float]:
  """Per-step mean of each reward term over all the results' steps."""
  steps = sum(r.steps for r in results)
  return {name: sum(r.reward_terms[name] for r in results) / max(steps, 1)
          for name in rewards.TERM_NAMES}

