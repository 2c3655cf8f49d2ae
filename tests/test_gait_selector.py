"""The sense-driven gait selector: slower on a tilt, faster after calm."""

import numpy as np
import pytest

from agents.measuring import gait_selector

_DT = 0.01


def _tilts(selector, ids, tilt, steps):
  changes = []
  for _ in range(steps):
    attitude = np.zeros((len(ids), 3))
    attitude[:, 0] = tilt
    changes.extend(selector.update(np.asarray(ids), attitude))
  return changes


def test_trouble_slows_and_calm_speeds_up_one_gait_at_a_time():
  config = gait_selector.SelectorConfig(calm_s=1.0, dwell_s=0.5)
  selector = gait_selector.GaitSelector(2, _DT, config)
  changes = _tilts(selector, [0], 0.2, 1)  # Trouble at once: no dwell yet.
  assert [(name, list(ids)) for name, ids in changes] == [('tetrapod', [0])]
  assert _tilts(selector, [0], 0.2, 49) == []  # Within the dwell.
  assert [name for name, _ in _tilts(selector, [0], 0.2, 1)] == ['wave']
  assert _tilts(selector, [0], 0.2, 200) == []  # No gait slower than wave.
  assert selector.gait_names(np.array([0, 1])) == ['wave', 'tripod']
  # Calm for calm_s: one gait faster each time.
  assert [name for name, _ in _tilts(selector, [0], 0.0, 100)] == ['tetrapod']
  assert [name for name, _ in _tilts(selector, [0], 0.0, 100)] == ['tripod']
  # A tilt between calm and trouble neither slows nor counts as calm.
  assert _tilts(selector, [0], 0.08, 300) == []
  assert selector.changes.tolist() == [4, 0]
  selector.reset([0])
  assert selector.gait_names(np.array([0])) == ['tripod']


def test_a_config_is_checked():
  with pytest.raises(ValueError, match="Unknown gait 'trot'"):
    gait_selector.SelectorConfig(gaits=('tripod', 'trot'))
  with pytest.raises(ValueError, match='calm_tilt < trouble_tilt'):
    gait_selector.SelectorConfig(calm_tilt=0.2, trouble_tilt=0.1)
