"""How far a rhythm's oscillators are from a gait's table: the lags of the
legs' swing onsets, and how long a transition takes to settle on them."""

from typing import Optional

import numpy as np

from hexapod_suite import cpg
from hexapod_suite import rhythm


def lag_errors(
    y: np.ndarray,
    gait_: cpg.Gait,
    params: cpg.HopfParameters,
    dt: float,
    start: int = 0,
) -> list[tuple[int, float]]:
  """(row, deg) at each swing onset of leg 0 from row `start` of a rhythm's
  y rows: the largest error of the legs' next swing onsets against the
  gait's table, in degrees of its cycle."""
  swing = y < 0
  onsets = [
      np.flatnonzero(swing[1:, leg] & ~swing[:-1, leg]) + 1
      for leg in range(cpg.NUM_LEGS)
  ]
  period = rhythm.cycle_period(gait_, params) / dt
  wanted = np.asarray(gait_.swing_onsets) - gait_.swing_onsets[0]
  errors = []
  for reference in onsets[0][onsets[0] >= start]:
    later = [o[o >= reference] for o in onsets]
    if not all(len(o) for o in later):
      break
    lags = np.array([o[0] - reference for o in later]) / period
    errors.append(
        (
            int(reference),
            float(np.abs((lags - wanted + 0.5) % 1.0 - 0.5).max() * 360),
        )
    )
  return errors


def settling_time(
    y: np.ndarray,
    gait_: cpg.Gait,
    params: cpg.HopfParameters,
    dt: float,
    start: int,
    end: int,
    tolerance_degrees: float = 10.0,
) -> Optional[float]:
  """s from row `start` after which every cycle whose swings all begin
  before row `end` is within `tolerance_degrees` of the gait
  (`lag_errors`); None if the last one is not, or there is none."""
  errors = lag_errors(y[:end], gait_, params, dt, start)
  if not errors or errors[-1][1] >= tolerance_degrees:
    return None
  late = [row for row, e in errors if e >= tolerance_degrees]
  return (max(late) - start) * dt if late else 0.0
