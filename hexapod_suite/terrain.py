"""Arenas: procedural rugged ground regenerated every episode, and flat ground.

Both arenas also set the physics options of the suite (see WORKSPACE.md for
the measurements behind them): a pyramidal friction cone, no no-slip
iterations and the implicit-fast integrator.
"""

import abc
import functools
from typing import Optional, Sequence

from dm_control import composer
from dm_control.mujoco.wrapper import mjbindings
import numpy as np
from scipy import ndimage

# The CPG's nominal foot lift, k1 * sqrt(mu) of Eq. 5 with the paper's
# k1 = 0.04 and mu = 1 (m). Section 3.4: the ground varies by at most 75% of it.
NOMINAL_FOOT_LIFT = 0.04
DEFAULT_MAX_HEIGHT = 0.75 * NOMINAL_FOOT_LIFT
_SAMPLE_SPACING = 0.025  # m between heightfield samples.
# m between independent random heights. At the sample spacing every sample is
# independent: the rugged ground of PyBullet's random heightfields (the
# paper's simulator), which costs the pure CPG heading and sway as the paper's
# Table 2 shows. Larger values give smooth rolling bumps (WORKSPACE.md).
DEFAULT_BUMP_SIZE = _SAMPLE_SPACING
# Side of the square terrain (m): the robot starts at the centre, and the
# default distance termination (6 m) ends an episode before it reaches an edge.
DEFAULT_SIZE = 16.0
_TERRAIN_DEPTH = 0.1  # m of solid below the lowest point.
_MIN_ELEVATION = 1e-6  # MuJoCo needs a positive elevation range.
FLAT_MESH_HALF_SIZE = 10.0  # m: the infinite plane, as a viewer draws it.

_ERR_NEGATIVE = '{name} must be {bound}, got {value!r}.'


class _Ground(composer.Arena):
  """The common part of both arenas: physics options, light and sky."""

  def _build(self, name):
    super()._build(name=name)
    option = self._mjcf_root.option
    option.cone = 'pyramidal'
    option.noslip_iterations = 0
    option.integrator = 'implicitfast'
    self._mjcf_root.visual.headlight.set_attributes(
        ambient=(0.4, 0.4, 0.4), diffuse=(0.6, 0.6, 0.6), specular=(0, 0, 0))
    self._mjcf_root.visual.map.znear = 0.005
    self._mjcf_root.asset.add(
        'texture', name='skybox', type='skybox', builtin='gradient',
        rgb1=(0.4, 0.6, 0.8), rgb2=(0, 0, 0), width=64, height=64)
    self._grid = self._mjcf_root.asset.add(
        'texture', name='grid', type='2d', builtin='checker', width=256,
        height=256, rgb1=(0.32, 0.36, 0.40), rgb2=(0.26, 0.30, 0.34),
        mark='edge', markrgb=(0.5, 0.5, 0.5))
    self._ground_material = self._mjcf_root.asset.add(
        'material', name='ground', texture=self._grid, texrepeat=(1, 1),
        texuniform=True, reflectance=0.1)
    self._mjcf_root.worldbody.add(
        'light', name='sun', directional=True, pos=(0, 0, 4),
        dir=(0.3, 0.3, -1), diffuse=(0.6, 0.6, 0.6), castshadow=False)

  def new_terrain(self, physics, random_state):
    """Puts this episode's ground into `physics`; a no-op on fixed ground."""
    del physics, random_state  # Unused.

  @abc.abstractmethod
  def ground_height(self, xy: np.ndarray) -> np.ndarray:
    """Height (...,) of the ground surface under horizontal positions (..., 2)."""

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
  def surface_mesh(self, bounds: Optional[Sequence[float]] = None
                   ) -> tuple[np.ndarray, np.ndarray]:
    """This episode's ground as vertices (V, 3) and triangles (F, 3), for
    viewers; the triangles are the collider's. `bounds` (x_min, x_max,
    y_min, y_max) crops it to a rectangle."""


class Flat(_Ground):
  """An infinite plane at z = 0."""

  def _build(self, name='flat'):
    super()._build(name=name)
    self._ground_geom = self._mjcf_root.worldbody.add(
        'geom', name='ground', type='plane', size=(0, 0, 0.05),
        material=self._ground_material)

  def ground_height(self, xy):
    return np.zeros(np.shape(xy)[:-1])

  @property
  def highest_ground(self):
    return 0.0

  def surface_mesh(self, bounds=None):
    del bounds  # Two triangles are cheap enough whole.
    return heightfield_mesh(np.zeros((2, 2)), FLAT_MESH_HALF_SIZE)

  @property
  def ground_geoms(self):
    return (self._ground_geom,)


