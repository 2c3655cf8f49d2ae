"""agents.curriculum: the difficulty schedules of training."""

import numpy as np
import pytest

from agents.ars import curriculum


def test_levels_rise_with_progress_fall_without_and_leave_the_top():
  flat = curriculum.FLAT_SPEED * 10.0
  levels = np.array([0, 3, 3, 9, 0])
  distances = np.array([0.9, 0.9, 0.1, 0.9, 0.1]) * flat
  new = curriculum.next_levels(levels, distances, 10.0, seed=0, iteration=4)
  np.testing.assert_array_equal(new[[0, 1, 2, 4]], [1, 4, 2, 0])
  assert 0 <= new[3] < curriculum.LEVELS  # Cleared the top: anywhere.
  again = curriculum.next_levels(levels, distances, 10.0, seed=0, iteration=4)
  np.testing.assert_array_equal(new, again)


def test_in_between_progress_keeps_the_level():
  flat = curriculum.FLAT_SPEED * 10.0
  middle = 0.5 * (curriculum.PROMOTE + curriculum.DEMOTE) * flat
  np.testing.assert_array_equal(
      curriculum.next_levels(np.array([5]), np.array([middle]), 10.0, 0, 0), [5]
  )


def test_schedules_give_each_direction_a_difficulty():
  levels = np.array([0, 9, 3])
  np.testing.assert_array_equal(
      curriculum.difficulties('fixed', 0.4, levels, 0, 0), [0.4] * 3
  )
  np.testing.assert_allclose(
      curriculum.difficulties('curriculum', 0.4, levels, 0, 0),
      [0.0, 1.0, 1 / 3],
  )
  uniform = curriculum.difficulties('uniform', 0.4, np.zeros(200, int), 1, 2)
  assert 0 <= uniform.min() and uniform.max() <= 1
  assert abs(uniform.mean() - 0.5) < 0.1
  np.testing.assert_array_equal(
      uniform, curriculum.difficulties('uniform', 0.9, np.zeros(200, int), 1, 2)
  )
  assert not np.array_equal(
      uniform, curriculum.difficulties('uniform', 0.4, np.zeros(200, int), 1, 3)
  )
  with pytest.raises(ValueError, match='valid'):
    curriculum.difficulties('sometimes', 0.4, levels, 0, 0)


def test_a_second_ground_takes_its_share_of_slots_spread_evenly():
  np.testing.assert_array_equal(
      curriculum.second_ground_slots(8, 0.5), [0, 1] * 4
  )
  quarter = curriculum.second_ground_slots(8, 0.25)
  np.testing.assert_array_equal(np.flatnonzero(quarter), [3, 7])
  assert curriculum.second_ground_slots(3, 1.0).all()
  with pytest.raises(ValueError, match='none of 3 directions'):
    curriculum.second_ground_slots(3, 0.2)
