"""Arenas: procedural rugged ground regenerated every episode, and flat ground.

Both arenas also set the physics options of the suite (see
docs/decisions/timestep.md for the measurements behind them): a pyramidal
friction cone, no no-slip iterations and the implicit-fast integrator.
"""

import abc
import math
from typing import Callable, Optional, Sequence

from dm_control import composer
from dm_control.composer import variation
from dm_control.mujoco.wrapper import mjbindings
import numpy as np
from scipy import ndimage

from hexapod_suite import arguments
from hexapod_suite import heightfield

# The CPG's nominal foot lift, k1 * sqrt(mu) of Eq. 5 with the paper's
# k1 = 0.04 and mu = 1 (m). Section 3.4: the ground varies by at most 75% of it.
NOMINAL_FOOT_LIFT = 0.04
DEFAULT_MAX_HEIGHT = 0.75 * NOMINAL_FOOT_LIFT
SAMPLE_SPACING = 0.025  # m between the samples of `Rough`.
# m between independent random heights. At the sample spacing every sample is
# independent: the rugged ground of PyBullet's random heightfields (the
# paper's simulator), which costs the pure CPG heading and sway as the paper's
# Table 2 shows. Larger values give smooth rolling bumps
# (docs/decisions/terrain-generation.md).
DEFAULT_BUMP_SIZE = SAMPLE_SPACING
# Side of the square terrain (m): the robot starts at the centre, and the
# default distance termination (6 m) ends an episode before it reaches an edge.
DEFAULT_SIZE = 16.0
_TERRAIN_DEPTH = 0.1  # m of solid below the lowest point.
_MIN_ELEVATION = 1e-6  # MuJoCo needs a positive elevation range.
FLAT_MESH_HALF_SIZE = 10.0  # m: the infinite plane, as a viewer draws it.

# Side of the smallest terrain, m: the standing robot spans 0.52 m from foot
# to foot, and needs a stride of ground on every side.
MIN_TERRAIN_SIDE = 1.0
# Side of the largest terrain, m. An hour (tasks.MAX_TIME_LIMIT) at the
# fastest the robot was ever driven (1.52 m/s, rewards.MAX_BODY_SPEED) is
# 5.5 km, inside +-10 km; float32 (the viewers' meshes) still resolves 1 mm
# there. Unbounded, samples 1e308 m apart made MuJoCo's heightfield infinite
# and crashed it (a segmentation fault).
MAX_TERRAIN_SIDE = 20_000.0
# The largest |height| of a terrain sample, m: 680 standing heights of the
# robot (0.147 m), 40 times the ladder's relief (`terrain_families`). It
# bounds what the arena computes from heights: unbounded, heights of +-1e308
# overflow the shift to the lowest sample, and MuJoCo crashes on the NaN (a
# segmentation fault).
MAX_ABS_HEIGHT = 100.0
# The highest relief a heightfield may hold, m: a terrain function's is twice
# its first draw's relief (`suite.terrain_walk`). MuJoCo keeps heights as
# float32 fractions of it: 2**-24 of it is 24 um, a 500th of the foot's radius.
MAX_ELEVATION = 4 * MAX_ABS_HEIGHT
# The most samples of a heightfield: 2049 x 2049, a square of 51.2 m at the
# default 2.5 cm (ten times the default terrain's samples). Building it costs
# 1.7 s and 0.5 GB, a reset 0.75 s (measured); unbounded, terrain_size=1e7
# asks for an exabyte.
MAX_SAMPLES = 2049**2

