"""The observation normaliser: merged statistics equal pooled ones."""

import numpy as np

from agents.ars import normalizer


def test_merging_statistics_equals_computing_on_all_the_data():
  rng = np.random.default_rng(1)
  data = rng.normal(loc=3.0, scale=[0.5, 2.0, 7.0], size=(300, 3))
  merged = normalizer.RunningStats.empty(3)
  for chunk in np.split(data, [40, 41, 200]):  # Uneven, one of size 1.
    part = normalizer.RunningStats.empty(3)
    for row in chunk:
      part.push(row)
    merged = merged.merged(part)
  assert merged.count == 300
  np.testing.assert_allclose(merged.mean, data.mean(axis=0), rtol=1e-12)
  np.testing.assert_allclose(merged.std, data.std(axis=0), rtol=1e-12)


def test_constant_coordinates_are_not_blown_up():
  stats = normalizer.RunningStats.empty(2)
  for value in (1.0, 2.0, 3.0):
    stats.push(np.array([value, 5.0]))
  np.testing.assert_allclose(stats.std, [np.sqrt(2 / 3), 1.0])
