"""The ARS update and iteration plan, on problems with known answers."""

import numpy as np
import pytest
from scipy import linalg

from agents.ars import update


def test_update_matches_a_hand_computed_example():
  weights = np.array([1.0, -1.0])
  directions = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
  plus = np.array([3.0, 1.0, 0.0])
  minus = np.array([1.0, 4.0, 0.5])
  # max(r+, r-) = 3, 4, 0.5: the top two are directions 1 and 0.
  # sigma_R = std([1, 3, 4, 1]) = sqrt(1.6875); the step is
  # 0.1 / (2 sigma) * ((3 - 1) * [1, 0] + (1 - 4) * [0, 1]).
  sigma = np.sqrt(1.6875)
  expected = weights + 0.1 / (2 * sigma) * np.array([2.0, -3.0])
  np.testing.assert_allclose(
      update.ars_update(
          weights, directions, plus, minus, top_directions=2, step_size=0.1
      ),
      expected,
      rtol=1e-12,
  )


def test_best_directions_rank_by_the_better_sign_and_keep_ties_in_order():
  plus = np.array([3.0, 1.0, 0.0, 4.0])
  minus = np.array([1.0, 4.0, 0.5, 2.0])
  np.testing.assert_array_equal(
      update.best_directions(plus, minus, 3), [1, 3, 0]
  )


def test_update_without_signal_keeps_the_weights():
  weights = np.ones(3)
  same = np.full(2, 5.0)
  np.testing.assert_array_equal(
      update.ars_update(weights, np.ones((2, 3)), same, same, 2, 0.1), weights
  )


def test_each_ground_ranks_and_scales_its_own_directions():
  weights = np.zeros(2)
  directions = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0], [1.0, -1.0]])
  # Ground 1's returns run far below ground 0's: pooled, its directions
  # would never be among the best two.
  plus = np.array([300.0, 10.0, 310.0, 14.0])
  minus = np.array([290.0, 4.0, 300.0, 12.0])
  grounds = np.array([0, 1, 0, 1])
  tops = update.ground_tops(plus, minus, 2, grounds)
  np.testing.assert_array_equal(np.concatenate(tops), [2, 3])
  sigma_0 = np.std([310.0, 300.0])
  sigma_1 = np.std([14.0, 12.0])
  expected = (
      0.1
      / 2
      * (
          10.0 / sigma_0 * np.array([1.0, 1.0])
          + 2.0 / sigma_1 * np.array([1.0, -1.0])
      )
  )
  np.testing.assert_allclose(
      update.ars_update(weights, directions, plus, minus, 2, 0.1, grounds),
      expected,
      rtol=1e-12,
  )
  np.testing.assert_array_equal(
      np.concatenate(update.ground_tops(plus, minus, 2)), [2, 0]
  )
  with pytest.raises(ValueError, match='cannot be shared'):
    update.ground_tops(plus, minus, 1, grounds)


def test_one_ground_is_the_update_without_grounds_to_the_bit():
  rng = np.random.default_rng(0)
  weights, directions = rng.normal(size=(7, 5)), rng.normal(size=(8, 7, 5))
  plus, minus = rng.normal(size=8), rng.normal(size=8)
  np.testing.assert_array_equal(
      update.ars_update(weights, directions, plus, minus, 4, 0.015),
      update.ars_update(
          weights, directions, plus, minus, 4, 0.015, np.zeros(8, int)
      ),
  )


def _lqr_costs(gains, a, b, q, r, starts, horizon):
  """The mean cost over `starts` of each of `gains` (..., 1, 2), all rolled
  out at once."""
  x = np.broadcast_to(starts, gains.shape[:-2] + starts.shape)  # (..., n, 2)
  cost = 0.0
  for _ in range(horizon):
    u = x @ np.swapaxes(gains, -1, -2)
    cost = cost + np.einsum('...i,ij,...j->...', x, q, x).sum(-1)
    cost = cost + np.einsum('...i,ij,...j->...', u, r, u).sum(-1)
    x = x @ a.T + u @ b.T
  return cost / len(starts)


@pytest.mark.slow  # Hundreds of ARS iterations.
def test_ars_solves_a_linear_quadratic_regulator():
  # A discretised double integrator; the optimal static gain is the
  # discrete-time LQR gain K* = -(R + B'PB)^-1 B'PA from the Riccati equation.
  a = np.array([[1.0, 0.1], [0.0, 1.0]])
  b = np.array([[0.0], [0.1]])
  q, r = np.eye(2), np.array([[0.1]])
  p = linalg.solve_discrete_are(a, b, q, r)
  optimal = -np.linalg.solve(r + b.T @ p @ b, b.T @ p @ a)
  starts = np.array([[1.0, 0.0], [0.0, 1.0], [-1.0, 0.5]])
  horizon = 150
  best = _lqr_costs(optimal, a, b, q, r, starts, horizon)

  rng = np.random.default_rng(0)
  gain = np.zeros((1, 2))
  for _ in range(300):
    directions = rng.standard_normal((8, 1, 2))
    plus, minus = -_lqr_costs(
        gain + np.stack([0.05 * directions, -0.05 * directions]),
        a,
        b,
        q,
        r,
        starts,
        horizon,
    )
    gain = update.ars_update(
        gain, directions, plus, minus, top_directions=4, step_size=0.05
    )
  assert _lqr_costs(gain, a, b, q, r, starts, horizon) < 1.01 * best
  np.testing.assert_allclose(gain, optimal, rtol=0.1)


def test_iteration_plan_depends_only_on_seed_and_iteration():
  a = update.iteration_plan(3, 5, 8, 100, 10_000)
  b = update.iteration_plan(3, 5, 8, 100, 10_000)
  c = update.iteration_plan(3, 6, 8, 100, 10_000)
  for x, y in zip(a, b):
    np.testing.assert_array_equal(x, y)
  assert not np.array_equal(a[0], c[0])
  assert np.all(a[0] <= 10_000 - 100)
  low, high = update.TRAINING_SEEDS
  assert np.all((a[1] >= low) & (a[1] < high))


@pytest.mark.parametrize(
    'kwargs, message',
    [
        ({'num_directions': 0}, 'num_directions'),
        ({'num_directions': 4, 'top_directions': 5}, 'top_directions'),
        ({'step_size': 0.0}, 'step_size'),
    ],
)
def test_bad_hyperparameters_are_refused(kwargs, message):
  with pytest.raises(ValueError, match=message):
    update.ARSConfig(**kwargs)
