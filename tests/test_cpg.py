"""The Hopf oscillator network on its own (pure numpy)."""

import numpy as np
import pytest

from hexapod_suite import cpg

_PARAMS = cpg.HopfParameters()
_CONTROL_STEP = 0.01


def _ring(gait):
  return cpg.ring_coupling(cpg.coupling_phase_differences(gait.phases))


def _run(gait, x, y, seconds):
  ring = _ring(gait)
  ys = []
  for _ in range(int(round(seconds / _CONTROL_STEP))):
    x, y = cpg.step(x, y, gait.duty_factor, ring, _PARAMS, _CONTROL_STEP)
    ys.append(y)
  return x, y, np.array(ys)


def _swing_onsets(ys):
  """Times (s) at which each oscillator's y falls through zero."""
  onsets = []
  for leg in range(cpg.NUM_LEGS):
    y = ys[:, leg]
    index = np.flatnonzero((y[:-1] > 0) & (y[1:] <= 0))
    onsets.append(
        (index + y[index] / (y[index] - y[index + 1]) + 1) * _CONTROL_STEP
    )
  return onsets


@pytest.mark.parametrize('name', sorted(cpg.GAITS))
def test_phase_lags_converge_to_the_gait_from_a_random_start(name):
  gait = cpg.GAITS[name]
  rng = np.random.default_rng(0)
  _, _, ys = _run(gait, rng.normal(size=6), rng.normal(size=6), 300.0)
  onsets = _swing_onsets(ys[-1000:])  # The last 10 s.
  errors = _lag_errors_degrees(gait, onsets, onsets[0][1])
  assert np.abs(errors).max() < 5.0, errors


def _lag_errors_degrees(gait, onsets, reference):
  """How far each leg's first swing after `reference` (s) is off the table."""
  period = np.mean(np.diff(onsets[0]))
  wanted = np.asarray(gait.swing_onsets) - gait.swing_onsets[0]
  errors = []
  for leg in range(cpg.NUM_LEGS):
    lag = (onsets[leg][onsets[leg] >= reference][0] - reference) / period
    errors.append(((lag - wanted[leg] + 0.5) % 1.0 - 0.5) * 360)
  return np.array(errors)


