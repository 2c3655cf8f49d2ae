"""Intervals and paired tests on data with known answers."""

import numpy as np
import pytest

from agents.measuring import statistics


def test_bootstrap_interval_covers_the_mean_and_narrows_with_data():
  rng = np.random.RandomState(0)
  few = rng.normal(1.0, 1.0, size=20)
  many = rng.normal(1.0, 1.0, size=2000)
  low, high = statistics.bootstrap_interval(few, np.random.RandomState(1))
  assert low < np.mean(few) < high
  low_many, high_many = statistics.bootstrap_interval(
      many, np.random.RandomState(1)
  )
  assert low_many < 1.0 < high_many
  assert high_many - low_many < (high - low) / 5


def test_weighted_mean_counts_steps():
  # Two episodes: 100 steps at 0.01 rad, 300 steps at 0.03 rad.
  assert statistics.weighted_mean([0.01, 0.03], [100, 300]) == (
      pytest.approx(0.025)
  )


def test_paired_difference_and_wilcoxon():
  rng = np.random.RandomState(0)
  base = rng.normal(2.0, 0.5, size=30)
  better = base + 0.2 + rng.normal(0, 0.05, size=30)
  test = statistics.paired_difference(better, base, np.random.RandomState(0))
  assert test['mean'] == pytest.approx(0.2, abs=0.03)
  assert test['ci95'][0] > 0
  assert test['wilcoxon_p'] < 1e-4
  assert test['greater'] == 30 and test['pairs'] == 30
  assert statistics.wilcoxon_p_value(np.zeros(5)) == 1.0


def test_a_new_draw_lands_in_the_prediction_interval_95_times_in_100():
  rng = np.random.default_rng(0)
  trials = 4000
  inside = 0
  for _ in range(trials):
    seeds = rng.normal(5.0, 0.1, size=6)
    low, high = statistics.prediction_interval(seeds[:5])
    inside += low <= seeds[5] <= high
  # Binomial sd at 0.95 over 4000 trials: 0.0034.
  assert abs(inside / trials - 0.95) < 0.012
  assert np.isnan(statistics.prediction_interval([5.0])).all()


def test_the_mean_interval_covers_the_mean_95_times_in_100():
  rng = np.random.default_rng(1)
  trials = 4000
  inside = 0
  for _ in range(trials):
    low, high = statistics.mean_interval(rng.normal(5.0, 0.1, size=3))
    inside += low <= 5.0 <= high
  assert abs(inside / trials - 0.95) < 0.012
  assert np.isnan(statistics.mean_interval([5.0])).all()
