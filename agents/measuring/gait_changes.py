"""Gait transitions measured in the simulator: episodes that switch gait
every few seconds, against the same ground walked in each steady gait.

The switching order passes through every ordered pair of gaits. Each
episode's segment k (between two switches) starts with a transition; its
figures are
  - how long the oscillators took to come within 10 deg of the new gait's
    table (`rhythm_analysis.settling_time`, from the rhythm: it runs open loop);
  - how long until the transition was over (every leg placed, at the new
    duty factor), and the duty factor measured from the feet's contacts
    after that, against eps;
  - the distance lost: what the steady gait walks in that time on the same
    terrain (its mean speed there) minus what the segment walked.

`transition_table` measures the transitions on the rhythm alone, where a
switch can be followed for as long as it takes; `compare_selector` walks
the sense-driven `gait_selector` against each fixed gait on the same
terrains.
"""

import dataclasses
import itertools
from typing import Sequence

import numpy as np

from agents.ars import driver
from agents.measuring import episodes
from agents.measuring import evaluation
from agents.measuring import gait_selector
from agents.measuring import metrics
from agents.measuring import rhythm_analysis
from hexapod_suite import batched
from hexapod_suite import cpg
from hexapod_suite import gait_schedules
from hexapod_suite import kinematics
from hexapod_suite import rhythm
from hexapod_suite import tasks
from hexapod_suite import walker
from hexapod_suite import wrappers

SWITCH_EVERY_S = 5.0
# Six switches through every ordered pair of gaits, then round again.
ORDER = ('tripod', 'tetrapod', 'wave', 'tripod', 'wave', 'tetrapod')
# Per segment, what is left out of a steady gait's mean speed: its first
# second, which a transition would cover.
_SETTLE_STEPS = 100


def switching_schedule(
    seconds: float, every: float = SWITCH_EVERY_S, order: Sequence[str] = ORDER
) -> tuple[tuple[float, str], ...]:
  """The (time, gait) switches of an episode of `seconds` that starts in
  order[0] and moves to the next gait of `order` every `every` s."""
  count = int(np.ceil(seconds / every)) - 1
  return tuple(
      (every * (k + 1), order[(k + 1) % len(order)]) for k in range(count)
  )


_NEIGHBOURS = [(i, (i + 1) % cpg.NUM_LEGS) for i in range(cpg.NUM_LEGS)]


def neighbours_lifted_together(y: np.ndarray) -> float:
  """The most that two ring neighbours' feet are lifted at once, m (the
  lower of the two; Eq. 5 lifts a foot k1 * -y in the swing half)."""
  lift = np.maximum(-y, 0.0) * wrappers.MappingParameters().lift
  return float(
      max(np.minimum(lift[:, i], lift[:, j]).max() for i, j in _NEIGHBOURS)
  )


def foot_target_speeds(
    x: np.ndarray, y: np.ndarray, dt: float = tasks.CONTROL_TIMESTEP
) -> np.ndarray:
  """(rows - 1, 6) speeds of the zero action's foot targets (Eq. 5), m/s."""
  feet = walker.standing_feet(walker.Hexapod().leg_geometry)
  mapping = wrappers.MappingParameters()
  targets = kinematics.map_to_feet(
      x,
      y,
      feet,
      stride=np.full(cpg.NUM_LEGS, mapping.stride),
      lift=mapping.lift,
      stance_depth=mapping.stance_depth,
      compensation=np.zeros(cpg.NUM_LEGS),
  )
  return np.linalg.norm(np.diff(targets, axis=0), axis=-1) / dt


def transition_table(
    switch_points: int = 20,
    seconds: float = 15.0,
    params: cpg.HopfParameters = cpg.HopfParameters(),
    dt: float = tasks.CONTROL_TIMESTEP,
) -> list[dict]:
  """Per ordered pair of gaits, over `switch_points` switches spread over
  the old gait's cycle (from its steady rhythm): the longest time until the
  lags are within 10 deg and until every leg is placed, the most two
  neighbours are lifted together, and the fastest foot target against the
  faster of the two steady gaits'."""
  steady = {
      name: rhythm.rhythm(g, params, dt).states(int(seconds / dt))
      for name, g in cpg.GAITS.items()
  }
  rows = []
  for before, after in itertools.permutations(sorted(cpg.GAITS), 2):
    period = rhythm.cycle_period(cpg.GAITS[before], params)
    fastest_steady = max(
        foot_target_speeds(*steady[name], dt).max() for name in (before, after)
    )
    settling, placed, lifted, fastest = [], [], [], []
    for k in range(switch_points):
      switch = 100 + int(round(k / switch_points * period / dt))
      network = rhythm.Rhythm(
          ((0, cpg.GAITS[before]), (switch, cpg.GAITS[after])), params, dt
      )
      end = switch + int(round(seconds / dt))
      x, y = network.states(end)
      settling.append(
          rhythm_analysis.settling_time(
              y, cpg.GAITS[after], params, dt, switch, end + 1
          )
      )
      placed.append(float(network.transitioning(end)[switch:].sum()) * dt)
      lifted.append(neighbours_lifted_together(y[switch:]))
      fastest.append(foot_target_speeds(x[switch:], y[switch:], dt).max())
    rows.append(
        {
            'before': before,
            'after': after,
            'switches': switch_points,
            'unsettled': sum(s is None for s in settling),
            'settling_s_max': max(
                (s for s in settling if s is not None), default=float('nan')
            ),
            'placed_s_max': max(placed),
            'neighbours_lifted_mm_max': 1000 * max(lifted),
            'steady_lifted_mm_max': 1000
            * max(
                neighbours_lifted_together(steady[name][1])
                for name in (before, after)
            ),
            'foot_speed_over_steady_max': max(fastest) / fastest_steady,
        }
    )
  return rows


