"""Rollouts of perturbed linear policies: what an ARS iteration measures.

A rollout is described by a small `RolloutSpec` (base weights, a noise-table
offset and sign, the frozen normaliser, a terrain seed): a backend's job
(`protocol.Job`), computed by `run_rollout` in a worker that keeps its
environment and noise table between calls (`backends.worker_cache`), or
with the other rollouts of its engine by `run_rollouts` (`lanes.Walkable`).
Every backend returns results in the order of the specs, so the weights of
a run do not depend on the backend or the number of workers.
"""

import dataclasses
from typing import Optional, Sequence

import numpy as np

from agents.ars import driver
from agents.ars import noise
from agents.ars import normalizer
from agents.ars import policies
from agents.backends import worker_cache
from hexapod_suite import batched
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
    return (
        f'terrain seed {self.terrain_seed}, noise offset {self.offset}, '
        f'sign {self.sign}, difficulty {self.difficulty}'
    )

  def run(self) -> 'RolloutResult':
    return run_rollout(self)

  def lane_key(self) -> tuple:
    return driver.engine_key(self.policy, self.episode_length)

  @classmethod
  def walk_together(
      cls, specs: Sequence['RolloutSpec']
  ) -> list['RolloutResult']:
    """The results of `specs` of one engine, walked on it together."""
    first = specs[0]
    return run_rollouts(
        driver.batched_engine(first.policy, first.episode_length), specs
    )


@dataclasses.dataclass
class RolloutResult:
  total_reward: float
  steps: int
  failed: bool
  reward_terms: dict[str, float]  # Sums over the episode, unweighted.
  forward_distance: float
  stats: Optional[normalizer.RunningStats]
  diverged: bool = False  # MuJoCo found the simulation invalid.


def perturbed_weights(spec: RolloutSpec) -> np.ndarray:
  """W + sign * nu * delta(offset): the weights the rollout acts with."""
  weights = spec.policy.weights
  if spec.sign:
    table = worker_cache.cached(
        ('noise', spec.noise_seed), lambda: noise.NoiseTable(spec.noise_seed)
    )
    direction = table.get(spec.offset, weights.size).reshape(weights.shape)
    weights = weights + spec.sign * spec.noise_std * direction
  return weights


def run_rollouts(engine, specs: Sequence[RolloutSpec]) -> list[RolloutResult]:
  """The results of `specs`, walked together by `engine` (batched, or a
  `driver.ComposerEngine` for one spec).

  The normaliser's statistics are pushed before each step, of the
  observation the policy acts on.
  """
  policy = specs[0].policy
  collect = np.array([spec.collect_stats for spec in specs])
  collect_all = bool(collect.all())  # The usual case: whole rows.
  stats = normalizer.BatchStats(len(specs), policy.observation_size)

  class Collect(driver.Observer):

    def before_step(self, ids, observations):
      if collect_all:
        stats.push(batched.rows_index(ids, len(specs)), observations)
      else:
        stats.push(ids[collect[ids]], observations[collect[ids]])

  total, terms = driver.walk(
      engine,
      policy,
      [perturbed_weights(spec) for spec in specs],
      engine.reset(
          [spec.terrain_seed for spec in specs],
          [spec.difficulty for spec in specs],
      ),
      observer=Collect(),
  )
  forward = engine.forward_distances
  failed = engine.failed
  return [
      RolloutResult(
          total_reward=float(total[i]),
          steps=int(engine.steps[i]),
          failed=bool(failed[i]),
          reward_terms={
              name: float(terms[name][i]) for name in rewards.TERM_NAMES
          },
          forward_distance=float(forward[i]),
          stats=stats.of(i) if collect[i] else None,
          diverged=bool(engine.diverged[i]),
      )
      for i in range(len(specs))
  ]


def run_rollout(spec: RolloutSpec) -> RolloutResult:
  """Runs one episode in this process, in its kept Composer environment."""
  policy = spec.policy
  engine = worker_cache.cached(
      (
          'env',
          policy.task,
          policy.action_space,
          policy.gait,
          spec.episode_length,
          policy.task_kwargs,
      ),
      lambda: driver.ComposerEngine(
          policy.make_environment(
              time_limit=spec.episode_length * tasks.CONTROL_TIMESTEP
          )
      ),
  )
  return run_rollouts(engine, [spec])[0]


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
  return {
      name: sum(r.reward_terms[name] for r in results) / max(steps, 1)
      for name in rewards.TERM_NAMES
  }
