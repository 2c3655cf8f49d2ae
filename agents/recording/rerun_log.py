"""Series of a run or an episode, written to a Rerun .rrd file or viewer.

Every Rerun log of the project goes through here: training curves, the
evaluation's series, recorded episodes. Rows are buffered per series, or
whole series handed over, and sent as columns (`rr.send_columns`, one call
per series): with Rerun 0.41 logging each value on its own costs about 3x
the run time, columns about 1.05x. Each log owns its `rr.RecordingStream`,
never the global one, so several logs can be written from one process.
"""

import numbers
import re
from typing import Mapping, Optional

import numpy as np
import rerun as rr

from agents.backends import signals
from hexapod_suite import atomic_files

# An entity path: '/'-separated names of ASCII letters, digits, '_', '-', '.'.
# Rerun escapes or rewrites anything else ('a b' is stored as 'a\ b', 'a//b' as
# 'a/b'), so a wider set would not read back under the name it was logged as.
_ENTITY_PATH = re.compile(r'[A-Za-z0-9_.\-]+(/[A-Za-z0-9_.\-]+)*')
_SCALARS_COLUMN = 'Scalars:scalars'  # Component column of `rr.Scalars`.

_BAD_PATH = (
    'Entity path {!r} must be non-empty names of letters, digits, '
    "'_', '-' or '.', separated by single '/'."
)
_BAD_VALUE = 'Value {!r} of {!r} is not a real number (NaN is allowed).'
_BAD_STEP = 'Step {!r} is not an integer.'
_CLOSED = 'RunLog for {!r} is closed.'


def _is_real(value) -> bool:
  return isinstance(value, numbers.Real) and not isinstance(value, bool)