_ERR_BOUND = '{name} must be {bound}, got {value!r}.'
_ERR_DIFFICULTY = (
    'difficulty must be a finite number in [0, 1] (or a '
    'composer.variation of one), got {value!r}.'
)
_ERR_NO_DIFFICULTY = 'The {arena} arena has no difficulty to set.'
_ERR_NDIM = (
    'Terrain heights must be a 2-D array (rows along +y, columns '
    'along +x), got shape {shape}.'
)
_ERR_FINITE = 'Terrain heights must be finite; got {count} non-finite values.'
_ERR_HEIGHTS_TYPE = (
    'Terrain heights must be an array (nrow, ncol) of real '
    'numbers, m; numpy makes no array of this {kind}.'
)
_ERR_HEIGHTS_DTYPE = (
    'Terrain heights must be real numbers (an integer or '
    'float array), m; got dtype {dtype}.'
)
_ERR_HIGH = (
    'Terrain heights must be within +-{maximum} m '
    '(terrain.MAX_ABS_HEIGHT); got {value!r} m.'
)
_ERR_SAMPLES = (
    'A terrain of {shape} samples is {count} samples; a '
    'heightfield holds at most {maximum} (terrain.MAX_SAMPLES).'
)
_ERR_SIDE_SAMPLES = (
    'terrain_size {size!r} m at terrain_spacing {spacing!r} '
    'm is {per_side:.3g} samples a side; a heightfield holds '
    'at most {maximum} in all (terrain.MAX_SAMPLES): make '
    'terrain_size smaller or terrain_spacing larger.'
)
_ERR_LARGE = (
    'A terrain of {shape} samples {spacing} m apart is {size} m; '
    'its sides are at most {maximum} m (terrain.MAX_TERRAIN_SIDE).'
)
_ERR_SMALL = (
    'A terrain of {shape} samples {spacing} m apart is {size} m; the '
    'robot needs at least {minimum} m on each side.'
)
_SPACING_BOUND = 'a positive number of metres'
_ERR_SHAPE = (
    'This episode drew terrain heights of shape {got}; the '
    'heightfield was built for {expected}.'
)
_ERR_ELEVATION = (
    'This episode drew a terrain {got:.3f} m from lowest to '
    'highest; the heightfield holds at most {elevation:.3f} m.'
)


class _Ground(composer.Arena):
  """The common part of both arenas: physics options, light and sky."""

  def _build(self, name):
    super()._build(name=name)
    option = self._mjcf_root.option
    option.cone = 'pyramidal'
    option.noslip_iterations = 0
    option.integrator = 'implicitfast'
    self._mjcf_root.visual.headlight.set_attributes(
        ambient=(0.4, 0.4, 0.4), diffuse=(0.6, 0.6, 0.6), specular=(0, 0, 0)
    )
    self._mjcf_root.visual.map.znear = 0.005
    self._mjcf_root.asset.add(
        'texture',
        name='skybox',
        type='skybox',
        builtin='gradient',
        rgb1=(0.4, 0.6, 0.8),
        rgb2=(0, 0, 0),
        width=64,
        height=64,
    )
    self._grid = self._mjcf_root.asset.add(
        'texture',
        name='grid',
        type='2d',
        builtin='checker',
        width=256,
        height=256,
        rgb1=(0.32, 0.36, 0.40),
        rgb2=(0.26, 0.30, 0.34),
        mark='edge',
        markrgb=(0.5, 0.5, 0.5),
    )
    self._ground_material = self._mjcf_root.asset.add(
        'material',
        name='ground',
        texture=self._grid,
        texrepeat=(1, 1),
        texuniform=True,
        reflectance=0.1,
    )
    self._mjcf_root.worldbody.add(
        'light',
        name='sun',
        directional=True,
        pos=(0, 0, 4),
        dir=(0.3, 0.3, -1),
        diffuse=(0.6, 0.6, 0.6),
        castshadow=False,
    )

  def new_terrain(self, physics, random_state):
    """Puts this episode's ground into `physics`; a no-op on fixed ground."""
    del physics, random_state  # Unused.

  @property
  def difficulty(self):
    """What the next episodes' terrain difficulty is drawn from; None where
    the ground has no difficulty."""
    return None

  @difficulty.setter
  def difficulty(self, value) -> None:
    if value is not None:
      raise ValueError(_ERR_NO_DIFFICULTY.format(arena=type(self).__name__))

  @abc.abstractmethod
  def ground_height(self, xy: np.ndarray) -> np.ndarray:
    """Height (...,) of the ground surface under horizontal positions
    (..., 2)."""

  @property
  @abc.abstractmethod
  def highest_ground(self) -> float:
    """The height of this episode's highest ground, m: where nothing stands
    higher above it, no lookup is needed to know nothing is too low."""

  @property
  @abc.abstractmethod
  def ground_geoms(self):
    """The geoms the walker stands on."""

  @abc.abstractmethod
  def surface_mesh(
      self, bounds: Optional[Sequence[float]] = None
  ) -> tuple[np.ndarray, np.ndarray]:
    """This episode's ground as vertices (V, 3) and triangles (F, 3), for
    viewers; the triangles are the collider's. `bounds` (x_min, x_max,
    y_min, y_max) crops it to a rectangle."""


class Flat(_Ground):
  """An infinite plane at z = 0."""

  def _build(self, name='flat'):
    super()._build(name=name)
    self._ground_geom = self._mjcf_root.worldbody.add(
        'geom',
        name='ground',
        type='plane',
        size=(0, 0, 0.05),
        material=self._ground_material,
    )

  def ground_height(self, xy):
    return np.zeros(np.shape(xy)[:-1])

  @property
  def highest_ground(self):
    return 0.0

  def surface_mesh(self, bounds=None):
    del bounds  # Two triangles are cheap enough whole.
    return heightfield.surface_mesh(np.zeros((2, 2)), FLAT_MESH_HALF_SIZE)

  @property
  def ground_geoms(self):
    return (self._ground_geom,)


