"""The oscillator network over an episode: the rhythm of a gait, or of a
schedule of gaits and the transitions between them.

No action or sensor enters Eq. 3: the network runs open loop, so every
episode of a schedule has the same rhythm, and an environment or a batch of
episodes reads its rows (`Rhythm`) instead of integrating the network every
step.

A transition to a new gait must not jump the oscillators' angles, and the
coupling cannot carry them: at lambda = 0.1 it needs minutes to lock a new
pattern, and made strong (lambda = 3) it leaves most pairs of gaits
unlocked after 20 s, swings neighbours together for hundreds of steps and
turns oscillators 1.7 times faster than a swing. Instead each leg is placed
on the new gait's cycle (`timeline_positions`), and the legs ahead of the
new pattern run slower in stance (`transition_step`) until they have fallen
back by their `transition_delays`:
  - first at the higher of the two duty factors, whose shorter swings leave
    room between neighbours', then at the new gait's own;
  - a leg about to lift off while a ring neighbour is in the air waits, and
    the legs are placed again until all are within PLACED_S;
  - uncoupled, since the coupling's pull towards a pattern not yet reached
    turns legs faster than steady walking.
No leg turns faster than in steady walking of either gait, so no foot
target moves faster either.
"""

import dataclasses
import functools
import hashlib
import importlib
import numbers
import os
import platform
import stat
from typing import Optional, Sequence

import numpy as np

from hexapod_suite import atomic_files
from hexapod_suite import cpg

# Where rhythms are kept between processes (`Rhythm`): this variable's
# folder, else ~/.cache/hexapod_suite.
CACHE_VARIABLE = 'HEXAPOD_SUITE_CACHE'

# A transition is over once every leg is this close to its place, s (a
# steady wave drifts ~0.03 s off its table under the coupling).
PLACED_S = 0.02

# Eq. 4's ring with every link cut: a transition's network.
_UNCOUPLED = (np.zeros((cpg.NUM_LEGS, cpg.NUM_LEGS)),) * 2

# (control step, gait) pairs, the first at step 0, the steps increasing.
Schedule = tuple[tuple[int, cpg.Gait], ...]

_ERR_PAIRS = ('gait_schedule must be (time in s, gait name) pairs; got '
              '{entry!r}.')
_ERR_TIME = 'gait_schedule time {time!r} s must be finite and not below zero.'
_ERR_ORDER = ('gait_schedule is not sorted in time: {later} s comes after '
              '{earlier} s.')
_ERR_SAME_STEP = ('gait_schedule times {earlier} s and {later} s fall in the '
                  'same control step of {dt} s.')


def schedule(start: str, gait_schedule: Sequence[tuple[float, str]],
             dt: float) -> Schedule:
  """The schedule of an episode that starts in gait `start` and switches to
  each (time s, gait name) of `gait_schedule` at its control step (one at
  time 0 replaces `start`). ValueError names what is wrong with bad input."""
  entries = [(0, cpg.gait(start))]
  previous = None
  for entry in gait_schedule:
    if (isinstance(entry, (str, bytes)) or not hasattr(entry, '__len__')
        or len(entry) != 2 or not isinstance(entry[1], str)
        or not isinstance(entry[0], numbers.Real)
        or isinstance(entry[0], bool)):
      raise ValueError(_ERR_PAIRS.format(entry=entry))
    time, name = float(entry[0]), entry[1]
    if not np.isfinite(time) or time < 0:
      raise ValueError(_ERR_TIME.format(time=entry[0]))
    if previous is not None and time < previous:
      raise ValueError(_ERR_ORDER.format(later=time, earlier=previous))
    step = int(round(time / dt))
    if previous is not None and step == entries[-1][0]:
      raise ValueError(_ERR_SAME_STEP.format(earlier=previous, later=time,
                                             dt=dt))
    gait_ = cpg.gait(name)
    if step == 0:
      entries = [(0, gait_)]
    else:
      entries.append((step, gait_))
    previous = time
  return tuple(entries)


def cycle_period(gait_: cpg.Gait, params: cpg.HopfParameters) -> float:
  """The gait's cycle, s: a swing (pi / omega_sw) is the fraction 1 - eps."""
  return np.pi / params.swing_frequency / (1 - gait_.duty_factor)


def timeline_positions(x: np.ndarray, y: np.ndarray, gait_: cpg.Gait,
                       params: cpg.HopfParameters) -> np.ndarray:
  """(6,) where each leg is on the gait's cycle: s since its touchdown.

  An oscillator at angle 0 has just ended a swing; it turns through the
  stance half (y > 0) in eps of the cycle and through the swing half in the
  rest (Eq. 2).
  """
  period = cycle_period(gait_, params)
  angle = np.arctan2(y, x) % (2 * np.pi)
  stance = gait_.duty_factor * period
  return np.where(angle < np.pi, angle / np.pi * stance,
                  stance + (angle - np.pi) / np.pi * (period - stance))


