"""Validation: the unperturbed policy walked on fixed terrains in training.

ARS's perturbed returns say how the search goes, not how far the policy it
holds walks. Every `every` iterations (and after the last) the current
weights, with the normaliser so far, walk `terrains` fixed terrains for
`steps` control steps each. Those distances are the learning curve in
metres, and, with `select`, the run keeps the iterate that walked farthest.

The validation terrains are their own range of seeds, apart from the
training terrains (`update.TRAINING_SEEDS`) and from the evaluation's (drawn
below them), so selecting an iterate never looks at a terrain the evaluation
reports. Validation draws nothing from the run's random streams: with or
without it, a run's weights are the same.
"""

import dataclasses
from typing import Optional, Sequence

import numpy as np

from agents.ars import policies
from agents.ars import rollouts
from hexapod_suite import arguments

# Terrain seeds of validation episodes; no training or evaluation terrain
# comes from this range.
VALIDATION_SEEDS = (2_000_000_000, 3_000_000_000)
_SEED_STREAM = 20_240_524  # Fixes which validation terrains there are.
_MAX_STEPS = 360_000  # tasks.check_time_limit's hour at 0.01 s a step.


@dataclasses.dataclass(frozen=True)
class ValidationConfig:
  """When and how a training run validates.

  Attributes:
    every: iterations between validations; 0 validates never.
    terrains: validation terrains, the same in every validation.
    steps: control steps per validation episode (5000: the evaluation's).
    select: keep the iterate that walked farthest as the run's policy,
      rather than the last one.
  """

  every: int = 0
  terrains: int = 16
  steps: int = 5000
  select: bool = False

  def __post_init__(self):
    for name, low in (('every', 0), ('terrains', 1), ('steps', 1)):
      object.__setattr__(
          self,
          name,
          arguments.checked_integer(
              getattr(self, name), f'validation {name}', low
          ),
      )
    if self.steps > _MAX_STEPS:
      raise ValueError(
          f'validation steps must be at most {_MAX_STEPS}, '
          f'got {self.steps}.'
      )
    if not isinstance(self.select, bool):
      raise TypeError(
          f'validation select must be a bool, got ' f'{self.select!r}.'
      )
    if self.select and not self.every:
      raise ValueError(
          'Selecting by validation needs validations: '
          'every must be at least 1.'
      )

  @property
  def enabled(self) -> bool:
    return self.every > 0


# What `python -m agents.train` does unless told otherwise: validate every
# 25 iterations (11 times in the default 250) and keep the farthest iterate.
# The library's `TrainConfig` validates only when asked.
DEFAULT_RUN = ValidationConfig(every=25, select=True)


def terrain_seeds(count: int) -> np.ndarray:
  """`count` distinct validation terrain seeds, the same in every run."""
  low, high = VALIDATION_SEEDS
  rng = np.random.default_rng(_SEED_STREAM)
  return low + rng.choice(high - low, size=count, replace=False)


def due(config: ValidationConfig, done: int, iterations: int) -> bool:
  """Whether the run validates after `done` of its `iterations` (0: the
  starting policy)."""
  return config.enabled and (done % config.every == 0 or done == iterations)


def specs(
    policy: policies.LinearPolicy,
    config: ValidationConfig,
    difficulty: Optional[float],
) -> list[rollouts.RolloutSpec]:
  """The validation episodes of `policy` (its own weights, no noise)."""
  return [
      rollouts.RolloutSpec(
          episode_length=config.steps,
          noise_seed=0,
          policy=policy,
          offset=0,
          sign=0,
          noise_std=0.0,
          terrain_seed=int(seed),
          collect_stats=False,
          difficulty=difficulty,
      )
      for seed in terrain_seeds(config.terrains)
  ]


def summary(done: int, results: Sequence[rollouts.RolloutResult]) -> dict:
  """One validation's row: after `done` iterations, the distance along +y
  of each terrain, their mean, and the episodes that fell."""
  return row(
      done, [r.forward_distance for r in results], [r.failed for r in results]
  )


def row(done: int, distances: Sequence[float], failed: Sequence[bool]) -> dict:
  """A validation's row of any learner, from its episodes' distances and
  failures."""
  distances = [float(d) for d in distances]
  return {
      'iteration': done,
      'distance_mean': float(np.mean(distances)),
      'falls': int(sum(bool(f) for f in failed)),
      'distances': distances,
  }


def best(rows: Sequence[dict]) -> int:
  """The index of the row that walked farthest (the earliest of equals)."""
  return int(np.argmax([row['distance_mean'] for row in rows]))