class Heightfield(_Ground):
  """A heightfield whose heights a function draws anew every episode.

  `draw(random_state, difficulty)` returns the episode's heights (nrow,
  ncol), m, rows along +y and columns along +x, centred on the robot's
  start; they are shifted so the lowest is 0 and stored relative to
  `elevation`, the highest relief the heightfield holds (MuJoCo fixes it
  when the model is compiled). The heights are rewritten in place (no MJCF
  recompilation) and re-uploaded to any render context.
  """

  # A Composer entity's `_build` is its constructor (`Entity.__init__` passes
  # its arguments on), so each arena takes its own, as `__init__` may; mypy,
  # not knowing dm_control, holds it to the base's.
  def _build(  # type: ignore[override]
      self,
      draw: Callable[[np.random.RandomState, float], np.ndarray],
      shape: tuple[int, int],
      spacing: float,
      elevation: float,
      difficulty=0.0,
      name='heightfield',
  ):
    """Builds the arena.

    Args:
      draw: f(random_state, difficulty) -> heights (nrow, ncol), m.
      shape: (nrow, ncol) of every episode's heights.
      spacing: distance between neighbouring samples, m.
      elevation: the highest relief an episode may have, m.
      difficulty: passed to `draw`: a number, or a `composer.variation`
        evaluated with the episode's random state.
      name: the arena's MJCF model name.
    """
    spacing = check_spacing(spacing, 'spacing')
    _check_grid(shape, spacing)
    if not isinstance(difficulty, variation.Variation):
      check_difficulty(difficulty)
    elevation = arguments.checked_real(
        elevation,
        'elevation',
        f'non-negative, at most {MAX_ELEVATION} m (terrain.MAX_ELEVATION)',
        lambda value: 0 <= value <= MAX_ELEVATION,
    )
    super()._build(name=name)
    self._draw = draw
    self._built_difficulty = difficulty
    self.difficulty = difficulty
    self._spacing = spacing
    self._elevation = max(elevation, _MIN_ELEVATION)
    self._half_extents = (np.array(shape[::-1], float) - 1) * spacing / 2
    self._hfield = self._mjcf_root.asset.add(
        'hfield',
        name='terrain',
        nrow=shape[0],
        ncol=shape[1],
        size=(*self._half_extents, self._elevation, _TERRAIN_DEPTH),
    )
    self._ground_geom = self._mjcf_root.worldbody.add(
        'geom',
        name='terrain',
        type='hfield',
        hfield=self._hfield,
        rgba=(0.45, 0.42, 0.36, 1),
    )
    self._heights = np.zeros(shape)
    self._highest = 0.0
    self._episode_difficulty = 0.0
    self._drawn_this_episode = False

  @property
  def heights(self) -> np.ndarray:
    """(nrow, ncol) ground heights of this episode, m; rows run along +y."""
    return self._heights

  @property
  def half_extents(self) -> np.ndarray:
    """Half the terrain's size along x and y (2,), m."""
    return self._half_extents.copy()

  @property
  def spacing(self) -> float:
    return self._spacing

  @property
  def difficulty(self):
    """What the next episodes' difficulty is drawn from. A curriculum sets
    it between episodes; None restores the one the arena was built with."""
    return self._difficulty

  @difficulty.setter
  def difficulty(self, value) -> None:
    if value is None:
      value = self._built_difficulty
    if not isinstance(value, variation.Variation):
      value = check_difficulty(value)
    self._difficulty = value

  @property
  def episode_difficulty(self) -> float:
    """The difficulty this episode's terrain was drawn at."""
    return self._episode_difficulty

  def new_terrain(self, physics, random_state):
    """Draws this episode's terrain and writes it into `physics`.

    A task that needs the terrain while placing the walker calls this from
    its own `initialize_episode`; otherwise the arena calls it itself.
    """
    difficulty = check_difficulty(
        variation.evaluate(self._difficulty, random_state=random_state)
    )
    heights = check_heights(self._draw(random_state, difficulty), self._spacing)
    if heights.shape != self._heights.shape:
      raise ValueError(
          _ERR_SHAPE.format(got=heights.shape, expected=self._heights.shape)
      )
    heights = heights - heights.min()
    self._highest = float(heights.max())
    if self._highest > self._elevation:
      raise ValueError(
          _ERR_ELEVATION.format(got=self._highest, elevation=self._elevation)
      )
    self._heights = heights
    self._episode_difficulty = difficulty
    hfield = physics.bind(self._hfield)
    physics.model.hfield_data[hfield.adr : hfield.adr + heights.size] = (
        heights.ravel() / hfield.size[2]
    )
    # Only an existing render context is refreshed. dm_control has no public
    # way to ask whether there is one: `physics.contexts` makes one (and
    # needs a GL backend), so `if physics.contexts` would always upload.
    if physics._contexts:  # noqa: SLF001
      with physics.contexts.gl.make_current() as ctx:
        ctx.call(
            mjbindings.mjlib.mjr_uploadHField,
            physics.model.ptr,
            physics.contexts.mujoco.ptr,
            hfield.element_id,
        )
    self._drawn_this_episode = True

  def initialize_episode(self, physics, random_state):
    if not self._drawn_this_episode:
      self.new_terrain(physics, random_state)
    self._drawn_this_episode = False

  def ground_height(self, xy):
    return heightfield.surface_height(self._heights, self._half_extents, xy)

  @property
  def highest_ground(self):
    return self._highest

  def surface_mesh(self, bounds=None):
    return heightfield.surface_mesh(self._heights, self._half_extents, bounds)

  @property
  def ground_geoms(self):
    return (self._ground_geom,)


