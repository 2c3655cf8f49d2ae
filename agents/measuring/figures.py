"""The evaluation's figures as PNG files (matplotlib, no display needed)."""

from typing import Mapping, Sequence

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt
import numpy as np

from agents.measuring import metrics
from hexapod_suite import cpg
from hexapod_suite import kinematics
from hexapod_suite import rhythm

FIGURE8_TERRAIN = 0  # The terrain whose episode Figure 8 shows.
GAIT_DIAGRAM_CYCLES = 3  # Cycles of its gait a gait diagram shows.
_DPI = 120


def _save(figure, path: str) -> None:
  figure.tight_layout()
  figure.savefig(path, dpi=_DPI)
  plt.close(figure)


def attitude_series(path: str, results: Sequence, timestep: float) -> None:
  """Figure 8: roll and pitch of each controller's episode on one terrain."""
  figure, axes = plt.subplots(2, 1, sharex=True, figsize=(8, 5))
  for result in results:
    if result.row['terrain'] != FIGURE8_TERRAIN:
      continue
    time = np.arange(1, len(result.attitudes) + 1) * timestep
    for axis, label in enumerate(('roll', 'pitch')):
      axes[axis].plot(
          time,
          result.attitudes[:, axis],
          linewidth=0.6,
          label=result.row['controller'],
      )
      axes[axis].set_ylabel(f'{label} (rad)')
  axes[0].set_title(f'Roll and pitch on terrain {FIGURE8_TERRAIN}')
  axes[0].legend(loc='upper right')
  axes[1].set_xlabel('time (s)')
  _save(figure, path)


def distributions(
    path: str, counts: Mapping[str, np.ndarray], edges: np.ndarray
) -> None:
  """Figure 9: the distributions of |roll| and |pitch| over all steps."""
  figure, axes = plt.subplots(1, 2, figsize=(9, 3.8))
  centres = (edges[:-1] + edges[1:]) / 2
  for name, histogram in counts.items():
    for axis, label in enumerate(('|roll|', '|pitch|')):
      density = histogram[axis] / max(histogram[axis].sum(), 1)
      axes[axis].step(centres, density, where='mid', label=name)
      axes[axis].set_xlabel(f'{label} (rad)')
      axes[axis].set_ylabel('fraction of steps')
  seen = max(
      (np.flatnonzero(h.sum(axis=0)).max() for h in counts.values()),
      default=len(centres) - 1,
  )
  for axis in axes:  # The bins run to the termination limit; show the data.
    axis.set_xlim(0, edges[min(seen + 2, len(edges) - 1)])
  axes[0].legend()
  _save(figure, path)


def distance_per_terrain(path: str, results: Sequence) -> None:
  """Forward distance of every controller on every terrain; x marks died."""
  figure, axis = plt.subplots(figsize=(9, 3.8))
  names = list(dict.fromkeys(r.row['controller'] for r in results))
  for name in names:
    rows = [r.row for r in results if r.row['controller'] == name]
    terrains = np.array([row['terrain'] for row in rows])
    distance = np.array([row['d_y'] for row in rows])
    died = np.array([row['died'] for row in rows], dtype=bool)
    (line,) = axis.plot(terrains, distance, 'o', markersize=3, label=name)
    axis.plot(
        terrains[died],
        distance[died],
        'x',
        color=line.get_color(),
        markersize=7,
    )
  axis.set_xlabel('terrain')
  axis.set_ylabel('forward distance d_y (m)')
  axis.legend()
  _save(figure, path)


def difficulty_sweep(path: str, summary: Sequence[Mapping]) -> None:
  """Distance, Died, success and energy against difficulty, a column of
  panels per terrain family, a line per controller, with 95% intervals."""
  families = list(dict.fromkeys(e['family'] for e in summary))
  controllers = list(dict.fromkeys(e['controller'] for e in summary))
  rows = (
      ('d_y', 'distance along +y (m)', 1.0),
      ('died', 'Died (fraction)', None),
      ('success', 'success (fraction)', None),
      ('energy_j', 'energy (J)', 1.0),
  )
  figure, axes = plt.subplots(
      len(rows),
      len(families),
      sharex=True,
      sharey='row',
      figsize=(3.2 * len(families), 10.5),
      squeeze=False,
  )
  for column, family in enumerate(families):
    for name in controllers:
      cells = sorted(
          (
              e
              for e in summary
              if e['family'] == family and e['controller'] == name
          ),
          key=lambda e: e['difficulty'],
      )
      x = np.array([e['difficulty'] for e in cells])
      for row, (key, label, _) in enumerate(rows):
        scale = (
            1.0
            if key in ('d_y', 'energy_j')
            else np.array([1.0 / e['episodes'] for e in cells])
        )
        value = np.array([e[key] for e in cells]) * scale
        low = np.array([e[f'{key}_low'] for e in cells])
        high = np.array([e[f'{key}_high'] for e in cells])
        axis = axes[row, column]
        axis.plot(x, value, marker='o', markersize=3, label=name)
        axis.fill_between(x, low, high, alpha=0.2)
        axis.set_ylabel(label if column == 0 else '')
        axis.grid(alpha=0.3)
    axes[0, column].set_title(family)
    axes[-1, column].set_xlabel('difficulty')
  axes[0, 0].legend(fontsize=7)
  _save(figure, path)


def gait_diagram_seconds(gait_name: str) -> float:
  """How long a gait diagram of `gait_name` runs: GAIT_DIAGRAM_CYCLES of
  its cycles, s."""
  return GAIT_DIAGRAM_CYCLES * rhythm.cycle_period(
      cpg.gait(gait_name), cpg.HopfParameters()
  )


def gait_diagram(
    path: str,
    contacts: np.ndarray,
    control_timestep: float,
    title: str,
    start_s: float = 1.0,
    seconds: float | None = None,
) -> None:
  """The paper's missing Figure 3, measured: a bar per stance of each leg
  (its foot's contact sensor), legs in ring order from the top, over
  `seconds` of the episode from `start_s`, and each leg's duty factor over
  that window."""
  contacts = np.asarray(contacts, bool)
  first = min(int(round(start_s / control_timestep)), len(contacts) - 1)
  last = (
      len(contacts)
      if seconds is None
      else min(len(contacts), first + int(round(seconds / control_timestep)))
  )
  window = contacts[first:last]
  figure, axis = plt.subplots(figsize=(8, 2.8))
  end = last * control_timestep
  for row, runs in enumerate(metrics.stance_runs(window)):
    axis.broken_barh(
        [
            ((first + start) * control_timestep, length * control_timestep)
            for start, length in runs
        ],
        (row - 0.35, 0.7),
        color='0.25',
    )
    axis.text(
        end + 0.02 * (end - first * control_timestep),
        row,
        f'{window[:, row].mean():.2f}',
        va='center',
        fontsize=8,
    )
  axis.set_yticks(
      range(len(kinematics.LEG_NAMES)),
      [name.replace('_', ' ') for name in kinematics.LEG_NAMES],
  )
  axis.set_ylim(len(kinematics.LEG_NAMES) - 0.5, -0.5)
  axis.set_xlim(first * control_timestep, end)
  axis.set_xlabel('time (s); bars: stance (foot contact); right: duty factor')
  axis.set_title(title)
  _save(figure, path)
