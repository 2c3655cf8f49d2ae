"""The shared noise table."""

import numpy as np

from agents.ars import noise


def test_noise_table_is_the_same_in_every_process_for_a_seed():
  first, second = noise.NoiseTable(7, size=1000), noise.NoiseTable(7, size=1000)
  np.testing.assert_array_equal(first.get(10, 50), second.get(10, 50))
  assert not np.array_equal(
      first.get(10, 50), noise.NoiseTable(8, size=1000).get(10, 50)
  )
