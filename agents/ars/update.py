"""Augmented Random Search (Mania, Guy & Recht 2018) for linear policies.

One iteration: N directions delta_k from the shared noise table; rollouts of
W + nu delta_k and W - nu delta_k on the same terrain (common random
numbers); the top b directions by max(r+, r-); then

    W += alpha / (b sigma_R) sum_k (r+_k - r-_k) delta_k     (sigma_R: std of
                                                              the 2b returns)
V2 normalises observations with running statistics, frozen during the
iteration and merged after it.
"""

import dataclasses
import functools
import numbers
from typing import Optional

import numpy as np

from hexapod_suite import arguments

# Terrain seeds of training episodes are drawn from this range; evaluation
# uses seeds below it, so no evaluation terrain is ever trained on.
TRAINING_SEEDS = (1_000_000_000, 2_000_000_000)


@dataclasses.dataclass(frozen=True)
class ARSConfig:
  """Hyperparameters; the defaults are the paper's (Section 3.4) but b,
  which the paper does not give.

  Attributes:
    num_directions: N, directions per iteration (8 in the paper).
    top_directions: b <= N, directions used in the update: the 4 of 8 with
      the highest max(r+, r-) (ARS's V2-t). With all 8 the default run's
      gain over the CPG spread 5x over training seeds; on three seeds no
      study reports, the best 4 walked farther on validation
      (docs/decisions/ars-hyperparameters.md).
    step_size: alpha (0.015 in the paper).
    noise: nu, exploration noise std (0.05 in the paper).
    normalize_observations: V2 (True) or V1 (False).
  """

  num_directions: int = 8
  top_directions: int = 4
  step_size: float = 0.015
  noise: float = 0.05
  normalize_observations: bool = True

  def __post_init__(self):
    """Refuses settings no run could use; keeps them as plain Python
    numbers (a numpy one breaks config.json)."""
    for name in ('num_directions', 'top_directions'):
      value = getattr(self, name)
      if not isinstance(value, numbers.Integral) or isinstance(value, bool):
        raise ValueError(f'{name} must be an integer, got {value!r}.')
      object.__setattr__(self, name, int(value))
    for name in ('step_size', 'noise'):
      object.__setattr__(
          self,
          name,
          arguments.checked_real(
              getattr(self, name),
              name,
              'a finite number above 0',
              lambda value: value > 0,
          ),
      )
    if not isinstance(self.normalize_observations, bool):
      raise TypeError(
          'normalize_observations must be a bool, got '
          f'{self.normalize_observations!r}.'
      )
    if self.num_directions < 1:
      raise ValueError(
          f'num_directions must be at least 1, got ' f'{self.num_directions}.'
      )
    if not 1 <= self.top_directions <= self.num_directions:
      raise ValueError(
          f'top_directions must be in [1, num_directions='
          f'{self.num_directions}], got {self.top_directions}.'
      )


def best_directions(
    returns_plus: np.ndarray, returns_minus: np.ndarray, top_directions: int
) -> np.ndarray:
  """Indices of the b directions with the highest max(r+, r-), best first
  (ties in direction order): the ones the update uses."""
  best = np.maximum(returns_plus, returns_minus)
  return np.argsort(-best, kind='stable')[:top_directions]


def ars_update(
    weights: np.ndarray,
    directions: np.ndarray,
    returns_plus: np.ndarray,
    returns_minus: np.ndarray,
    top_directions: int,
    step_size: float,
    grounds: Optional[np.ndarray] = None,
) -> np.ndarray:
  """The new weights from one iteration's returns.

  Args:
    weights: (...) current weights.
    directions: (N, ...) the perturbation directions delta_k.
    returns_plus, returns_minus: (N,) returns of W + nu delta, W - nu delta.
    top_directions: b.
    step_size: alpha.
    grounds: (N,) the ground each direction walked (None: one). Each ground
      ranks its own directions and scales them by its own sigma_R
      (`ground_tops`): a ground whose returns run lower, as a rougher one's
      do, would otherwise lose its share of the update to the other.
  """
  steps = []
  for top in ground_tops(returns_plus, returns_minus, top_directions, grounds):
    sigma = np.std(np.concatenate([returns_plus[top], returns_minus[top]]))
    if sigma == 0:
      continue  # No signal: every return was the same.
    differences = returns_plus[top] - returns_minus[top]
    step = np.tensordot(differences, directions[top], axes=1)
    steps.append(step_size / (top_directions * sigma) * step)
  if not steps:
    return weights.copy()
  # One ground: exactly the one-ground update's arithmetic.
  return weights + functools.reduce(np.add, steps)


def ground_tops(
    returns_plus: np.ndarray,
    returns_minus: np.ndarray,
    top_directions: int,
    grounds: Optional[np.ndarray] = None,
) -> list[np.ndarray]:
  """The directions the update uses, per ground: each ground's best by
  max(r+, r-), b shared between grounds in proportion to their directions
  (at least one each)."""
  if grounds is None:
    return [best_directions(returns_plus, returns_minus, top_directions)]
  grounds = np.asarray(grounds)
  names = np.unique(grounds)
  members = [np.flatnonzero(grounds == name) for name in names]
  shares = [
      max(1, round(top_directions * len(m) / len(grounds))) for m in members[1:]
  ]
  counts = [top_directions - sum(shares)] + shares
  if not all(1 <= c <= len(m) for c, m in zip(counts, members)):
    raise ValueError(
        f'top_directions {top_directions} cannot be shared between grounds '
        f'of {[len(m) for m in members]} directions.'
    )
  return [
      m[best_directions(returns_plus[m], returns_minus[m], c)]
      for m, c in zip(members, counts)
  ]


def iteration_plan(
    seed: int,
    iteration: int,
    num_directions: int,
    dim: int,
    noise_table_size: int,
):
  """Noise offsets (N,) and terrain seeds (N,) of one iteration.

  Derived from (seed, iteration) alone, so a resumed run and any number of
  workers draw exactly the same directions and terrains.
  """
  rng = np.random.default_rng([seed, iteration])
  offsets = rng.integers(0, noise_table_size - dim + 1, size=num_directions)
  terrains = rng.integers(*TRAINING_SEEDS, size=num_directions)
  return offsets, terrains