@pytest.mark.parametrize('name', sorted(cpg.GAITS))
def test_the_rhythm_starts_on_its_table_and_stays_there(name):
  gait = cpg.GAITS[name]
  _, _, ys = _run(gait, *cpg.initial_state(gait, _PARAMS), 60.0)
  onsets = _swing_onsets(ys)
  for reference in (onsets[0][0], onsets[0][len(onsets[0]) // 2]):
    errors = _lag_errors_degrees(gait, onsets, reference)
    # The coupling's pull on the unevenly turning wave oscillators: ~5 deg.
    assert np.abs(errors).max() < 6.0, errors


@pytest.mark.parametrize('name', sorted(cpg.GAITS))
def test_each_oscillator_spends_the_duty_factor_in_stance(name):
  gait = cpg.GAITS[name]
  x, y = cpg.initial_state(gait, _PARAMS)
  _, _, ys = _run(gait, x, y, 30.0)
  assert np.mean(ys > 0) == pytest.approx(gait.duty_factor, abs=0.01)


def test_swing_lasts_pi_over_omega_sw_for_every_gait():
  for gait in cpg.GAITS.values():
    x, y = cpg.initial_state(gait, _PARAMS)
    _, _, ys = _run(gait, x, y, 20.0)
    onsets = _swing_onsets(ys)[0]
    period = np.mean(np.diff(onsets))
    swing = np.pi / _PARAMS.swing_frequency
    assert period == pytest.approx(swing / (1 - gait.duty_factor), rel=0.02)


def test_frequency_switches_between_stance_and_swing():
  omega_sw = 2.0
  omega = cpg.oscillator_frequency(
      np.array([1.0, -1.0, 0.0, 1e6, -1e6]), 2 / 3, omega_sw, 100.0
  )
  np.testing.assert_allclose(omega, [1.0, 2.0, 1.5, 1.0, 2.0], rtol=1e-12)


@pytest.mark.parametrize('radius', [1e-9, 1e-3, 0.5, 3.0, 1e6])
def test_any_nonzero_start_converges_to_the_limit_cycle(radius):
  gait = cpg.GAITS['wave']
  x = radius * np.cos(np.arange(6.0))
  y = radius * np.sin(np.arange(6.0))
  ring = _ring(gait)
  amplitude_max = 0.0
  for _ in range(3000):
    x, y = cpg.step(x, y, gait.duty_factor, ring, _PARAMS, _CONTROL_STEP)
    amplitude_max = max(amplitude_max, np.hypot(x, y).max())
  assert np.all(np.isfinite(x)) and np.all(np.isfinite(y))
  np.testing.assert_allclose(np.hypot(x, y), np.sqrt(_PARAMS.mu), atol=0.02)
  assert amplitude_max <= max(radius, 1.0) * 1.05


def test_the_integrator_follows_equation_3():
  """Against a fine classical Runge-Kutta solution of the same field."""
  gait = cpg.GAITS['tetrapod']
  ring = _ring(gait)
  rng = np.random.default_rng(1)
  x0, y0 = 0.8 * rng.normal(size=6), 0.8 * rng.normal(size=6)

  def field(state):
    dx, dy = cpg.hopf_vector_field(
        state[0], state[1], gait.duty_factor, ring, _PARAMS
    )
    return np.stack([dx, dy])

  state, h = np.stack([x0, y0]), 1e-4
  for _ in range(int(2.0 / h)):
    k1 = field(state)
    k2 = field(state + h / 2 * k1)
    k3 = field(state + h / 2 * k2)
    k4 = field(state + h * k3)
    state = state + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
  x, y = x0, y0
  for _ in range(200):
    x, y = cpg.step(x, y, gait.duty_factor, ring, _PARAMS, _CONTROL_STEP)
  np.testing.assert_allclose(np.stack([x, y]), state, atol=0.03)


def test_a_batch_steps_like_its_members():
  gait = cpg.GAITS['tripod']
  ring = _ring(gait)
  rng = np.random.default_rng(2)
  x, y = rng.normal(size=(4, 6)), rng.normal(size=(4, 6))
  bx, by = cpg.step(x, y, gait.duty_factor, ring, _PARAMS, _CONTROL_STEP)
  for i in range(4):
    sx, sy = cpg.step(
        x[i], y[i], gait.duty_factor, ring, _PARAMS, _CONTROL_STEP
    )
    np.testing.assert_allclose(bx[i], sx, atol=1e-15)
    np.testing.assert_allclose(by[i], sy, atol=1e-15)


def test_the_ring_is_closed():
  cos, sin = cpg.ring_coupling(
      cpg.coupling_phase_differences(cpg.GAITS['wave'].phases)
  )
  coupled = (cos != 0) | (sin != 0)
  assert coupled.sum(axis=1).tolist() == [2] * 6
  assert coupled[0, 5] and coupled[5, 0]
  assert not np.any(np.diag(coupled))


def test_tripod_tetrapod_and_wave_tables():
  assert cpg.GAITS['tripod'].duty_factor == 1 / 2
  assert cpg.GAITS['tetrapod'].duty_factor == 2 / 3
  assert cpg.GAITS['wave'].duty_factor == 5 / 6
  for gait in cpg.GAITS.values():
    # Every leg swings alone or with legs that are not its ring neighbours.
    onsets = np.asarray(gait.swing_onsets)
    for leg in range(6):
      assert onsets[leg] != onsets[(leg + 1) % 6]


def test_unknown_gait_is_refused():
  with pytest.raises(ValueError, match="valid gaits: \\['tetrapod', 'tripod'"):
    cpg.gait('gallop')
