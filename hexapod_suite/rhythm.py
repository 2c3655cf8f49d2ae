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

import numpy as np

from hexapod_suite import cpg
from hexapod_suite import gait_schedules
from hexapod_suite import rhythm_cache

# A transition is over once every leg is this close to its place, s (a
# steady wave drifts ~0.03 s off its table under the coupling).
PLACED_S = 0.02

# Eq. 4's ring with every link cut: a transition's network.
_UNCOUPLED = (np.zeros((cpg.NUM_LEGS, cpg.NUM_LEGS)),) * 2


def cycle_period(gait_: cpg.Gait, params: cpg.HopfParameters) -> float:
  """The gait's cycle, s: a swing (pi / omega_sw) is the fraction 1 - eps."""
  return np.pi / params.swing_frequency / (1 - gait_.duty_factor)


def timeline_positions(
    x: np.ndarray, y: np.ndarray, gait_: cpg.Gait, params: cpg.HopfParameters
) -> np.ndarray:
  """(6,) where each leg is on the gait's cycle: s since its touchdown.

  An oscillator at angle 0 has just ended a swing; it turns through the
  stance half (y > 0) in eps of the cycle and through the swing half in the
  rest (Eq. 2).
  """
  period = cycle_period(gait_, params)
  angle = np.arctan2(y, x) % (2 * np.pi)
  stance = gait_.duty_factor * period
  return np.where(
      angle < np.pi,
      angle / np.pi * stance,
      stance + (angle - np.pi) / np.pi * (period - stance),
  )


def transition_delays(
    x: np.ndarray, y: np.ndarray, gait_: cpg.Gait, params: cpg.HopfParameters
) -> np.ndarray:
  """(6,) s each leg must fall back to walk the gait's pattern.

  On the pattern every leg's position plus its swing onset (in s) is the
  same; each leg ahead of the last one falls back to it. The last one is
  chosen so that the longest delay is shortest.
  """
  period = cycle_period(gait_, params)
  lead = (
      timeline_positions(x, y, gait_, params)
      + np.asarray(gait_.swing_onsets) * period
  ) % period
  candidates = (lead[None, :] - lead[:, None]) % period  # Row: who is last.
  return candidates[np.argmin(candidates.max(axis=1))]


def _at_duty(gait_: cpg.Gait, duty_factor: float) -> cpg.Gait:
  """`gait_`'s swing onsets at another duty factor."""
  if duty_factor == gait_.duty_factor:
    return gait_
  return dataclasses.replace(gait_, duty_factor=duty_factor)


