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
    onsets.append((index + y[index] / (y[index] - y[index + 1]) + 1)
                  * _CONTROL_STEP)
  return onsets


@pytest.mark.parametrize('name', sorted(cpg.GAITS))
def test_phase_lags_converge_to_the_gait_from_a_random_start(name):
  gait = cpg.GAITS[name]
  rng = np.random.default_rng(0)
  _, _, ys = _run(gait, rng.normal(size=6), rng.normal(size=6), 300.0)
  onsets = _swing_onsets(ys[-1000:])  # The last 10 s.
  period = np.mean(np.diff(onsets[0]))
  reference = onsets[0][1]
  wanted = np.asarray(gait.swing_onsets) - gait.swing_onsets[0]
  for leg in range(cpg.NUM_LEGS):
    lag = (onsets[leg][onsets[leg] >= reference][0] - reference) / period
    error = (lag - wanted[leg] + 0.5) % 1.0 - 0.5
    assert abs(error) * 360 < 5.0, (leg, error * 360)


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
  omega = cpg.oscillator_frequency(np.array([1.0, -1.0, 0.0, 1e6, -1e6]),
                                   2 / 3, omega_sw, 100.0)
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
    dx, dy = cpg.hopf_vector_field(state[0], state[1], gait.duty_factor, ring,
                                   _PARAMS)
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
    sx, sy = cpg.step(x[i], y[i], gait.duty_factor, ring, _PARAMS,
                      _CONTROL_STEP)
    np.testing.assert_allclose(bx[i], sx, atol=1e-15)
    np.testing.assert_allclose(by[i], sy, atol=1e-15)


def test_the_ring_is_closed():
  cos, sin = cpg.ring_coupling(
      cpg.coupling_phase_differences(cpg.GAITS['wave'].phases))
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


def test_the_rhythm_is_the_network_stepped_step_after_step():
  gait = cpg.gait('tetrapod')
  params = cpg.HopfParameters()
  ring = cpg.ring_coupling(cpg.coupling_phase_differences(gait.phases))
  rhythm = cpg.Rhythm(gait, params, 0.01)
  x, y = cpg.initial_state(gait, params)
  # Past the first chunk, and read back after it has grown.
  for step in range(700):
    row_x, row_y = rhythm.state(step)
    np.testing.assert_array_equal(row_x, x)
    np.testing.assert_array_equal(row_y, y)
    x, y = cpg.step(x, y, gait.duty_factor, ring, params, 0.01)
  xs, ys = rhythm.states(300)
  assert xs.shape == ys.shape == (301, 6)
  np.testing.assert_array_equal(xs[-1], rhythm.state(300)[0])
  assert not xs.flags.writeable
  assert cpg.rhythm(gait, params, 0.01) is cpg.rhythm(gait, params, 0.01)


def test_a_later_process_reads_the_rhythm_from_the_disk_cache(tmp_path,
                                                              monkeypatch):
  monkeypatch.setenv(cpg.CACHE_VARIABLE, str(tmp_path))
  gait, params = cpg.gait('wave'), cpg.HopfParameters()
  computed = cpg.Rhythm(gait, params, 0.01).states(300)
  [cached] = list(tmp_path.iterdir())
  # A new table (another process) reads the rows instead of integrating.
  monkeypatch.setattr(cpg, 'step', None)
  read = cpg.Rhythm(gait, params, 0.01).states(300)
  for a, b in zip(computed, read):
    np.testing.assert_array_equal(a, b)
  assert not read[0].flags.writeable
  # Another gait or dt is another table; a damaged file is computed again.
  monkeypatch.undo()
  monkeypatch.setenv(cpg.CACHE_VARIABLE, str(tmp_path))
  cpg.Rhythm(gait, params, 0.02).states(10)
  assert len(list(tmp_path.iterdir())) == 2
  cached.write_bytes(b'not a table')
  again = cpg.Rhythm(gait, params, 0.01).states(300)
  np.testing.assert_array_equal(again[0], computed[0])
  assert np.load(cached).shape[1:] == (2, 6)
