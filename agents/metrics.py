"""Figures of a walk, computed from simulator state, not from reward terms.

Trajectories are arrays over control steps: positions (T, 3) of the torso in
the world, attitudes (T, 3), foot contacts (T, 6).
"""

import numpy as np


def forward_distance(positions: np.ndarray) -> float:
  """d_y: displacement along world +y from the first position, m."""
  return float(positions[-1, 1] - positions[0, 1])


def lateral_offset(positions: np.ndarray) -> float:
  """d_x: displacement along world x from the first position, m."""
  return float(positions[-1, 0] - positions[0, 0])


def mean_absolute(angles: np.ndarray) -> np.ndarray:
  """Mean |angle| over the steps, per axis (3,), rad."""
  return np.mean(np.abs(angles), axis=0)


def duty_factor(contacts: np.ndarray) -> float:
  """Fraction of leg-steps with the foot on the ground."""
  return float(np.mean(contacts))
