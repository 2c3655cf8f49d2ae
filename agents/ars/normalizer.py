"""Running mean and standard deviation of observations (ARS V2).

Welford's online update, and the pairwise merge of Chan et al., so that every
worker accumulates the statistics of its own rollouts and the learner merges
them after the iteration: merging equals computing on the concatenated data.
Within an iteration the policy normalises with frozen statistics.
"""

import dataclasses

import numpy as np

from hexapod_suite import compiled

# Below this std a coordinate is treated as constant (std 1), so that a
# sensor that never moved (a foot contact that stayed down) is not blown up.
_MIN_STD = 1e-6


@compiled.formula
def welford_push(count, mean: np.ndarray, m2: np.ndarray, x: np.ndarray):
  """Welford's update by one sample x: the new (count, mean, m2).

  Element by element, so a batch of statistics (count of shape (..., 1))
  gets the very numbers each would get alone.
  """
  count = count + 1
  delta = x - mean
  mean = mean + delta / count
  return count, mean, m2 + delta * (x - mean)


@dataclasses.dataclass
class RunningStats:
  """Count, mean (n,) and sum of squared deviations (n,) of the data seen."""

  count: float
  mean: np.ndarray
  m2: np.ndarray

  @classmethod
  def empty(cls, size: int) -> 'RunningStats':
    return cls(0.0, np.zeros(size), np.zeros(size))

  def push(self, x: np.ndarray) -> None:
    """Adds one sample (n,)."""
    self.count, self.mean, self.m2 = welford_push(
        self.count, self.mean, self.m2, x
    )

  def merged(self, other: 'RunningStats') -> 'RunningStats':
    """The statistics of both data sets together."""
    count = self.count + other.count
    if count == 0:
      return RunningStats(0.0, self.mean.copy(), self.m2.copy())
    delta = other.mean - self.mean
    mean = self.mean + delta * (other.count / count)
    m2 = self.m2 + other.m2 + delta**2 * (self.count * other.count / count)
    return RunningStats(count, mean, m2)

  @property
  def std(self) -> np.ndarray:
    """Population std (n,); 1 where there are fewer than two samples."""
    if self.count < 2:
      return np.ones_like(self.mean)
    std = np.sqrt(self.m2 / self.count)
    return np.where(std < _MIN_STD, 1.0, std)


class BatchStats:
  """The `RunningStats` of many episodes at once, one row each, pushed with
  the same `welford_push`, so each row's statistics are the same."""

  def __init__(self, n: int, size: int):
    self.count = np.zeros(n)
    self.mean = np.zeros((n, size))
    self.m2 = np.zeros((n, size))

  def push(self, rows: np.ndarray | slice, x: np.ndarray) -> None:
    """Adds one sample to each of `rows`, x (len(rows), size)."""
    count, self.mean[rows], self.m2[rows] = welford_push(
        self.count[rows, None], self.mean[rows], self.m2[rows], x
    )
    self.count[rows] = count[:, 0]

  def of(self, i: int) -> RunningStats:
    """Row i's statistics."""
    return RunningStats(
        float(self.count[i]), self.mean[i].copy(), self.m2[i].copy()
    )