def transition_step(
    x: np.ndarray,
    y: np.ndarray,
    delays: np.ndarray,
    gait_: cpg.Gait,
    params: cpg.HopfParameters,
    dt: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
  """One control step of a transition. Legs in stance with delay left run
  at 1 - kappa of their speed (their own time passes slower; a slowed swing
  would stay in the air longer). A leg about to lift off while a ring
  neighbour is in the air waits on the ground. The others step as in
  `cpg.step`, uncoupled. Returns the new states and the delays left."""
  stance = y > 0
  held_back = np.where(
      stance, np.minimum(params.transition_slowdown * dt, delays), 0.0
  )
  # Within a swing's turn of a step of lifting off: Eq. 2's logistic turns
  # the oscillator faster than in stance as y nears 0.
  lifting_off = stance & (
      np.arctan2(y, x) % (2 * np.pi) > np.pi - params.swing_frequency * dt
  )
  neighbour_in_air = np.roll(~stance, 1) | np.roll(~stance, -1)
  held_back = np.where(lifting_off & neighbour_in_air, dt, held_back)
  x, y = cpg.step(x, y, gait_.duty_factor, _UNCOUPLED, params, dt - held_back)
  return x, y, np.maximum(delays - held_back, 0.0)


class Rhythm:
  """The offset-free states of one network over a schedule (or one gait),
  a row per control step dt, as far as asked.

  Rows are computed on demand, in growing chunks, and kept (read-only),
  on disk too (`rhythm_cache`), from where a later process reads them.
  """

  _FIRST_CHUNK = 256

  def __init__(
      self,
      schedule_: gait_schedules.Schedule | cpg.Gait,
      params: cpg.HopfParameters,
      dt: float,
  ):
    self._schedule = gait_schedules.as_schedule(schedule_)
    self._params, self._dt = params, dt
    self._rings = {
        gait_.name: cpg.ring_coupling(
            cpg.coupling_phase_differences(gait_.phases)
        )
        for _, gait_ in self._schedule
    }
    first = self._schedule[0][1]
    x, y = cpg.initial_state(first, params)
    self._set(
        rhythm_cache.Table(
            x=x[None],
            y=y[None],
            delays=np.zeros((1, cpg.NUM_LEGS)),
            stage=np.array([[first.duty_factor, False]]),
        )
    )
    # Keyed by the source of the modules that integrate the rows.
    self._file = rhythm_cache.TableFile(
        rhythm_cache.table_key(
            (__file__, cpg.__file__), self._schedule, params, dt
        )
    )

  @property
  def schedule(self) -> gait_schedules.Schedule:
    return self._schedule

  def gait_at(self, step: int) -> cpg.Gait:
    """The gait the network walks (or moves to) at control step `step`."""
    return gait_schedules.gait_at(self._schedule, step)

  def table(self, steps: int) -> rhythm_cache.Table:
    """The rows after 0..steps steps, steps + 1 of each column."""
    self._reach(steps)
    return rhythm_cache.Table(*(rows[: steps + 1] for rows in self._table))

  def states(self, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """(x, y), each (steps + 1, 6): the states after 0..steps steps."""
    table = self.table(steps)
    return table.x, table.y

  def state(self, steps: int) -> tuple[np.ndarray, np.ndarray]:
    """(x, y), each (6,): the state after `steps` steps."""
    self._reach(steps)
    return self._table.x[steps], self._table.y[steps]

  def delays(self, steps: int) -> np.ndarray:
    """(steps + 1, 6) the transition delays left after 0..steps steps, s."""
    return self.table(steps).delays

  def transitioning(self, steps: int) -> np.ndarray:
    """(steps + 1,) whether a transition is under way after 0..steps steps."""
    return self.table(steps).stage[:, 1] > 0

  def stride_scales(self, steps: np.ndarray) -> np.ndarray:
    """Each of `steps`' `cpg.Gait.stride_scale`, an array of their shape:
    after a switch it moves linearly to the new gait's over one of its
    cycles, so that no foot target jumps."""
    steps = np.asarray(steps)
    first = self._schedule[0][1].stride_scale
    scales = np.full(steps.shape, first)
    start, ramp, low, high = 0, 1, first, first
    for switch, gait_ in self._schedule[1:]:
      low = low + (high - low) * min((switch - start) / ramp, 1.0)
      start, high = switch, gait_.stride_scale
      ramp = max(1, round(cycle_period(gait_, self._params) / self._dt))
      since = steps - start
      scales = np.where(
          since >= 0, low + (high - low) * np.minimum(since / ramp, 1.0), scales
      )
    return scales

  def switched(self, step: int, gait_: cpg.Gait) -> 'Rhythm':
    """This rhythm up to `step`, then a transition to `gait_` (which
    replaces the rest of the schedule); its first rows are this one's."""
    kept = tuple((start, g) for start, g in self._schedule if start < step)
    if not kept:
      return rhythm(((0, gait_),), self._params, self._dt)
    other = rhythm(kept + ((step, gait_),), self._params, self._dt)
    other.begin_with(self.table(step))
    return other

  def begin_with(self, table: rhythm_cache.Table) -> None:
    """Takes `table`'s rows as this rhythm's first ones where it has fewer
    and they start where it does: the rows of a rhythm whose schedule is
    this one's as far as they go (`switched`, the disk cache)."""
    if (
        len(table.x) > len(self._table.x)
        and np.array_equal(table.x[0], self._table.x[0])
        and np.array_equal(table.y[0], self._table.y[0])
    ):
      self._set(table)

  def _reach(self, steps: int) -> None:
    """Integrates on, in a chunk at least as long as the table, to `steps`."""
    if steps < len(self._table.x):
      return
    cached = self._file.read()
    if cached is not None:
      self.begin_with(cached)
    if steps < len(self._table.x):
      return
    computed = len(self._table.x)
    rows = max(steps + 1, 2 * computed, self._FIRST_CHUNK)
    xs, ys, ds = [self._table.x], [self._table.y], [self._table.delays]
    stages = [self._table.stage]
    x, y, delays = xs[0][-1], ys[0][-1], ds[0][-1]
    duty, moving = stages[0][-1]
    switches = dict(self._schedule[1:])
    for step in range(computed - 1, rows - 1):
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
        x, y, delays = transition_step(
            x, y, delays, _at_duty(gait_, duty), self._params, self._dt
        )
      else:
        x, y = cpg.step(
            x,
            y,
            gait_.duty_factor,
            self._rings[gait_.name],
            self._params,
            self._dt,
        )
      xs.append(x[None])
      ys.append(y[None])
      ds.append(delays[None])
      stages.append(np.array([[duty, moving]], float))
    self._set(
        rhythm_cache.Table(
            x=np.concatenate(xs),
            y=np.concatenate(ys),
            delays=np.concatenate(ds),
            stage=np.concatenate(stages),
        )
    )
    self._file.write(self._table)

  def _set(self, table: rhythm_cache.Table) -> None:
    self._table = table
    for rows in table:
      rows.flags.writeable = False


def rhythm(
    schedule_: gait_schedules.Schedule | cpg.Gait,
    params: cpg.HopfParameters,
    dt: float,
) -> Rhythm:
  """The `Rhythm` of a schedule (or a gait), shared in this process."""
  return _shared_rhythm(gait_schedules.as_schedule(schedule_), params, dt)


@functools.lru_cache(maxsize=64)
def _shared_rhythm(
    schedule_: gait_schedules.Schedule, params: cpg.HopfParameters, dt: float
) -> Rhythm:
  return Rhythm(schedule_, params, dt)