class Rough(_Ground):
  """A square of smooth random bumps, new every episode.

  The heights of one episode are drawn from the episode's `random_state`, so
  a seed fixes the terrain. The heightfield is rewritten in place (no MJCF
  recompilation) and re-uploaded to any render context.
  """

  def _build(self, name='rough', max_height=DEFAULT_MAX_HEIGHT,
             bump_size=DEFAULT_BUMP_SIZE, size=DEFAULT_SIZE):
    """Builds the arena.

    Args:
      name: the arena's MJCF model name.
      max_height: peak-to-trough height variation of the ground, m (>= 0).
      bump_size: horizontal distance between independent heights, m (> 0);
        the surface between them is a cubic spline.
      size: side of the square terrain, m (> bump_size).
    """
    _check(max_height >= 0, 'max_height', 'non-negative', max_height)
    _check(bump_size > 0, 'bump_size', 'positive', bump_size)
    _check(size > bump_size, 'size', 'larger than bump_size', size)
    super()._build(name=name)
    self._max_height = float(max_height)
    self._bump_size = float(bump_size)
    self._half_size = size / 2
    samples = int(round(size / _SAMPLE_SPACING)) + 1
    self._hfield = self._mjcf_root.asset.add(
        'hfield', name='terrain', nrow=samples, ncol=samples,
        size=(self._half_size, self._half_size,
              max(self._max_height, _MIN_ELEVATION), _TERRAIN_DEPTH))
    self._ground_geom = self._mjcf_root.worldbody.add(
        'geom', name='terrain', type='hfield', hfield=self._hfield,
        rgba=(0.45, 0.42, 0.36, 1))
    self._heights = np.zeros((samples, samples))
    self._highest = 0.0
    self._drawn_this_episode = False

  @property
  def max_height(self) -> float:
    return self._max_height

  @property
  def heights(self) -> np.ndarray:
    """(nrow, ncol) ground heights of this episode, m; rows run along +y."""
    return self._heights

  @property
  def half_size(self) -> float:
    return self._half_size

  def new_terrain(self, physics, random_state):
    """Draws this episode's terrain and writes it into `physics`.

    A task that needs the terrain while placing the walker calls this from
    its own `initialize_episode`; otherwise the arena calls it itself.
    """
    self._heights = rough_heights(random_state, self._heights.shape,
                                  2 * self._half_size, self._bump_size,
                                  self._max_height)
    self._highest = float(self._heights.max())
    hfield = physics.bind(self._hfield)
    physics.model.hfield_data[hfield.adr:hfield.adr + self._heights.size] = (
        self._heights.ravel() / hfield.size[2])
    # `physics.contexts` would create a GL context; only refresh an existing one.
    if getattr(physics, '_contexts', None):
      with physics.contexts.gl.make_current() as ctx:
        ctx.call(mjbindings.mjlib.mjr_uploadHField, physics.model.ptr,
                 physics.contexts.mujoco.ptr, hfield.element_id)
    self._drawn_this_episode = True

  def initialize_episode(self, physics, random_state):
    if not self._drawn_this_episode:
      self.new_terrain(physics, random_state)
    self._drawn_this_episode = False

  def ground_height(self, xy):
    return heightfield_height(self._heights, self._half_size, xy)

  @property
  def highest_ground(self):
    return self._highest

  def surface_mesh(self, bounds=None):
    return heightfield_mesh(self._heights, self._half_size, bounds)

  @property
  def ground_geoms(self):
    return (self._ground_geom,)


def rough_heights(random_state: np.random.RandomState, shape: tuple[int, int],
                  size: float, bump_size: float,
                  max_height: float) -> np.ndarray:
  """Smooth random heights (nrow, ncol) spanning exactly [0, max_height].

  Independent uniform heights every `bump_size` metres are interpolated by a
  cubic spline onto the heightfield grid of side `size`. With a height at
  every sample (the default) the spline is the heights themselves, and the
  zoom, which would return them unchanged, is skipped.
  """
  knots = int(np.ceil(size / bump_size)) + 1
  fine = random_state.uniform(0.0, 1.0, size=(knots, knots))
  if fine.shape != tuple(shape):
    fine = ndimage.zoom(fine, (shape[0] / knots, shape[1] / knots), order=3,
                        mode='nearest', grid_mode=True)
  low = fine.min()
  span = fine.max() - low
  fine -= low
  fine /= span
  fine *= max_height
  return fine