@dataclasses.dataclass
class Segment:
  """One transition and the steady walking after it, in one episode."""

  seed: int
  before: str
  after: str
  start: int  # Control step of the switch.
  end: int
  settling_s: float | None  # Lags within 10 deg; None: not in the segment.
  transition_s: float | None  # Every leg placed; None: not in the segment.
  duty_factor: float  # Measured once placed (nan if never).
  expected_duty_factor: float
  # The steady gait's, measured on the same ground over the same rows: on
  # rugged ground a foot in a pit or on a rim reads no force.
  steady_duty_factor: float
  forward_m: float
  steady_forward_m: float  # What the steady gait walks in as long there.

  @property
  def lost_m(self) -> float:
    return self.steady_forward_m - self.forward_m


def measure(
    task: str,
    seeds: Sequence[int],
    seconds: float,
    every: float = SWITCH_EVERY_S,
    nthread: int = 0,
) -> tuple[list[episodes.Trajectory], list[Segment]]:
  """Episodes of the pure CPG on `task` switching gait every `every` s, and
  their segments. Each seed is also walked in each steady gait."""
  steps = int(round(seconds / tasks.CONTROL_TIMESTEP))
  schedule = switching_schedule(seconds, every)
  start_gait = ORDER[0]
  hopf, dt = cpg.HopfParameters(), tasks.CONTROL_TIMESTEP
  network = rhythm.rhythm(
      gait_schedules.parse(start_gait, schedule, dt), hopf, dt
  )
  _, y = network.states(steps)
  transitioning = network.transitioning(steps)
  switching, _ = _walk(
      task, start_gait, seeds, steps, nthread, {'gait_schedule': schedule}
  )
  speeds = {}  # Gait -> (seeds,) mean forward speed after its first second.
  steady_walks = {}
  for name in cpg.GAITS:
    steady, _ = _walk(task, name, seeds, steps, nthread, {})
    steady_walks[name] = steady
    speeds[name] = np.array(
        [
            metrics.forward_distance(t.positions[_SETTLE_STEPS:])
            / ((len(t.positions) - 1 - _SETTLE_STEPS) * dt)
            for t in steady
        ]
    )
  bounds = [0] + [int(round(t / dt)) for t, _ in schedule] + [steps]
  gaits = [start_gait] + [name for _, name in schedule]
  segments = []
  for i, trajectory in enumerate(switching):
    for k in range(1, len(bounds) - 1):
      start, end = bounds[k], min(bounds[k + 1], trajectory.steps)
      if end <= start:
        break
      gait_ = cpg.GAITS[gaits[k]]
      moving = np.flatnonzero(transitioning[start : bounds[k + 1]])
      over = start + (moving[-1] + 1 if len(moving) else 0)
      segments.append(
          Segment(
              seed=int(seeds[i]),
              before=gaits[k - 1],
              after=gaits[k],
              start=start,
              end=end,
              settling_s=rhythm_analysis.settling_time(
                  y, gait_, hopf, dt, start, bounds[k + 1]
              ),
              transition_s=(over - start) * dt
              if over < bounds[k + 1]
              else None,
              duty_factor=metrics.duty_factor(trajectory.contacts[over:end]),
              expected_duty_factor=gait_.duty_factor,
              steady_duty_factor=metrics.duty_factor(
                  steady_walks[gaits[k]][i].contacts[over:end]
              ),
              forward_m=float(
                  trajectory.positions[end, 1] - trajectory.positions[start, 1]
              ),
              steady_forward_m=float(speeds[gaits[k]][i] * (end - start) * dt),
          )
      )
  return switching, segments


