"""Measured episodes, on the real simulator."""

import pytest

from agents.measuring import episodes


def test_a_pure_cpg_episode_walks_and_is_measured():
  policy = episodes.pure_cpg('flat_walk', 'tripod')
  job = episodes.EpisodeJob('cpg', policy, terrain=0, seed=0, steps=300)
  row = episodes.run_episode(job).row
  assert row['steps'] == 300
  assert row['termination'] == 'step budget'
  assert not row['died']
  assert row['d_y'] > 0.2 and row['speed'] == pytest.approx(row['d_y'] / 3)
  assert abs(row['duty_factor'] - 0.5) < 0.08  # The tripod's.
  assert row['return'] > 0
