"""The flags that choose the environment, defined once for every binary:
`--task --gait`, `--terrain --difficulty` (a family of `terrain_walk` and
its difficulty, which override --task), and `--gait_schedule`.

Defined on import; import it only from a binary (absl flags are global).
"""

from typing import Optional

from absl import flags

from agents.cli import finite_flags
from hexapod_suite import cpg
from hexapod_suite import suite
from hexapod_suite import terrain_families

TASK = flags.DEFINE_enum(
    'task', 'rough_walk', sorted(name for _, name in suite.ALL_TASKS), 'Task.'
)
GAIT = flags.DEFINE_enum(
    'gait',
    'tripod',
    sorted(cpg.GAITS),
    'Gait of the CPG: the pure CPG controller walks it and a new policy '
    'trains on it; a trained policy walks its own.',
)

TERRAIN = flags.DEFINE_enum(
    'terrain',
    None,
    sorted(terrain_families.FAMILIES),
    'Terrain family of the terrain_walk task (overrides --task).',
)
GAIT_SCHEDULE = flags.DEFINE_list(
    'gait_schedule',
    [],
    'Gait changes within every episode, as time:gait '
    "pairs in seconds, e.g. '5:wave,10:tripod' (record, explore, demo).",
)
DIFFICULTY = finite_flags.define(
    'difficulty',
    0.5,
    'Terrain difficulty in [0, 1] (with --terrain).',
    lower_bound=0,
    upper_bound=1,
)


def task() -> str:
  """terrain_walk with --terrain, else --task."""
  return 'terrain_walk' if TERRAIN.value else TASK.value


def gait_schedule() -> tuple[tuple[float, str], ...]:
  """--gait_schedule as (time s, gait) pairs; ValueError naming a bad one
  (the environment checks the order and the gaits)."""
  pairs = []
  for entry in GAIT_SCHEDULE.value:
    time, _, name = entry.partition(':')
    try:
      pairs.append((float(time), name))
    except ValueError:
      raise ValueError(
          f'--gait_schedule entry {entry!r} is not time:gait, ' "e.g. '5:wave'."
      ) from None
  return tuple(pairs)


def task_kwargs() -> dict:
  """The family and difficulty for the task (with --terrain), and the gait
  schedule (with --gait_schedule)."""
  kwargs = {}
  if TERRAIN.value:
    kwargs.update(terrain=TERRAIN.value, difficulty=DIFFICULTY.value)
  if GAIT_SCHEDULE.value:
    kwargs['gait_schedule'] = gait_schedule()
  return kwargs


def difficulty() -> Optional[float]:
  """The episodes' difficulty with --terrain, else None (the task's own)."""
  return DIFFICULTY.value if TERRAIN.value else None
