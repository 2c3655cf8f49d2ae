"""The geometry of a centred heightfield: the height of its surface at any
point, and the surface as a mesh, on the triangles of MuJoCo's collider.

The arenas (`terrain`) answer their ground's height with it, the batched
engine looks up a whole batch's terrains at once, and viewers draw the mesh.
"""

import functools
from typing import Optional, Sequence

import numpy as np


def surface_height(
    heights: np.ndarray, half_size, xy: np.ndarray
) -> np.ndarray:
  """Surface height (...,) of a centred heightfield at (..., 2).

  `half_size` is half its side, or half its sides along x and y (2,).

  Interpolates on the same triangles as MuJoCo's collider (each cell split
  along its (0, 0)-(1, 1) diagonal). Points off the terrain take the height of
  the nearest edge. `heights` is (nrow, ncol), or (..., nrow, ncol) with one
  terrain per point (a batch of simulations).
  """
  nrow, ncol = heights.shape[-2:]
  last = np.array([ncol - 1, nrow - 1])
  # Grid coordinates (column, row) of each point, on the terrain.
  grid = np.minimum(
      np.maximum(
          (np.asarray(xy, float) + half_size) / (2 * half_size) * last, 0
      ),
      last,
  )
  cell = np.minimum(grid.astype(int), last - 1)
  within = grid - cell
  u, v = within[..., 0], within[..., 1]
  # The cell's corners (0, 0), (1, 0), (0, 1), (1, 1) in one gather.
  corners = _sample(
      heights, cell[..., 1:] + _CORNER_ROWS, cell[..., :1] + _CORNER_COLS
  )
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
      heights.shape[:-2] + (1,)
  )
  return heights.reshape(-1)[(terrain * nrow + row) * ncol + col]


def surface_mesh(
    heights: np.ndarray, half_size, bounds: Optional[Sequence[float]] = None
) -> tuple[np.ndarray, np.ndarray]:
  """Vertices (V, 3) and triangles of a centred heightfield.

  `half_size` is half its side, or half its sides along x and y (2,).
  Each cell is split along its (0, 0)-(1, 1) diagonal, as in
  `surface_height` and MuJoCo's collider. `bounds` (x_min, x_max, y_min,
  y_max) keeps only the cells over that rectangle (and those it cuts).
  """
  nrow, ncol = heights.shape
  half_x, half_y = np.broadcast_to(half_size, (2,))
  x = np.linspace(-half_x, half_x, ncol)
  y = np.linspace(-half_y, half_y, nrow)
  rows, cols = slice(None), slice(None)
  if bounds is not None:
    x_min, x_max, y_min, y_max = bounds
    cols = slice(
        max(np.searchsorted(x, x_min) - 1, 0), np.searchsorted(x, x_max) + 1
    )
    rows = slice(
        max(np.searchsorted(y, y_min) - 1, 0), np.searchsorted(y, y_max) + 1
    )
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
  triangles = np.concatenate(
      [np.stack([c00, c10, c11], axis=1), np.stack([c00, c11, c01], axis=1)]
  )
  triangles.flags.writeable = False
  return triangles