class RunLog:
  """Buffers scalar rows and writes them to one .rrd file as columns.

  The file is written on `close()` (or on leaving a `with` block), whole.
  Rerun's own file writer is not used: once one of its writes fails (a full
  disk, a size limit) its flush and disconnect can block for ever (0.41),
  so the recording is kept in memory and written here, where a failure is
  a WriteFailed naming the file. With `spawn=True` the log streams to a new
  Rerun viewer instead.
  """

  def __init__(
      self,
      application_id: str,
      path: Optional[str],
      timeline: str = 'iteration',
      spawn: bool = False,
      blueprint=None,
  ):
    """`blueprint` (`rerun.blueprint.Blueprint`): the layout the viewer
    opens the file (or the spawned viewer) on."""
    self._path = path
    self._timeline = timeline
    # (timeline, entity path) -> (steps, values).
    self._series: dict[tuple[str, str], tuple[list[int], list[float]]] = {}
    self._recording = rr.RecordingStream(application_id)
    self._memory = None
    if spawn:
      self._recording.spawn(default_blueprint=blueprint)
    else:
      self._memory = self._recording.memory_recording()
      if blueprint is not None:  # As `save(path, default_blueprint=)`.
        rr.send_blueprint(
            blueprint,
            make_active=False,
            make_default=True,
            recording=self._recording,
        )
    self._closed = False

  def log_scalars(
      self,
      step: int,
      values: Mapping[str, float],
      timeline: Optional[str] = None,
  ) -> None:
    """Buffers one row; `values` maps an entity path to its value at `step`.

    `step` is on `timeline` (default the log's). The whole row is checked
    before any of it is buffered, so a bad value leaves the log as it was.
    """
    timeline = timeline or self._timeline
    if self._closed:
      raise RuntimeError(_CLOSED.format(self._path))
    if not isinstance(step, numbers.Integral) or isinstance(step, bool):
      raise ValueError(_BAD_STEP.format(step))
    for entity_path, value in values.items():
      self._check(entity_path)
      if not _is_real(value):
        raise ValueError(_BAD_VALUE.format(value, entity_path))
    for entity_path, value in values.items():
      steps, series_values = self._series.setdefault(
          (timeline, entity_path), ([], [])
      )
      steps.append(int(step))
      series_values.append(float(value))

  def flush(self) -> None:
    """Sends the buffered rows as one column per series; waits for the file."""
    if self._closed or not self._series:
      return
    for (timeline, entity_path), (steps, values) in self._series.items():
      self.send_columns(
          entity_path,
          steps,
          rr.Scalars.columns(scalars=np.asarray(values, np.float64)),
          timeline=timeline,
      )
    self._series = {}
    self._recording.flush()  # Blocks until the chunks reach the sink.

  def _check(self, entity_path: str) -> None:
    if self._closed:
      raise RuntimeError(_CLOSED.format(self._path))
    if not isinstance(entity_path, str) or not _ENTITY_PATH.fullmatch(
        entity_path
    ):
      raise ValueError(_BAD_PATH.format(entity_path))

  def send_scalar_columns(
      self,
      steps: np.ndarray,
      series: Mapping[str, np.ndarray],
      seconds: Optional[np.ndarray] = None,
  ) -> None:
    """Sends whole series at once: each maps an entity path to one value per
    step. Checked like `log_scalars`, but once per series, not per value."""
    for entity_path, values in series.items():
      values = np.asarray(values, dtype=np.float64)
      if values.shape != np.shape(steps):
        raise ValueError(
            f'{entity_path}: {values.shape[0]} values for '
            f'{len(steps)} steps.'
        )
      self.send_columns(
          entity_path, steps, rr.Scalars.columns(scalars=values), seconds
      )

  def send_columns(
      self,
      entity_path: str,
      steps: np.ndarray,
      columns,
      seconds: Optional[np.ndarray] = None,
      timeline: Optional[str] = None,
  ) -> None:
    """Sends an archetype's columns (`rr.Points3D.columns(...)`, ...) at
    `steps` of `timeline` (default the log's), and at `seconds` on 'time' if
    given."""
    self._check(entity_path)
    indexes = [
        rr.TimeColumn(
            timeline or self._timeline, sequence=np.asarray(steps, np.int64)
        )
    ]
    if seconds is not None:
      indexes.append(rr.TimeColumn('time', duration=np.asarray(seconds)))
    self._recording.send_columns(entity_path, indexes=indexes, columns=columns)

  def log_static(self, entity_path: str, archetype) -> None:
    """Logs what does not change (a mesh, a body's shape) once."""
    self._check(entity_path)
    self._recording.log(entity_path, archetype, static=True)

  def log_at(
      self, step: int, seconds: float, entity_path: str, archetype
  ) -> None:
    """Logs one value at once (a camera frame), at `step` and `seconds`."""
    self._check(entity_path)
    self._recording.set_time(self._timeline, sequence=step)
    self._recording.set_time('time', duration=seconds)
    self._recording.log(entity_path, archetype)

  def log_bar_chart(self, entity_path: str, values: np.ndarray) -> None:
    """Logs a static bar chart (a histogram's counts, say) right away."""
    self.log_static(entity_path, rr.BarChart(np.asarray(values, float)))

  def under(self, prefix: str) -> 'Under':
    """This log seen from `prefix` (several episodes in one file)."""
    return Under(self, prefix)

  def close(self) -> None:
    """Flushes, then writes the file; closing twice is harmless.

    A Ctrl-C is held until the file is written: the stream's finaliser
    (run here, not later) sweeps Rerun's orphaned recordings, long enough
    to catch one that Python would then print and drop, and the process
    would go on as if never stopped.
    """
    if self._closed:
      return
    self.flush()
    self._closed = True
    with signals.interrupts_deferred():
      data = self._memory.drain_as_bytes() if self._memory else None
      self._recording.disconnect()
      del self._recording, self._memory
      if data is not None:
        self._write(data)

  def _write(self, data: bytes) -> None:
    try:
      with open(self._path, 'wb') as f:
        f.write(data)
    except OSError as error:
      raise atomic_files.WriteFailed(
          error.errno, error.strerror, self._path
      ) from error

  def __enter__(self) -> 'RunLog':
    return self

  def __exit__(self, *exc_info) -> None:
    del exc_info  # Unused: what was logged before an error is kept.
    self.close()


class Under:
  """A view of a `RunLog` that logs every entity path at `prefix/<path>`.

  It writes into its log's file and is closed with it; `recorder.record`
  given `log.under('scene/cpg')` records a whole episode there.
  """

  def __init__(self, log: RunLog, prefix: str):
    log._check(prefix)  # noqa: SLF001  A view checks with its own log.
    self._log, self._prefix = log, prefix

  def _at(self, entity_path: str) -> str:
    return f'{self._prefix}/{entity_path}'

  def under(self, prefix: str) -> 'Under':
    return Under(self._log, self._at(prefix))

  def log_scalars(
      self,
      step: int,
      values: Mapping[str, float],
      timeline: Optional[str] = None,
  ) -> None:
    self._log.log_scalars(
        step,
        {self._at(path): value for path, value in values.items()},
        timeline,
    )

  def send_scalar_columns(self, steps, series, seconds=None) -> None:
    self._log.send_scalar_columns(
        steps,
        {self._at(path): values for path, values in series.items()},
        seconds,
    )

  def send_columns(
      self, entity_path, steps, columns, seconds=None, timeline=None
  ) -> None:
    self._log.send_columns(
        self._at(entity_path), steps, columns, seconds, timeline
    )

  def log_static(self, entity_path: str, archetype) -> None:
    self._log.log_static(self._at(entity_path), archetype)

  def log_at(
      self, step: int, seconds: float, entity_path: str, archetype
  ) -> None:
    self._log.log_at(step, seconds, self._at(entity_path), archetype)

  def log_bar_chart(self, entity_path: str, values: np.ndarray) -> None:
    self._log.log_bar_chart(self._at(entity_path), values)