def heightfield_height(heights: np.ndarray, half_size: float,
                       xy: np.ndarray) -> np.ndarray:
  """Surface height (...,) of a centred square heightfield at (..., 2).

  Interpolates on the same triangles as MuJoCo's collider (each cell split
  along its (0, 0)-(1, 1) diagonal). Points off the terrain take the height of
  the nearest edge. `heights` is (nrow, ncol), or (..., nrow, ncol) with one
  terrain per point (a batch of simulations).
  """
  nrow, ncol = heights.shape[-2:]
  last = np.array([ncol - 1, nrow - 1])
  # Grid coordinates (column, row) of each point, on the terrain.
  grid = np.minimum(np.maximum(
      (np.asarray(xy, float) + half_size) / (2 * half_size) * last, 0), last)
  cell = np.minimum(grid.astype(int), last - 1)
  within = grid - cell
  u, v = within[..., 0], within[..., 1]
  # The cell's corners (0, 0), (1, 0), (0, 1), (1, 1) in one gather.
  corners = _sample(heights, cell[..., 1:] + _CORNER_ROWS,
                    cell[..., :1] + _CORNER_COLS)
  h00, h10, h01, h11 = (corners[..., i] for i in range(4))
  lower = h00 + u * (h10 - h00) + v * (h11 - h10)
  upper = h00 + v * (h01 - h00) + u * (h11 - h01)
  return np.where(u >= v, lower, upper)


_CORNER_ROWS = np.array([0, 0, 1, 1])
_CORNER_COLS = np.array([0, 1, 0, 1])


def _sample(heights: np.ndarray, row: np.ndarray, col: np.ndarray):
  """heights at (row, col) (..., k); one terrain, or one per point."""
  nrow, ncol = heights.shape[-2:]
  if heights.ndim == 2:
    return heights[row, col]
  terrain = np.arange(heights.size // (nrow * ncol)).reshape(
      heights.shape[:-2] + (1,))
  return heights.reshape(-1)[(terrain * nrow + row) * ncol + col]


def heightfield_mesh(heights: np.ndarray, half_size: float,
                     bounds: Optional[Sequence[float]] = None
                     ) -> tuple[np.ndarray, np.ndarray]:
  """Vertices (V, 3) and triangles of a centred square heightfield.

  Each cell is split along its (0, 0)-(1, 1) diagonal, as in
  `heightfield_height` and MuJoCo's collider. `bounds` (x_min, x_max, y_min,
  y_max) keeps only the cells over that rectangle (and those it cuts).
  """
  nrow, ncol = heights.shape
  x = np.linspace(-half_size, half_size, ncol)
  y = np.linspace(-half_size, half_size, nrow)
  rows, cols = slice(None), slice(None)
  if bounds is not None:
    x_min, x_max, y_min, y_max = bounds
    cols = slice(max(np.searchsorted(x, x_min) - 1, 0),
                 np.searchsorted(x, x_max) + 1)
    rows = slice(max(np.searchsorted(y, y_min) - 1, 0),
                 np.searchsorted(y, y_max) + 1)
  heights, x, y = heights[rows, cols], x[cols], y[rows]
  vertices = np.empty(heights.shape + (3,), np.float32)
  vertices[..., 0] = x[None, :]
  vertices[..., 1] = y[:, None]
  vertices[..., 2] = heights
  return vertices.reshape(-1, 3), _grid_triangles(*heights.shape)


@functools.lru_cache(maxsize=4)
def _grid_triangles(nrow: int, ncol: int) -> np.ndarray:
  """Triangles of a grid of vertices, read-only (shared between episodes)."""
  index = np.arange(nrow * ncol, dtype=np.uint32).reshape(nrow, ncol)
  c00, c10 = index[:-1, :-1].ravel(), index[:-1, 1:].ravel()
  c01, c11 = index[1:, :-1].ravel(), index[1:, 1:].ravel()
  triangles = np.concatenate([np.stack([c00, c10, c11], axis=1),
                              np.stack([c00, c11, c01], axis=1)])
  triangles.flags.writeable = False
  return triangles


def _check(condition, name, bound, value):
  if not condition:
    raise ValueError(_ERR_NEGATIVE.format(name=name, bound=bound, value=value))
