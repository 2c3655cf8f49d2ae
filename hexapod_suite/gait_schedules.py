"""Gait schedules: which gait an episode's oscillators walk from which
control step on, parsed from the (time s, gait name) pairs a task takes."""

import numbers
from typing import Sequence

import numpy as np

from hexapod_suite import cpg

# (control step, gait) pairs, the first at step 0, the steps increasing.
Schedule = tuple[tuple[int, cpg.Gait], ...]

_ERR_PAIRS = (
    'gait_schedule must be (time in s, gait name) pairs; got ' '{entry!r}.'
)
_ERR_TIME = 'gait_schedule time {time!r} s must be finite and not below zero.'
_ERR_ORDER = (
    'gait_schedule is not sorted in time: {later} s comes after ' '{earlier} s.'
)
_ERR_SAME_STEP = (
    'gait_schedule times {earlier} s and {later} s fall in the '
    'same control step of {dt} s.'
)


def parse(
    start: str, gait_schedule: Sequence[tuple[float, str]], dt: float
) -> Schedule:
  """The schedule of an episode that starts in gait `start` and switches to
  each (time s, gait name) of `gait_schedule` at its control step (one at
  time 0 replaces `start`). ValueError names what is wrong with bad input."""
  entries = [(0, cpg.gait(start))]
  previous = None
  for entry in gait_schedule:
    if (
        isinstance(entry, (str, bytes))
        or not hasattr(entry, '__len__')
        or len(entry) != 2
        or not isinstance(entry[1], str)
        or not isinstance(entry[0], numbers.Real)
        or isinstance(entry[0], bool)
    ):
      raise ValueError(_ERR_PAIRS.format(entry=entry))
    time, name = float(entry[0]), entry[1]
    if not np.isfinite(time) or time < 0:
      raise ValueError(_ERR_TIME.format(time=entry[0]))
    if previous is not None and time < previous:
      raise ValueError(_ERR_ORDER.format(later=time, earlier=previous))
    step = int(round(time / dt))
    if previous is not None and step == entries[-1][0]:
      raise ValueError(
          _ERR_SAME_STEP.format(earlier=previous, later=time, dt=dt)
      )
    gait_ = cpg.gait(name)
    if step == 0:
      entries = [(0, gait_)]
    else:
      entries.append((step, gait_))
    previous = time
  return tuple(entries)


def as_schedule(schedule_or_gait: Schedule | cpg.Gait) -> Schedule:
  """A schedule as it is; a gait as the schedule that walks it from step 0."""
  if isinstance(schedule_or_gait, cpg.Gait):
    return ((0, schedule_or_gait),)
  return tuple(schedule_or_gait)


def gait_at(schedule_: Schedule, step: int) -> cpg.Gait:
  """The gait the schedule walks (or moves to) at control step `step`."""
  return [g for start, g in schedule_ if start <= step][-1]
