"""The geometry of a heightfield: its surface's height and mesh."""

import numpy as np
import pytest

from hexapod_suite import heightfield


def _mesh_height(vertices, triangles, point):
  """Height of the mesh triangle under `point`, by barycentric coordinates."""
  for triangle in triangles:
    a, b, c = vertices[triangle]
    matrix = np.array([b[:2] - a[:2], c[:2] - a[:2]]).T
    s, t = np.linalg.solve(matrix, point - a[:2])
    if s >= -1e-9 and t >= -1e-9 and s + t <= 1 + 1e-9:
      return a[2] + s * (b[2] - a[2]) + t * (c[2] - a[2])
  raise AssertionError(f'No triangle under {point}.')


def test_the_surface_mesh_has_the_colliders_triangles():
  rng = np.random.RandomState(0)
  heights = rng.uniform(0, 0.03, size=(5, 4))
  vertices, triangles = heightfield.surface_mesh(heights, half_size=1.0)
  assert vertices.shape == (20, 3) and triangles.shape == (2 * 4 * 3, 3)
  for point in rng.uniform(-0.99, 0.99, size=(40, 2)):
    assert _mesh_height(vertices, triangles, point) == pytest.approx(
        heightfield.surface_height(heights, 1.0, point), abs=1e-6
    )


def test_ground_height_of_a_batch_of_terrains():
  rng = np.random.RandomState(1)
  heights = rng.uniform(0, 0.03, size=(3, 9, 9))
  xy = rng.uniform(-1.2, 1.2, size=(3, 2))  # Some off the terrain.
  batched = heightfield.surface_height(heights, 1.0, xy)
  one_by_one = [
      heightfield.surface_height(h, 1.0, p) for h, p in zip(heights, xy)
  ]
  np.testing.assert_array_equal(batched, one_by_one)


def test_a_cropped_surface_mesh_covers_the_rectangle_only():
  heights = np.random.RandomState(2).uniform(0, 0.03, size=(41, 41))
  whole, _ = heightfield.surface_mesh(heights, half_size=1.0)
  vertices, triangles = heightfield.surface_mesh(
      heights, half_size=1.0, bounds=(-0.22, 0.31, 0.5, 2.0)
  )
  assert vertices[:, 0].min() <= -0.22 and vertices[:, 0].max() >= 0.31
  assert vertices[:, 0].min() > -0.3 and vertices[:, 0].max() < 0.4
  assert vertices[:, 1].min() <= 0.5 and vertices[:, 1].max() == 1.0
  assert len(vertices) < len(whole) / 4
  assert triangles.max() == len(vertices) - 1
  # Every kept vertex is a vertex of the whole mesh, height included.
  whole_set = {tuple(v) for v in whole}
  assert all(tuple(v) in whole_set for v in vertices)
