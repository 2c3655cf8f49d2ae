"""Scalar series of a run, buffered and written to a Rerun .rrd file.

Every Rerun log of the project goes through here. Rows are buffered per
series and sent as columns (`rr.send_columns`, one call per series): with
Rerun 0.41 logging each value on its own costs about 3x the run time, columns
about 1.05x. Each log owns its `rr.RecordingStream`, never the global one, so
several logs can be written from one process.
"""

import numbers
import re
from typing import Mapping

import numpy as np
import rerun as rr

# An entity path: '/'-separated names of ASCII letters, digits, '_', '-', '.'.
# Rerun escapes or rewrites anything else ('a b' is stored as 'a\ b', 'a//b' as
# 'a/b'), so a wider set would not read back under the name it was logged as.
_ENTITY_PATH = re.compile(r'[A-Za-z0-9_.\-]+(/[A-Za-z0-9_.\-]+)*')
_SCALARS_COLUMN = 'Scalars:scalars'  # Component column of `rr.Scalars`.

_BAD_PATH = ('Entity path {!r} must be non-empty names of letters, digits, '
             "'_', '-' or '.', separated by single '/'.")
_BAD_VALUE = 'Value {!r} of {!r} is not a real number (NaN is allowed).'
_BAD_STEP = 'Step {!r} is not an integer.'
_CLOSED = 'RunLog for {!r} is closed.'


def _is_real(value) -> bool:
  return isinstance(value, numbers.Real) and not isinstance(value, bool)


class RunLog:
  """Buffers scalar rows and writes them to one .rrd file as columns.

  `flush()` bounds what a crash can lose to the rows logged since the last
  flush; `close()` (or leaving a `with` block) finishes the file.
  """

  def __init__(self, application_id: str, path: str,
               timeline: str = 'iteration'):
    self._path = path
    self._timeline = timeline
    self._series: dict[str, tuple[list[int], list[float]]] = {}
    self._recording = rr.RecordingStream(application_id)
    self._recording.save(path)
    self._closed = False

  def log_scalars(self, step: int, values: Mapping[str, float]) -> None:
    """Buffers one row; `values` maps an entity path to its value at `step`.

    The whole row is checked before any of it is buffered, so a bad value
    leaves the log as it was.
    """
    if self._closed:
      raise RuntimeError(_CLOSED.format(self._path))
    if not isinstance(step, numbers.Integral) or isinstance(step, bool):
      raise ValueError(_BAD_STEP.format(step))
    for entity_path, value in values.items():
      if (not isinstance(entity_path, str)
          or not _ENTITY_PATH.fullmatch(entity_path)):
        raise ValueError(_BAD_PATH.format(entity_path))
      if not _is_real(value):
        raise ValueError(_BAD_VALUE.format(value, entity_path))
    for entity_path, value in values.items():
      steps, series_values = self._series.setdefault(entity_path, ([], []))
      steps.append(int(step))
      series_values.append(float(value))

  def flush(self) -> None:
    """Sends the buffered rows as one column per series; waits for the file."""
    if self._closed or not self._series:
      return
    for entity_path, (steps, values) in self._series.items():
      self._recording.send_columns(
          entity_path,
          indexes=[rr.TimeColumn(self._timeline,
                                 sequence=np.asarray(steps, np.int64))],
          columns=rr.Scalars.columns(
              scalars=np.asarray(values, np.float64)))
    self._series = {}
    self._recording.flush()  # Blocks until the chunks reach the file.

  def close(self) -> None:
    """Flushes, then writes the file's footer; closing twice is harmless."""
    if self._closed:
      return
    self.flush()
    # A file sink is finished (footer written, file closed) on disconnect.
    self._recording.disconnect()
    self._closed = True

  def __enter__(self) -> 'RunLog':
    return self

  def __exit__(self, *exc_info) -> None:
    del exc_info  # Unused: what was logged before an error is kept.
    self.close()


def read_scalars(path: str, timeline: str = 'iteration'
                 ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
  """Every scalar series of an .rrd file, as (steps (N,), values (N,)).

  Keyed by entity path without Rerun's leading '/', as it was logged; points
  are ordered by step (stable, so equal steps keep their logged order).
  """
  parts: dict[str, tuple[list[np.ndarray], list[np.ndarray]]] = {}
  for chunk in rr.chunk.RrdReader(path).stream():
    if chunk.is_static or timeline not in chunk.timeline_names:
      continue
    batch = chunk.to_record_batch()
    if _SCALARS_COLUMN not in batch.schema.names:
      continue
    values = batch.column(_SCALARS_COLUMN).flatten().to_numpy(
        zero_copy_only=False)
    if len(values) != batch.num_rows:
      raise ValueError(f'{chunk.entity_path}: not one scalar per row.')
    steps = batch.column(timeline).to_numpy(zero_copy_only=False)
    all_steps, all_values = parts.setdefault(chunk.entity_path.lstrip('/'),
                                             ([], []))
    all_steps.append(steps.astype(np.int64))
    all_values.append(values.astype(np.float64))
  series = {}
  for entity_path, (steps, values) in parts.items():
    steps, values = np.concatenate(steps), np.concatenate(values)
    order = np.argsort(steps, kind='stable')
    series[entity_path] = (steps[order], values[order])
  return series
