"""Gait changes measured in the simulator (small versions of
`agents.gait_report`)."""

import numpy as np
import pytest

from agents.measuring import gait_changes
from agents.measuring import gait_selector

# Real processes, training runs or long episodes: not in `-m "not slow"`.
pytestmark = pytest.mark.slow


def test_the_switching_schedule_passes_every_ordered_pair():
  schedule = gait_changes.switching_schedule(50.0)
  assert [t for t, _ in schedule] == [5.0 * k for k in range(1, 10)]
  names = [gait_changes.ORDER[0]] + [name for _, name in schedule]
  pairs = set(zip(names[:-1], names[1:]))
  assert len(pairs) == 6


def test_switching_episodes_walk_on_and_settle_to_each_duty_factor():
  trajectories, segments = gait_changes.measure(
      'flat_walk', [3, 4], 31.0, nthread=1
  )
  summary = gait_changes.summarise(trajectories, segments)
  assert summary['ended_early'] == 0
  assert len(segments) == 2 * 6
  # A segment may hold no whole settled cycle of the wave (nan).
  errors = [row['duty_factor_error_max'] for row in summary['pairs']]
  assert sum(np.isfinite(errors)) >= 4
  assert np.nanmax(errors) < 0.08, summary['pairs']
  settled = [s.settling_s for s in segments if s.settling_s is not None]
  assert settled and max(settled) < 5.0
  assert all(np.isfinite(s.lost_m) for s in segments)


def test_the_selector_changes_the_engines_gait():
  config = gait_selector.SelectorConfig(
      trouble_tilt=1e-4, calm_tilt=1e-5, dwell_s=0.2
  )
  rows = gait_changes.compare_selector(
      'flat_walk', {}, [None], [5], 300, nthread=1, config=config
  )
  by_controller = {row['controller']: row for row in rows}
  assert set(by_controller) == {
      'cpg_tripod',
      'cpg_tetrapod',
      'cpg_wave',
      'selector',
  }
  # Any tilt is trouble here: tripod, then tetrapod, then wave.
  assert by_controller['selector']['gait_changes'] == 2
  assert by_controller['selector']['d_y'] != by_controller['cpg_tripod']['d_y']
