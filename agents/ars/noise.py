"""A shared table of Gaussian noise: workers exchange indices, not vectors.

Every process builds the same table from the same seed, so a perturbation
direction is fully described by its offset into the table (Mania et al.).
"""

import numpy as np

DEFAULT_SIZE = 2_500_000  # float32 samples (10 MB): thousands of directions.


class NoiseTable:
  """Deterministic standard normal samples, sliced by offset."""

  def __init__(self, seed: int, size: int = DEFAULT_SIZE):
    self._noise = np.random.default_rng(seed).standard_normal(
        size, dtype=np.float32
    )

  @property
  def size(self) -> int:
    return self._noise.size

  def get(self, offset: int, dim: int) -> np.ndarray:
    """The direction of `dim` samples starting at `offset`, float64."""
    return self._noise[offset : offset + dim].astype(np.float64)