class Rough(Heightfield):
  """A square of random bumps, new every episode: the paper's ground.

  The heights of one episode are drawn from the episode's `random_state`, so
  a seed fixes the terrain.
  """

  def _build(
      self,
      name='rough',
      max_height=DEFAULT_MAX_HEIGHT,
      bump_size=DEFAULT_BUMP_SIZE,
      size=DEFAULT_SIZE,
  ):
    """Builds the arena.

    Args:
      name: the arena's MJCF model name.
      max_height: peak-to-trough height variation of the ground, m (>= 0).
      bump_size: horizontal distance between independent heights, m (> 0);
        the surface between them is a cubic spline.
      size: side of the square terrain, m (> bump_size).
    """
    max_height = arguments.checked_real(
        max_height,
        'max_height',
        f'non-negative, at most {MAX_ABS_HEIGHT} m (terrain.MAX_ABS_HEIGHT)',
        lambda value: 0 <= value <= MAX_ABS_HEIGHT,
    )
    bump_size = arguments.checked_real(
        bump_size, 'bump_size', 'positive, m', lambda value: value > 0
    )
    samples, _ = grid_shape(size, SAMPLE_SPACING, 'size')
    _check(size > bump_size, 'size', 'larger than bump_size', size)
    # The independent heights are a grid too (`rough_heights`).
    _check(
        size / bump_size <= _MAX_SIDE - 1,
        'bump_size',
        f'at least size / {_MAX_SIDE - 1} (terrain.MAX_SAMPLES)',
        bump_size,
    )
    self._max_height = max_height
    self._bump_size = bump_size

    def draw(random_state, difficulty):
      del difficulty  # Unused: the paper's ground has one setting.
      return rough_heights(
          random_state,
          (samples, samples),
          size,
          self._bump_size,
          self._max_height,
      )

    super()._build(
        draw,
        (samples, samples),
        spacing=size / (samples - 1),
        elevation=max_height,
        name=name,
    )

  @property
  def max_height(self) -> float:
    return self._max_height

  @property
  def half_size(self) -> float:
    """Half the square's side, m."""
    return float(self._half_extents[0])


def rough_heights(
    random_state: np.random.RandomState,
    shape: tuple[int, int],
    size: float,
    bump_size: float,
    max_height: float,
) -> np.ndarray:
  """Smooth random heights (nrow, ncol) spanning exactly [0, max_height].

  Independent uniform heights every `bump_size` metres are interpolated by a
  cubic spline onto the heightfield grid of side `size`. With a height at
  every sample (the default) the spline is the heights themselves, and the
  zoom, which would return them unchanged, is skipped.
  """
  knots = int(np.ceil(size / bump_size)) + 1
  fine = random_state.uniform(0.0, 1.0, size=(knots, knots))
  if fine.shape != tuple(shape):
    fine = ndimage.zoom(
        fine,
        (shape[0] / knots, shape[1] / knots),
        order=3,
        mode='nearest',
        grid_mode=True,
    )
  low = fine.min()
  span = fine.max() - low
  fine -= low
  fine /= span
  fine *= max_height
  return fine


def check_difficulty(difficulty) -> float:
  """`difficulty` as a float; ValueError unless it is a real number (not a
  bool or a string), finite and in [0, 1]."""
  value = arguments.real_or_none(difficulty)
  if value is None or not (math.isfinite(value) and 0.0 <= value <= 1.0):
    raise ValueError(_ERR_DIFFICULTY.format(value=difficulty))
  return value


