"""Confidence intervals and paired tests for the evaluation's figures.

Episodes are the unit of resampling: a mean over steps (roll, pitch) is a
step-weighted mean of episodes, and its interval resamples whole episodes,
because the steps of one episode are not independent.
"""

from typing import Optional

import numpy as np
from scipy import stats

RESAMPLES = 10_000
CONFIDENCE = 0.95


def _as_weighted(values, weights) -> tuple[np.ndarray, np.ndarray]:
  values = np.asarray(values, dtype=float)
  if weights is None:
    return values, np.ones_like(values)
  return values, np.asarray(weights, dtype=float)


def weighted_mean(
    values: np.ndarray, weights: Optional[np.ndarray] = None
) -> float:
  """The mean of `values`, each counted `weights` times (default once)."""
  values, weights = _as_weighted(values, weights)
  return float(np.sum(weights * values) / np.sum(weights))


def bootstrap_interval(
    values: np.ndarray,
    random_state: np.random.RandomState,
    weights: Optional[np.ndarray] = None,
    resamples: int = RESAMPLES,
    confidence: float = CONFIDENCE,
) -> tuple[float, float]:
  """Percentile bootstrap interval of `weighted_mean(values, weights)`."""
  values, weights = _as_weighted(values, weights)
  picks = random_state.randint(0, len(values), size=(resamples, len(values)))
  means = np.sum(weights[picks] * values[picks], axis=1) / np.sum(
      weights[picks], axis=1
  )
  tail = 100 * (1 - confidence) / 2
  low, high = np.percentile(means, [tail, 100 - tail])
  return float(low), float(high)


def wilcoxon_p_value(differences: np.ndarray) -> float:
  """Two-sided Wilcoxon signed-rank p-value of paired differences.

  1.0 where every difference is zero: nothing to tell the pairs apart.
  """
  differences = np.asarray(differences, dtype=float)
  if not np.any(differences):
    return 1.0
  return float(stats.wilcoxon(differences).pvalue)


def paired_difference(
    a: np.ndarray, b: np.ndarray, random_state: np.random.RandomState
) -> dict:
  """Mean of a - b over pairs, its bootstrap interval, Wilcoxon p, a > b."""
  differences = np.asarray(a, dtype=float) - np.asarray(b, dtype=float)
  low, high = bootstrap_interval(differences, random_state)
  return {
      'mean': float(np.mean(differences)),
      'ci95': [low, high],
      'wilcoxon_p': wilcoxon_p_value(differences),
      'pairs': len(differences),
      'greater': int(np.sum(differences > 0)),
      'less': int(np.sum(differences < 0)),
  }


def mcnemar_exact(a: np.ndarray, b: np.ndarray) -> dict:
  """Exact McNemar test of paired binary outcomes (a_i, b_i).

  Only the discordant pairs tell the two apart: under the null each is
  equally likely to be (True, False) or (False, True), so their split is
  Binomial(n, 1/2); the p-value is the two-sided binomial test's.
  """
  a, b = np.asarray(a, bool), np.asarray(b, bool)
  only_a, only_b = int(np.sum(a & ~b)), int(np.sum(~a & b))
  discordant = only_a + only_b
  p = (
      1.0
      if discordant == 0
      else float(stats.binomtest(only_a, discordant, 0.5).pvalue)
  )
  return {'pairs': len(a), 'only_first': only_a, 'only_second': only_b, 'p': p}


def proportion_interval(
    successes: int, trials: int, confidence: float = CONFIDENCE
) -> tuple[float, float]:
  """Clopper-Pearson (exact) interval of a proportion."""
  if trials == 0:
    return float('nan'), float('nan')
  interval = stats.binomtest(successes, trials).proportion_ci(
      confidence, method='exact'
  )
  return float(interval.low), float(interval.high)


def _t_interval(
    values: np.ndarray, confidence: float, new_draws: int
) -> tuple[float, float]:
  """mean +- t * s * sqrt(new_draws + 1/n), under a normal model (NaN
  below 2 values)."""
  values = np.asarray(values, float)
  n = len(values)
  if n < 2:
    return float('nan'), float('nan')
  half = (
      stats.t.ppf(0.5 + confidence / 2, n - 1)
      * values.std(ddof=1)
      * np.sqrt(new_draws + 1 / n)
  )
  return float(values.mean() - half), float(values.mean() + half)


def prediction_interval(
    values: np.ndarray, confidence: float = CONFIDENCE
) -> tuple[float, float]:
  """Where one more draw from the population of `values` falls: mean +- t *
  s * sqrt(1 + 1/n). Across training seeds it is the interval a new seed's
  figure should land in."""
  return _t_interval(values, confidence, new_draws=1)


def mean_interval(
    values: np.ndarray, confidence: float = CONFIDENCE
) -> tuple[float, float]:
  """Student's t interval of the population mean of `values`: mean +- t *
  s / sqrt(n). Over a few training seeds, where a bootstrap has too few
  values to resample."""
  return _t_interval(values, confidence, new_draws=0)