def read_scalars(
    path: str, timeline: str = 'iteration'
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
    values = (
        batch.column(_SCALARS_COLUMN).flatten().to_numpy(zero_copy_only=False)
    )
    if len(values) != batch.num_rows:
      raise ValueError(f'{chunk.entity_path}: not one scalar per row.')
    steps = batch.column(timeline).to_numpy(zero_copy_only=False)
    all_steps, all_values = parts.setdefault(
        chunk.entity_path.lstrip('/'), ([], [])
    )
    all_steps.append(steps.astype(np.int64))
    all_values.append(values.astype(np.float64))
  series = {}
  for entity_path, (steps, values) in parts.items():
    steps, values = np.concatenate(steps), np.concatenate(values)
    order = np.argsort(steps, kind='stable')
    series[entity_path] = (steps[order], values[order])
  return series


def static_entity_paths(path: str) -> set[str]:
  """Entity paths of an .rrd file's static data (bar charts, meshes)."""
  return {
      chunk.entity_path.lstrip('/')
      for chunk in rr.chunk.RrdReader(path).stream()
      if chunk.is_static
  }


def _keep_last_components(batch, components: dict[str, list]) -> None:
  """Puts the last logged batch of each of `batch`'s components into
  `components`, by Rerun's column name, as lists."""
  for name in batch.schema.names:
    if ':' in name:  # Components are 'Archetype:field'; indexes are not.
      components[name] = batch.column(name).to_pylist()[-1]


def read_static(path: str, entity_path: str) -> dict[str, list]:
  """The components of one entity's static data, by Rerun's column name
  ('Mesh3D:vertex_normals', ...): each the logged batch, as lists."""
  components = {}
  for chunk in rr.chunk.RrdReader(path).stream():
    if chunk.is_static and chunk.entity_path.lstrip('/') == entity_path:
      _keep_last_components(chunk.to_record_batch(), components)
  return components


def read_blueprint(path: str) -> dict[str, dict[str, list]]:
  """The components of every entity of the file's blueprint, by its path
  ('/view/<id>/EyeControls3D', '.../overrides/<entity>/visualizers') and
  Rerun's column name: each the last logged batch, as lists."""
  reader = rr.chunk.RrdReader(path)
  entities: dict[str, dict[str, list]] = {}
  for store in reader.blueprints():
    for chunk in reader.stream(store=store):
      _keep_last_components(
          chunk.to_record_batch(), entities.setdefault(chunk.entity_path, {})
      )
  return entities


def read_views(path: str) -> list[tuple[str, str, str]]:
  """(kind, name, origin) of every view of the file's blueprint ('3D',
  'TimeSeries', ...); empty if it saved none."""
  return [
      tuple(
          components[f'ViewBlueprint:{field}'][0]
          for field in ('class_identifier', 'display_name', 'space_origin')
      )
      for components in read_blueprint(path).values()
      if 'ViewBlueprint:display_name' in components
  ]


def read_columns(
    path: str, entity_path: str, timeline: str = 'step'
) -> dict[str, np.ndarray]:
  """Every component column of one entity's data on `timeline`, by step.

  Keyed by Rerun's column name ('Transform3D:translation', ...) and by
  `timeline`; each value holds one row per logged step, in step order (rows
  of list components stay lists).
  """
  steps: list[np.ndarray] = []
  columns: dict[str, list] = {}
  for chunk in rr.chunk.RrdReader(path).stream():
    if (
        chunk.is_static
        or chunk.entity_path.lstrip('/') != entity_path
        or timeline not in chunk.timeline_names
    ):
      continue
    batch = chunk.to_record_batch()
    steps.append(batch.column(timeline).to_numpy(zero_copy_only=False))
    for name in batch.schema.names:
      if ':' in name:  # Components are 'Archetype:field'; indexes are not.
        columns.setdefault(name, []).extend(batch.column(name).to_pylist())
  if not steps:
    return {}
  steps = np.concatenate(steps)
  order = np.argsort(steps, kind='stable')
  result = {timeline: steps[order]}
  for name, values in columns.items():
    rows = np.empty(len(values), dtype=object)
    rows[:] = values
    result[name] = rows[order]
  return result