def check_spacing(spacing, name: str = 'terrain_spacing') -> float:
  """`spacing` as a float; TypeError or ValueError unless it is a finite
  positive number (m between samples)."""
  return arguments.checked_real(
      spacing, name, _SPACING_BOUND, lambda value: value > 0
  )


def grid_shape(size, spacing, name: str = 'terrain_size') -> tuple[int, int]:
  """(n, n): the samples `spacing` m apart of a square terrain of side
  `size` m. ValueError (TypeError for a non-number) naming `name` unless it
  is between `MIN_TERRAIN_SIDE` and `MAX_TERRAIN_SIDE` and its grid at most
  `MAX_SAMPLES`."""
  spacing = check_spacing(spacing)
  size = arguments.checked_real(
      size,
      name,
      f'a number of metres in [{MIN_TERRAIN_SIDE}, '
      f'{MAX_TERRAIN_SIDE:g}] (terrain.MAX_TERRAIN_SIDE)',
      lambda value: MIN_TERRAIN_SIDE <= value <= MAX_TERRAIN_SIDE,
  )
  per_side = size / spacing  # May overflow to inf: compared before int().
  if not per_side <= _MAX_SIDE - 1:
    raise ValueError(
        _ERR_SIDE_SAMPLES.format(
            size=size,
            spacing=spacing,
            per_side=per_side + 1,
            maximum=MAX_SAMPLES,
        )
    )
  samples = int(round(per_side)) + 1
  _check_grid((samples, samples), spacing)
  return samples, samples


def check_heights(heights, spacing) -> np.ndarray:
  """`heights` as a float array (nrow, ncol), m, if they can be the ground.

  TypeError unless an array of real numbers (not bools, complex numbers,
  objects or strings); ValueError unless 2-D, finite, within
  +-`MAX_ABS_HEIGHT`, of at most `MAX_SAMPLES` samples `spacing` > 0 m apart
  and between `MIN_TERRAIN_SIDE` and `MAX_TERRAIN_SIDE` on each side.
  """
  spacing = check_spacing(spacing)
  try:
    array = np.asarray(heights)
  except (TypeError, ValueError):  # A ragged list, for one.
    raise TypeError(
        _ERR_HEIGHTS_TYPE.format(kind=type(heights).__name__)
    ) from None
  if array.dtype.kind not in 'iuf':
    raise TypeError(_ERR_HEIGHTS_DTYPE.format(dtype=array.dtype))
  if array.ndim != 2:
    raise ValueError(_ERR_NDIM.format(shape=array.shape))
  _check_grid(array.shape, spacing)
  array = np.asarray(array, float)
  finite = np.isfinite(array)
  if not finite.all():
    raise ValueError(_ERR_FINITE.format(count=int(array.size - finite.sum())))
  highest = np.abs(array).max()
  if highest > MAX_ABS_HEIGHT:
    raise ValueError(
        _ERR_HIGH.format(maximum=MAX_ABS_HEIGHT, value=float(highest))
    )
  return array


# Samples of a square of `MAX_SAMPLES`.
_MAX_SIDE = math.isqrt(MAX_SAMPLES)


def _check_grid(shape, spacing: float) -> None:
  """ValueError unless (nrow, ncol) samples `spacing` m apart are at least
  `MIN_TERRAIN_SIDE` and at most `MAX_TERRAIN_SIDE` on each side, and at
  most `MAX_SAMPLES`."""
  with np.errstate(over='ignore'):  # An infinite size is refused.
    size = (np.array(shape, float) - 1) * spacing
  if size.min() < MIN_TERRAIN_SIDE:
    raise ValueError(
        _ERR_SMALL.format(
            shape=tuple(shape),
            spacing=spacing,
            size=tuple(size.round(3).tolist()),
            minimum=MIN_TERRAIN_SIDE,
        )
    )
  if size.max() > MAX_TERRAIN_SIDE:
    raise ValueError(
        _ERR_LARGE.format(
            shape=tuple(shape),
            spacing=spacing,
            size=tuple(size.tolist()),
            maximum=MAX_TERRAIN_SIDE,
        )
    )
  count = math.prod(shape)
  if count > MAX_SAMPLES:
    raise ValueError(
        _ERR_SAMPLES.format(
            shape=tuple(shape), count=count, maximum=MAX_SAMPLES
        )
    )


def _check(condition, name, bound, value):
  if not condition:
    raise ValueError(_ERR_BOUND.format(name=name, bound=bound, value=value))