def _walk(
    task,
    gait,
    seeds,
    steps,
    nthread,
    task_kwargs,
    difficulty=None,
    selector_config=None,
):
  """The pure CPG of `gait` on each seed; with `selector_config`, changing
  gait as a `GaitSelector` says. Returns the trajectories and the selector
  (None without one)."""
  policy = episodes.pure_cpg(task, gait, task_kwargs)
  engine = batched.BatchedWalk(
      task,
      {
          **task_kwargs,
          'gait': gait,
          'time_limit': driver.episode_length(steps) * tasks.CONTROL_TIMESTEP,
      },
      nthread=nthread,
  )
  selector = observer = None
  if selector_config is not None:
    selector = gait_selector.GaitSelector(
        len(seeds), tasks.CONTROL_TIMESTEP, selector_config
    )
    observer = _Selecting(engine, selector)
  try:
    trajectories = episodes.record_episodes(
        engine, policy, list(seeds), steps, [difficulty] * len(seeds), observer
    )
  finally:
    engine.close()
  return trajectories, selector


class _Selecting(driver.Observer):
  """Asks the selector after every step and changes the engine's gaits."""

  def __init__(self, engine, selector: gait_selector.GaitSelector):
    self._engine, self._selector = engine, selector

  def after_step(self, ids, actions, result):
    if len(ids):
      for name, which in self._selector.update(
          ids, result.observation['walker/attitude']
      ):
        self._engine.set_gait(name, which)


def compare_selector(
    task: str,
    task_kwargs: dict,
    difficulties: Sequence[float],
    seeds: Sequence[int],
    steps: int,
    nthread: int = 0,
    config: gait_selector.SelectorConfig = (gait_selector.SelectorConfig()),
) -> list[dict]:
  """Each fixed gait and the selector (starting in config.gaits[0]) on the
  same seeds at each difficulty: one row per episode, `episodes.measure`'s
  figures plus difficulty, success and the selector's gait changes."""
  rows = []
  for difficulty in difficulties:
    walks = {
        f'cpg_{name}': _walk(
            task, name, seeds, steps, nthread, task_kwargs, difficulty
        )
        for name in sorted(cpg.GAITS)
    }
    walks['selector'] = _walk(
        task,
        config.gaits[0],
        seeds,
        steps,
        nthread,
        task_kwargs,
        difficulty,
        config,
    )
    for controller, (trajectories, selector) in walks.items():
      for i, trajectory in enumerate(trajectories):
        job = episodes.EpisodeJob(
            controller, None, i, int(seeds[i]), steps, difficulty
        )
        row = episodes.measure(job, trajectory).row
        rows.append(
            dict(
                row,
                difficulty=difficulty,
                success=evaluation.succeeded(row),
                gait_changes=int(selector.changes[i]) if selector else 0,
            )
        )
  return rows


def summarise_selector(rows: Sequence[dict]) -> list[dict]:
  """Per (difficulty, controller): mean distance, success and died counts,
  mean energy and gait changes."""
  cells = {}
  for row in rows:
    cells.setdefault((row['difficulty'], row['controller']), []).append(row)
  return [
      {
          'difficulty': difficulty,
          'controller': controller,
          'episodes': len(group),
          'd_y': float(np.mean([r['d_y'] for r in group])),
          'success': sum(r['success'] for r in group),
          'died': sum(bool(r['died']) for r in group),
          'energy_j': float(np.mean([r['energy_j'] for r in group])),
          'gait_changes': float(np.mean([r['gait_changes'] for r in group])),
      }
      for (difficulty, controller), group in sorted(cells.items())
  ]


def summarise(
    trajectories: Sequence[episodes.Trajectory], segments: Sequence[Segment]
) -> dict:
  """Early ends, and per ordered pair of gaits: transitions, settling and
  transition times (worst), duty factor error once placed (worst), distance
  lost (mean)."""
  pairs = {}
  for segment in segments:
    pairs.setdefault((segment.before, segment.after), []).append(segment)
  rows = []
  for (before, after), group in sorted(pairs.items()):
    settling = [s.settling_s for s in group]
    duty_errors = [
        abs(s.duty_factor - s.expected_duty_factor)
        for s in group
        if np.isfinite(s.duty_factor)
    ]
    steady_differences = [
        abs(s.duty_factor - s.steady_duty_factor)
        for s in group
        if np.isfinite(s.duty_factor)
    ]
    over = [s.transition_s for s in group]
    rows.append(
        {
            'before': before,
            'after': after,
            'transitions': len(group),
            'unsettled': sum(s is None for s in settling),
            'settling_s_max': max(
                (s for s in settling if s is not None), default=float('nan')
            ),
            'transition_s_max': max(
                (s for s in over if s is not None), default=float('nan')
            ),
            'unfinished': sum(s is None for s in over),
            'duty_factor_error_max': max(duty_errors, default=float('nan')),
            'duty_factor_error_mean': float(np.mean(duty_errors))
            if duty_errors
            else float('nan'),
            'duty_factor_vs_steady_max': max(
                steady_differences, default=float('nan')
            ),
            'lost_m_mean': float(np.mean([s.lost_m for s in group])),
            'steady_m_mean': float(
                np.mean([s.steady_forward_m for s in group])
            ),
        }
    )
  return {
      'episodes': len(trajectories),
      'ended_early': sum(t.failed for t in trajectories),
      'terminations': sorted({t.termination for t in trajectories}),
      'pairs': rows,
  }
