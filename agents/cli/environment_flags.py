"""The flags that choose the environment, defined once for every binary:
`--task --gait`, `--terrain --difficulty` (a family of `terrain_walk` and
its difficulty, which override --task), `--gait_schedule`, and `--damage
--damage_reflex`.

Defined on import; import it only from a binary (absl flags are global).
"""

import json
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


DAMAGE = flags.DEFINE_string(
    'damage',
    None,
    'Legs damaged in every episode, as the damage task keyword in JSON, '
    'e.g. \'{"leg": "right_middle", "kind": "passive", "at": 5}\'.',
)
DAMAGE_REFLEX = flags.DEFINE_bool(
    'damage_reflex',
    False,
    'The damage reflex: a lost or passive leg found moves the CPG to a gait '
    'for five legs (a policy trained with it walks with it anyway).',
)


def damage():
  """--damage read from JSON (None without it); ValueError if it is not."""
  if DAMAGE.value is None:
    return None
  try:
    return json.loads(DAMAGE.value)
  except json.JSONDecodeError as error:
    raise ValueError(f'--damage is not JSON: {error}.') from None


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
  """The family and difficulty for the task (with --terrain), the gait
  schedule (with --gait_schedule), the damage and the reflex."""
  kwargs = {}
  if TERRAIN.value:
    kwargs.update(terrain=TERRAIN.value, difficulty=DIFFICULTY.value)
  if GAIT_SCHEDULE.value:
    kwargs['gait_schedule'] = gait_schedule()
  if DAMAGE.value is not None:
    kwargs['damage'] = damage()
  if DAMAGE_REFLEX.value:
    kwargs['damage_reflex'] = True
  return kwargs


def difficulty() -> Optional[float]:
  """The episodes' difficulty with --terrain, else None (the task's own)."""
  return DIFFICULTY.value if TERRAIN.value else None
