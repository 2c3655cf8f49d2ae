"""Figures of a walk, computed from simulator state, not from reward terms.

Trajectories are arrays over control steps: positions (T, 3) of the torso in
the world, attitudes (T, 3), foot contacts (T, 6).
"""

import numpy as np

GRAVITY = 9.81  # m/s^2, MuJoCo's default, which the MJCF keeps.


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
  """Fraction of leg-steps with the foot on the ground (nan for none)."""
  return float(np.mean(contacts)) if np.size(contacts) else float('nan')


def stance_runs(contacts: np.ndarray) -> list[list[tuple[int, int]]]:
  """Per leg (column of `contacts`, (T, legs)), its stances: the (first row,
  rows) of each run of contact."""
  runs = []
  for column in np.asarray(contacts, bool).T:
    edges = np.diff(np.concatenate([[0], column.astype(int), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    runs.append([(int(a), int(b - a)) for a, b in zip(starts, ends)])
  return runs


def horizontal_displacement(positions: np.ndarray) -> float:
  """Straight-line distance in the ground plane from the first position, m."""
  return float(np.linalg.norm(positions[-1, :2] - positions[0, :2]))


def energy(power: np.ndarray, control_timestep: float) -> float:
  """Mechanical work of the joints over the steps, J."""
  return float(np.sum(power) * control_timestep)


def cost_of_transport(work: float, mass: float, distance: float) -> float:
  """Work per metre per unit weight, E / (m g d); inf where d is not > 0."""
  if not distance > 0:
    return float('inf')
  return work / (mass * GRAVITY * distance)
