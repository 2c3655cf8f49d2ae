"""The `--terrain --difficulty` flags of `train`, `evaluate`, `record` and
`explore`: a family of `terrain_walk` and its difficulty.

Defined on import; import it only from a binary (absl flags are global).
"""

from typing import Optional

from absl import flags

from hexapod_suite import terrain_families

TERRAIN = flags.DEFINE_enum(
    'terrain', None, sorted(terrain_families.FAMILIES),
    'Terrain family of the terrain_walk task (overrides --task).')
DIFFICULTY = flags.DEFINE_float(
    'difficulty', 0.5, 'Terrain difficulty in [0, 1] (with --terrain).',
    lower_bound=0, upper_bound=1)


def task(default: str) -> str:
  """terrain_walk with --terrain, else `default` (the --task flag)."""
  return 'terrain_walk' if TERRAIN.value else default


def task_kwargs() -> dict:
  """The family and difficulty for the task, or nothing without --terrain."""
  if not TERRAIN.value:
    return {}
  return {'terrain': TERRAIN.value, 'difficulty': DIFFICULTY.value}


def difficulty() -> Optional[float]:
  """The episodes' difficulty with --terrain, else None (the task's own)."""
  return DIFFICULTY.value if TERRAIN.value else None
