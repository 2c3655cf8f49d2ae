"""Rhythms kept on disk between processes, like numba's compiled formulas.

Integrated with numpy on (6,) arrays, a row of a `rhythm.Rhythm` costs about
100 us, which is most of a fresh process's first CPG episode. So its rows
are kept in a file keyed by the schedule, the constants, dt, the source of
the modules that integrate them, numpy's version and the CPU features it
dispatches on, and a later process reads them (the same bits: numpy
computed them on such a machine). The file carries its key and a checksum:
one that fails to prove itself is not read, and is computed again.
"""

import functools
import hashlib
import importlib
import os
import platform
import stat
from typing import Mapping, NamedTuple, Optional, Sequence

import numpy as np

from hexapod_suite import atomic_files
from hexapod_suite import cpg
from hexapod_suite import gait_schedules

# Where rhythms are kept between processes: this variable's folder, else
# ~/.cache/hexapod_suite.
CACHE_VARIABLE = 'HEXAPOD_SUITE_CACHE'


class Table(NamedTuple):
  """A rhythm's rows, one per control step from step 0 on, float64.

  Attributes:
    x, y: (rows, 6) the oscillators' states.
    delays: (rows, 6) the transition delays left, s.
    stage: (rows, 2) the duty factor in use, and whether a transition is
      under way (1.0) or not (0.0).
  """

  x: np.ndarray
  y: np.ndarray
  delays: np.ndarray
  stage: np.ndarray


# The columns of each of `Table`'s fields, in its order.
_WIDTHS: dict[str, int] = {
    'x': cpg.NUM_LEGS,
    'y': cpg.NUM_LEGS,
    'delays': cpg.NUM_LEGS,
    'stage': 2,
}


def table_key(
    sources: Sequence[str],
    schedule_: gait_schedules.Schedule,
    params: cpg.HopfParameters,
    dt: float,
) -> str:
  """sha256 of what a rhythm's rows depend on: the `sources` (paths of the
  modules that integrate them), the schedule, the constants, dt and the
  machine (`_numpy_machine`)."""
  key = hashlib.sha256()
  for module in sources:
    with open(module, 'rb') as f:
      key.update(f.read())
  for start, gait_ in schedule_:
    for part in (repr(start), gait_.phases.tobytes(), repr(gait_.duty_factor)):
      key.update(part if isinstance(part, bytes) else part.encode())
  for part in (repr(params), repr(dt), _numpy_machine()):
    key.update(part.encode())
  return key.hexdigest()


class TableFile:
  """The cache file of the rows of one key, in `cache_directory()` as it is
  when made."""

  def __init__(self, key: str):
    self._key = key
    self._path = os.path.join(cache_directory(), f'rhythm-{key[:24]}.npz')

  def read(self) -> Optional[Table]:
    """The table in the file if it holds, whole, a table of this key:
    float64 rows of the right widths, as many of each, finite, and their
    checksum. None for anything else, whatever it is."""
    columns = _read_columns(self._path, self._key)
    return None if columns is None else Table(**columns)

  def write(self, table: Table) -> None:
    """Replaces the file with `table`, whole; a cache that cannot be
    written is only slower."""
    columns = table._asdict()
    try:
      os.makedirs(os.path.dirname(self._path), exist_ok=True)
      with atomic_files.atomic_path(self._path) as temporary:
        with open(temporary, 'wb') as f:
          np.savez(
              f,
              key=np.array(self._key),
              checksum=np.array(_checksum(self._key, columns)),
              **columns,
          )
    except OSError:
      pass


def cache_directory() -> str:
  """The folder of the rhythm cache: $HEXAPOD_SUITE_CACHE, or
  ~/.cache/hexapod_suite."""
  return os.environ.get(CACHE_VARIABLE) or os.path.join(
      os.path.expanduser('~'), '.cache', 'hexapod_suite'
  )


@functools.lru_cache(maxsize=1)
def _numpy_machine() -> str:
  """What numpy's results depend on besides its input: its version, the
  machine, and the CPU features it dispatches its SIMD loops on (tanh and
  exp differ in the last bit between them)."""
  features = None
  for name in ('numpy._core._multiarray_umath', 'numpy.core._multiarray_umath'):
    try:
      features = importlib.import_module(name).__cpu_features__
      break
    except (ImportError, AttributeError):
      continue
  enabled = (
      sorted(k for k, v in features.items() if v)
      if isinstance(features, dict)
      else ['unknown']
  )
  return ' '.join(
      [np.__version__, platform.system(), platform.machine()] + enabled
  )


def _checksum(key: str, columns: Mapping[str, np.ndarray]) -> str:
  """sha256 of the key and of each column's name, dtype, shape and bytes."""
  digest = hashlib.sha256(key.encode())
  for name in Table._fields:
    rows = np.ascontiguousarray(columns[name])
    for part in (name, rows.dtype.str, repr(rows.shape)):
      digest.update(part.encode())
    digest.update(rows.tobytes())
  return digest.hexdigest()


def _read_columns(path: str, key: str) -> Optional[dict[str, np.ndarray]]:
  """`TableFile.read`'s columns, by name, or None."""
  try:
    # Not blocking on a FIFO; only a regular file is read.
    handle = os.open(path, os.O_RDONLY | getattr(os, 'O_NONBLOCK', 0))
  except OSError:
    return None
  try:
    if not stat.S_ISREG(os.fstat(handle).st_mode):
      return None
    with os.fdopen(handle, 'rb', closefd=False) as f:
      with np.load(f, allow_pickle=False) as stored:
        if str(stored['key'][()]) != key:
          return None
        columns = {name: stored[name] for name in Table._fields}
        checksum = str(stored['checksum'][()])
  except Exception:  # noqa: BLE001
    # Any file at all may be at the path (another program's, half of one,
    # a zip of other things): it is only a cache, computed again.
    return None
  finally:
    os.close(handle)
  length = columns['x'].shape[:1]
  for name, width in _WIDTHS.items():
    rows = columns[name]
    if (
        not length
        or not length[0]
        or rows.dtype != np.float64
        or rows.shape != length + (width,)
        or not np.isfinite(rows).all()
    ):
      return None
  if checksum != _checksum(key, columns):
    return None
  return columns
