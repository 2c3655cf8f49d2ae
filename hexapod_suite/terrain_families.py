"""Terrain families, each scaled by one difficulty in [0, 1] in the robot's
units.

A family is a function `heights(random_state, difficulty, shape, spacing)`
returning ground heights (nrow, ncol), m, rows along +y and columns along +x,
the robot starting at the centre. Its size at a difficulty is one named
function of the difficulty (`rugged_relief`, `block_height`, `stair_riser`,
`slope_grade`, `slope_noise`), in units of the robot: the CPG's 0.04 m foot
lift and its 0.147 m standing height. docs/terrain.md has the table of metres
and degrees, and the calibration that chose the scales' ends: difficulty 0 is
nearly flat, 1 is past what any shipped controller walks across.
"""

import functools
from typing import Callable, Optional

import numpy as np

from hexapod_suite import terrain

FOOT_LIFT = terrain.NOMINAL_FOOT_LIFT  # m, k1 of Eq. 5.
STANDING_HEIGHT = 0.147  # m, torso above the feet (Section 4.1).
SPACING = 0.025  # m between samples, the rugged default's.
SIZE = terrain.DEFAULT_SIZE  # m, side of the square terrain.
# Highest relief of any family's terrain, m: the heightfield is compiled with
# it. Slopes and stairs alternate up and down, mixed tiles turn a rise back
# toward the start's level, so no draw comes near it (checked every episode).
ELEVATION = 2.5

# Blocks of the `steps` family: sides uniform in this range, m: from about a
# foot's step to the body's length, so a leg meets an edge every few strides.
_BLOCK_SIDES = (0.2, 0.6)
# m: about the body's foot-to-foot length along +y; with the tallest riser
# the flight's mean incline is 16 degrees, inside the 20-degree roll limit.
_TREAD = 0.35
_STEPS_PER_FLIGHT = (3, 8)  # Inclusive range.
_LANDING = (0.5, 1.0)  # m.
# m either side of the start kept level on stairs and slopes: the robot is
# placed level, and a start across a riser or an incline drops it onto the
# ground tilted.
_START_PAD = 0.5
_SLOPE_RUN = (1.0, 2.5)  # m of one incline.
_TILE_LENGTH = (1.5, 2.5)  # m of one family's tile in `mixed`.

_ERR_FAMILY = 'Unknown terrain family {name!r}; valid: {valid}.'


def rugged_relief(difficulty: float) -> float:
  """Peak-to-trough height of `rugged`, m: a quarter of the foot lift at 0,
  3.5 lifts at 1 (the pure CPG tripod is stuck from about 2.2)."""
  return FOOT_LIFT * (0.25 + 3.25 * difficulty)


def block_height(difficulty: float) -> float:
  """The tallest block of `steps` above the lowest, m: 0.25 to 3 lifts."""
  return FOOT_LIFT * (0.25 + 2.75 * difficulty)


def stair_riser(difficulty: float) -> float:
  """One stair's rise, m: 0.1 to 2.5 lifts (0.004 to 0.1 m); legged_gym's
  0.05-0.23 m for a robot of twice this one's standing height."""
  return FOOT_LIFT * (0.1 + 2.4 * difficulty)


def slope_grade(difficulty: float) -> float:
  """Rise over run of an incline of `slopes`: 0 to 0.25 (14 degrees, 6 inside
  the 20-degree roll and pitch limits, so that standing on the steepest
  incline is not yet a failure; legged_gym's 0.4 would be)."""
  return 0.25 * difficulty


def slope_noise(difficulty: float) -> float:
  """Peak-to-trough height of the rugged noise on `slopes`, m: 0.1 to 0.5
  lifts."""
  return FOOT_LIFT * (0.1 + 0.4 * difficulty)


def rugged(
    random_state: np.random.RandomState,
    difficulty: float,
    shape: tuple[int, int],
    spacing: float,
) -> np.ndarray:
  """Independent uniform heights at every sample (the paper's ground)."""
  return _noise(random_state, shape, rugged_relief(difficulty))


def steps(
    random_state: np.random.RandomState,
    difficulty: float,
    shape: tuple[int, int],
    spacing: float,
) -> np.ndarray:
  """Rectangular blocks and platforms, each at a uniform random height."""
  rows = _pieces(random_state, shape[0], _BLOCK_SIDES, spacing)
  cols = _pieces(random_state, shape[1], _BLOCK_SIDES, spacing)
  levels = random_state.uniform(
      0.0, block_height(difficulty), size=(rows.max() + 1, cols.max() + 1)
  )
  return levels[rows[:, None], cols[None, :]]


def stairs(
    random_state: np.random.RandomState,
    difficulty: float,
    shape: tuple[int, int],
    spacing: float,
) -> np.ndarray:
  """Flights of stairs along +y, alternately up and down, with landings; the
  robot starts on a landing."""
  riser = stair_riser(difficulty)
  tread = max(1, int(round(_TREAD / spacing)))
  pad = int(round(_START_PAD / spacing))
  centre = shape[0] // 2
  ahead = _stair_profile(
      random_state, shape[0] - centre, riser, tread, pad, spacing
  )
  behind = _stair_profile(random_state, centre + 1, riser, tread, pad, spacing)
  column = np.concatenate([behind[:0:-1], ahead])
  return np.repeat(column[:, None], shape[1], axis=1)


