"""Walk metrics of known paths."""

import numpy as np
import pytest

from agents.measuring import metrics


def test_metrics_of_a_known_path():
  steps = np.arange(101)[:, None]
  # 2 m forward, 0.3 m to the right, rising 1 cm: a straight line.
  positions = np.hstack([0.003 * steps, 0.02 * steps, 0.1 + 1e-4 * steps])
  assert metrics.forward_distance(positions) == pytest.approx(2.0)
  assert metrics.lateral_offset(positions) == pytest.approx(0.3)
  assert metrics.horizontal_displacement(positions) == pytest.approx(
      np.hypot(2.0, 0.3)
  )
  time = np.arange(100) * 0.01
  attitudes = np.stack(
      [0.02 * np.sin(2 * np.pi * time), np.full(100, -0.01), np.zeros(100)],
      axis=1,
  )
  roll, pitch, heading = metrics.mean_absolute(attitudes)
  # Mean |sin| over whole periods is 2/pi.
  assert roll == pytest.approx(0.02 * 2 / np.pi, rel=1e-2)
  assert pitch == pytest.approx(0.01)
  assert heading == 0


def test_energy_and_cost_of_transport():
  work = metrics.energy(np.full(500, 6.0), 0.01)  # 6 W for 5 s.
  assert work == pytest.approx(30.0)
  assert metrics.cost_of_transport(work, mass=2.0, distance=1.5) == (
      pytest.approx(30.0 / (2.0 * 9.81 * 1.5))
  )
  assert metrics.cost_of_transport(work, mass=2.0, distance=0.0) == np.inf


def test_stance_runs_are_the_runs_of_contact():
  contacts = np.array([[1, 0], [1, 0], [0, 1], [1, 1], [1, 0]], bool)
  assert metrics.stance_runs(contacts) == [[(0, 2), (3, 2)], [(2, 2)]]