def transition_delays(x: np.ndarray, y: np.ndarray, gait_: cpg.Gait,
                      params: cpg.HopfParameters) -> np.ndarray:
  """(6,) s each leg must fall back to walk the gait's pattern.

  On the pattern every leg's position plus its swing onset (in s) is the
  same; each leg ahead of the last one falls back to it. The last one is
  chosen so that the longest delay is shortest.
  """
  period = cycle_period(gait_, params)
  lead = (timeline_positions(x, y, gait_, params)
          + np.asarray(gait_.swing_onsets) * period) % period
  candidates = (lead[None, :] - lead[:, None]) % period  # Row: who is last.
  return candidates[np.argmin(candidates.max(axis=1))]


def _at_duty(gait_: cpg.Gait, duty_factor: float) -> cpg.Gait:
  """`gait_`'s swing onsets at another duty factor."""
  if duty_factor == gait_.duty_factor:
    return gait_
  return dataclasses.replace(gait_, duty_factor=duty_factor)


def transition_step(x: np.ndarray, y: np.ndarray, delays: np.ndarray,
                    gait_: cpg.Gait, params: cpg.HopfParameters, dt: float
                    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
  """One control step of a transition. Legs in stance with delay left run
  at 1 - kappa of their speed (their own time passes slower; a slowed swing
  would stay in the air longer). A leg about to lift off while a ring
  neighbour is in the air waits on the ground. The others step as in
  `cpg.step`, uncoupled. Returns the new states and the delays left."""
  stance = y > 0
  held_back = np.where(stance, np.minimum(params.transition_slowdown * dt,
                                          delays), 0.0)
  # Within a swing's turn of a step of lifting off: Eq. 2's logistic turns
  # the oscillator faster than in stance as y nears 0.
  lifting_off = stance & (np.arctan2(y, x) % (2 * np.pi)
                          > np.pi - params.swing_frequency * dt)
  neighbour_in_air = np.roll(~stance, 1) | np.roll(~stance, -1)
  held_back = np.where(lifting_off & neighbour_in_air, dt, held_back)
  x, y = cpg.step(x, y, gait_.duty_factor, _UNCOUPLED, params,
                  dt - held_back)
  return x, y, np.maximum(delays - held_back, 0.0)


def lag_errors(y: np.ndarray, gait_: cpg.Gait, params: cpg.HopfParameters,
               dt: float, start: int = 0) -> list[tuple[int, float]]:
  """(row, deg) at each swing onset of leg 0 from row `start` of a rhythm's
  y rows: the largest error of the legs' next swing onsets against the
  gait's table, in degrees of its cycle."""
  swing = y < 0
  onsets = [np.flatnonzero(swing[1:, leg] & ~swing[:-1, leg]) + 1
            for leg in range(cpg.NUM_LEGS)]
  period = cycle_period(gait_, params) / dt
  wanted = np.asarray(gait_.swing_onsets) - gait_.swing_onsets[0]
  errors = []
  for reference in onsets[0][onsets[0] >= start]:
    later = [o[o >= reference] for o in onsets]
    if not all(len(o) for o in later):
      break
    lags = np.array([o[0] - reference for o in later]) / period
    errors.append((int(reference), float(np.abs(
        (lags - wanted + 0.5) % 1.0 - 0.5).max() * 360)))
  return errors


def settling_time(y: np.ndarray, gait_: cpg.Gait, params: cpg.HopfParameters,
                  dt: float, start: int, end: int,
                  tolerance_degrees: float = 10.0) -> Optional[float]:
  """s from row `start` after which every cycle whose swings all begin
  before row `end` is within `tolerance_degrees` of the gait
  (`lag_errors`); None if the last one is not, or there is none."""
  errors = lag_errors(y[:end], gait_, params, dt, start)
  if not errors or errors[-1][1] >= tolerance_degrees:
    return None
  late = [row for row, e in errors if e >= tolerance_degrees]
  return (max(late) - start) * dt if late else 0.0


class Rhythm:
  """The offset-free states of one network over a schedule (or one gait),
  a row per control step dt, as far as asked.

  Rows are computed on demand, in growing chunks, and kept (read-only).
  Integrated with numpy on (6,) arrays, a row costs about 100 us, which is
  most of a fresh process's first CPG episode; so the rows are also kept on
  disk (`cache_directory`), like numba's compiled formulas, keyed by the
  schedule, the constants, dt, the two modules' source, numpy's version and
  the CPU features it dispatches on, and a later process reads them (the
  same bits: numpy computed them on such a machine). The file carries its
  key and a checksum: one that fails to prove itself is computed again.
  """

  _FIRST_CHUNK = 256

  def __init__(self, schedule_: Schedule | cpg.Gait,
               params: cpg.HopfParameters, dt: float):
    self._schedule = _as_schedule(schedule_)
    self._params, self._dt = params, dt
    self._rings = {
        gait_.name: cpg.ring_coupling(
            cpg.coupling_phase_differences(gait_.phases))
        for _, gait_ in self._schedule}
    x, y = cpg.initial_state(self._schedule[0][1], params)
    self._set(x[None], y[None], np.zeros((1, cpg.NUM_LEGS)),
              np.array([[self._schedule[0][1].duty_factor, False]]))
    self._key = self._cache_key()
    self._cache_path = os.path.join(cache_directory(),
                                    f'rhythm-{self._key[:24]}.npz')

  @property
  def schedule(self) -> Schedule:
    return self._schedule

  def gait_at(self, step: int) -> cpg.Gait:
    """The gait the network walks (or moves to) at control step `step`."""
    return [g for start, g in self._schedule if start <= step][-1]

  def states(self, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """(x, y), each (steps + 1, 6): the states after 0..steps steps."""
    self._reach(steps)
    return self._x[:steps + 1], self._y[:steps + 1]

  def state(self, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """(x, y), each (6,): the state after `steps` steps."""
    self._reach(steps)
    return self._x[steps], self._y[steps]

  def delays(self, steps: int) -> np.ndarray:
    """(steps + 1, 6) the transition delays left after 0..steps steps, s."""
    self._reach(steps)
    return self._delays[:steps + 1]

  def transitioning(self, steps: int) -> np.ndarray:
    """(steps + 1,) whether a transition is under way after 0..steps steps."""
    self._reach(steps)
    return self._stage[:steps + 1, 1] > 0

  def switched(self, step: int, gait_: cpg.Gait) -> 'Rhythm':
    """This rhythm up to `step`, then a transition to `gait_` (which
    replaces the rest of the schedule); its first rows are this one's."""
    kept = tuple((start, g) for start, g in self._schedule if start < step)
    if not kept:
      return rhythm(((0, gait_),), self._params, self._dt)
    other = rhythm(kept + ((step, gait_),), self._params, self._dt)
    if len(other._x) <= step:  # pylint: disable=protected-access
      self._reach(step)
      other._set(self._x[:step + 1], self._y[:step + 1],  # pylint: disable=protected-access
                 self._delays[:step + 1], self._stage[:step + 1])
    return other

  def _reach(self, steps: int) -> None:
    """Integrates on, in a chunk at least as long as the table, to `steps`."""
    if steps < len(self._x):
      return
    self._read_cache()
    if steps < len(self._x):
      return
    rows = max(steps + 1, 2 * len(self._x), self._FIRST_CHUNK)
    xs, ys, ds = [self._x], [self._y], [self._delays]
    stages = [self._stage]
    x, y, delays = self._x[-1], self._y[-1], self._delays[-1]
    duty, moving = self._stage[-1]
    switches = dict(self._schedule[1:])
    for step in range(len(self._x) - 1, rows - 1):
      gait_ = self.gait_at(step)
      if step in switches:
        # First into the new pattern at the higher duty factor, whose
        # shorter swings leave room between neighbours'.
        duty, moving = max(duty, gait_.duty_factor), True
        delays = transition_delays(x, y, _at_duty(gait_, duty), self._params)
      elif moving and not delays.any():
        # A round is over (waiting legs fell behind): place again, at the
        # gait's own duty factor, until every leg is within PLACED_S.
        duty = gait_.duty_factor
        delays = transition_delays(x, y, gait_, self._params)
        if delays.max() < PLACED_S:
          delays, moving = np.zeros(cpg.NUM_LEGS), False
      if moving:
        x, y, delays = transition_step(x, y, delays, _at_duty(gait_, duty),
                                       self._params, self._dt)
      else:
        x, y = cpg.step(x, y, gait_.duty_factor, self._rings[gait_.name],
                        self._params, self._dt)
      xs.append(x[None])
      ys.append(y[None])
      ds.append(delays[None])
      stages.append(np.array([[duty, moving]], float))
    self._set(np.concatenate(xs), np.concatenate(ys), np.concatenate(ds),
              np.concatenate(stages))
    self._write_cache()

  def _set(self, x: np.ndarray, y: np.ndarray, delays: np.ndarray,
           stage: np.ndarray) -> None:
    """Rows of the states, the delays left, and (duty factor in use,
    whether a transition is under way)."""
    self._x, self._y, self._delays, self._stage = x, y, delays, stage
    for rows in (x, y, delays, stage):
      rows.flags.writeable = False

  def _cache_key(self) -> str:
    key = hashlib.sha256()
    for module in (__file__, cpg.__file__):
      with open(module, 'rb') as f:
        key.update(f.read())
    for start, gait_ in self._schedule:
      for part in (repr(start), gait_.phases.tobytes(),
                   repr(gait_.duty_factor)):
        key.update(part if isinstance(part, bytes) else part.encode())
    for part in (repr(self._params), repr(self._dt), _numpy_machine()):
      key.update(part.encode())
    return key.hexdigest()

  def _read_cache(self) -> None:
    """Takes the cached rows if there are more of them. A file that is not
    this rhythm's table, whole, is ignored (and later replaced)."""
    table = _read_table(self._cache_path, self._key)
    if (table is not None and len(table['x']) > len(self._x)
        and np.array_equal(table['x'][0], self._x[0])
        and np.array_equal(table['y'][0], self._y[0])):
      self._set(*(table[name] for name in _TABLE_COLUMNS))

  def _write_cache(self) -> None:
    table = dict(zip(_TABLE_COLUMNS,
                     (self._x, self._y, self._delays, self._stage)))
    try:
      os.makedirs(os.path.dirname(self._cache_path), exist_ok=True)
      with atomic_files.atomic_path(self._cache_path) as temporary:
        with open(temporary, 'wb') as f:
          np.savez(f, key=np.array(self._key),
                   checksum=np.array(_checksum(self._key, table)),
                   **table)
    except OSError:
      pass  # A cache that cannot be written is only slower.


# A cached table's rows (`Rhythm._set`) and their widths.
_TABLE_COLUMNS = ('x', 'y', 'delays', 'stage')
_TABLE_WIDTHS = (cpg.NUM_LEGS, cpg.NUM_LEGS, cpg.NUM_LEGS, 2)


@functools.lru_cache(maxsize=1)
def _numpy_machine() -> str:
  """What numpy's results depend on besides its input: its version, the
  machine, and the CPU features it dispatches its SIMD loops on (tanh and
  exp differ in the last bit between them)."""
  features = None
  for name in ('numpy._core._multiarray_umath',
               'numpy.core._multiarray_umath'):
    try:
      features = importlib.import_module(name).__cpu_features__
      break
    except (ImportError, AttributeError):
      continue
  enabled = (sorted(k for k, v in features.items() if v)
             if isinstance(features, dict) else ['unknown'])
  return ' '.join([np.__version__, platform.system(), platform.machine()]
                  + enabled)


def _checksum(key: str, table: dict[str, np.ndarray]) -> str:
  """sha256 of the key and of each column's name, dtype, shape and bytes."""
  digest = hashlib.sha256(key.encode())
  for name in _TABLE_COLUMNS:
    rows = np.ascontiguousarray(table[name])
    for part in (name, rows.dtype.str, repr(rows.shape)):
      digest.update(part.encode())
    digest.update(rows.tobytes())
  return digest.hexdigest()


def _read_table(path: str, key: str) -> Optional[dict[str, np.ndarray]]:
  """The columns of the cache file at `path` if it holds, whole, a table of
  `key`: float64 rows of the right widths, as many of each, finite, and
  their checksum. None for anything else, whatever it is."""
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
        table = {name: stored[name] for name in _TABLE_COLUMNS}
        checksum = str(stored['checksum'][()])
  except Exception:  # pylint: disable=broad-except
    # Any file at all may be at the path (another program's, half of one,
    # a zip of other things): it is only a cache, computed again.
    return None
  finally:
    os.close(handle)
  length = table['x'].shape[:1]
  for name, width in zip(_TABLE_COLUMNS, _TABLE_WIDTHS):
    rows = table[name]
    if (not length or not length[0] or rows.dtype != np.float64
        or rows.shape != length + (width,) or not np.isfinite(rows).all()):
      return None
  if checksum != _checksum(key, table):
    return None
  return table


def cache_directory() -> str:
  """The folder of the rhythm cache: $HEXAPOD_SUITE_CACHE, or
  ~/.cache/hexapod_suite."""
  return os.environ.get(CACHE_VARIABLE) or os.path.join(
      os.path.expanduser('~'), '.cache', 'hexapod_suite')


def rhythm(schedule_: Schedule | cpg.Gait, params: cpg.HopfParameters,
           dt: float) -> Rhythm:
  """The `Rhythm` of a schedule (or a gait), shared in this process."""
  return _shared_rhythm(_as_schedule(schedule_), params, dt)


def _as_schedule(schedule_: Schedule | cpg.Gait) -> Schedule:
  """A gait as the schedule that walks it from step 0."""
  if isinstance(schedule_, cpg.Gait):
    return ((0, schedule_),)
  return tuple(schedule_)


@functools.lru_cache(maxsize=64)
def _shared_rhythm(schedule_: Schedule, params: cpg.HopfParameters,
                   dt: float) -> Rhythm:
  return Rhythm(schedule_, params, dt)