def _stair_profile(
    random_state, samples, riser, tread, pad, spacing
) -> np.ndarray:
  """`samples` heights from a landing of `pad` samples outwards: flights of
  random length, alternately up and down (the first either way), separated
  by landings."""
  profile = [0.0] * pad
  level, direction = 0.0, random_state.choice((-1.0, 1.0))
  while len(profile) < samples:
    for _ in range(
        random_state.randint(_STEPS_PER_FLIGHT[0], _STEPS_PER_FLIGHT[1] + 1)
    ):
      level += direction * riser
      profile += [level] * tread
    direction = -direction
    profile += [level] * int(round(random_state.uniform(*_LANDING) / spacing))
  return np.array(profile[:samples])


def slopes(
    random_state: np.random.RandomState,
    difficulty: float,
    shape: tuple[int, int],
    spacing: float,
) -> np.ndarray:
  """Inclines along +y, alternately up and down, with rugged noise on top;
  the robot starts on a level stretch."""
  grade = slope_grade(difficulty)
  pieces = _pieces(random_state, shape[0], _SLOPE_RUN, spacing)
  direction = random_state.choice((-1.0, 1.0)) * (-1.0) ** pieces
  rows = np.arange(shape[0])
  direction[np.abs(rows - shape[0] // 2) * spacing < _START_PAD] = 0.0
  column = np.concatenate([[0.0], np.cumsum(direction[1:] * grade * spacing)])
  noise = _noise(random_state, shape, slope_noise(difficulty))
  return column[:, None] + noise


def mixed(
    random_state: np.random.RandomState,
    difficulty: float,
    shape: tuple[int, int],
    spacing: float,
) -> np.ndarray:
  """Tiles of the other families in sequence along +y, joined at the level
  where the previous tile ends; a tile that would climb further from the
  start's level is turned upside down (stairs up become stairs down)."""
  names = sorted(set(FAMILIES) - {'mixed'})
  tiles = _pieces(random_state, shape[0], _TILE_LENGTH, spacing)
  kinds = random_state.randint(len(names), size=tiles.max() + 1)
  drawn = {
      name: FAMILIES[name](random_state, difficulty, shape, spacing)
      for name in names
  }
  heights = np.empty(shape)
  level = 0.0
  for tile, kind in enumerate(kinds):
    rows = tiles == tile
    piece = drawn[names[kind]][rows]
    rise = piece[-1].mean() - piece[0].mean()
    if abs(level + rise) > abs(level - rise):
      piece = -piece
    piece = piece - piece[0].mean() + level
    heights[rows] = piece
    level = piece[-1].mean()
  return heights


def _noise(random_state, shape, relief) -> np.ndarray:
  """Independent uniform heights at every sample, spanning exactly
  [0, relief]."""
  values = random_state.uniform(0.0, 1.0, size=shape)
  values -= values.min()
  values *= relief / values.max()
  return values


def _pieces(
    random_state, samples: int, lengths: tuple[float, float], spacing: float
) -> np.ndarray:
  """Which piece (0, 1, ...) each of `samples` belongs to, pieces of random
  lengths uniform in `lengths` (m) laid end to end."""
  bounds = []
  total = 0
  while total < samples:
    total += max(1, int(round(random_state.uniform(*lengths) / spacing)))
    bounds.append(total)
  return np.searchsorted(np.array(bounds), np.arange(samples), side='right')


FAMILIES: dict[str, Callable] = {
    'rugged': rugged,
    'steps': steps,
    'stairs': stairs,
    'slopes': slopes,
    'mixed': mixed,
}


def family(name: str) -> Callable:
  """The height function of family `name`; ValueError names the valid ones."""
  if name not in FAMILIES:
    raise ValueError(_ERR_FAMILY.format(name=name, valid=sorted(FAMILIES)))
  return FAMILIES[name]


def draw_function(
    name: str, shape: Optional[tuple[int, int]] = None, spacing: float = SPACING
):
  """`f(random_state, difficulty) -> heights` of family `name` on a grid of
  `shape` (default: the suite's square of side `SIZE`)."""
  if shape is None:
    samples = int(round(SIZE / spacing)) + 1
    shape = (samples, samples)
  return functools.partial(family(name), shape=shape, spacing=spacing)


def scales(difficulty: float) -> dict[str, float]:
  """Each family's size at `difficulty`, in metres and degrees."""
  return {
      'rugged relief m': rugged_relief(difficulty),
      'steps block height m': block_height(difficulty),
      'stairs riser m': stair_riser(difficulty),
      'slopes grade deg': float(np.degrees(np.arctan(slope_grade(difficulty)))),
      'slopes noise m': slope_noise(difficulty),
  }
