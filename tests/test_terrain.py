"""The arenas: procedural heights, MuJoCo agreement, per-episode regeneration."""

import mujoco
import numpy as np
import pytest

from hexapod_suite import suite
from hexapod_suite import terrain


def _terrain_after_reset(seed, resets=1):
  env = suite.load('hexapod', 'rough_walk', task_kwargs={'random': seed})
  for _ in range(resets):
    env.reset()
  return env, np.array(env.task.arena.heights)


def test_heights_span_the_requested_variation():
  heights = terrain.rough_heights(np.random.RandomState(0), (201, 201), 5.0,
                                  0.15, 0.03)
  assert heights.min() == pytest.approx(0.0)
  assert heights.max() == pytest.approx(0.03)
  # Smooth bumps: neighbouring samples 2.5 cm apart differ by far less than
  # the full variation.
  assert np.abs(np.diff(heights, axis=0)).max() < 0.5 * 0.03


def test_same_seed_same_terrain_and_different_seeds_differ():
  _, first = _terrain_after_reset(3)
  _, again = _terrain_after_reset(3)
  _, other = _terrain_after_reset(4)
  np.testing.assert_array_equal(first, again)
  assert np.abs(first - other).max() > 0.01


def test_every_episode_gets_new_terrain_in_physics():
  env, first = _terrain_after_reset(5)
  env.reset()
  second = env.task.arena.heights
  assert np.abs(first - second).max() > 0.01
  hfield = env.physics.bind(env.task.arena.mjcf_model.find('hfield',
                                                            'terrain'))
  stored = env.physics.model.hfield_data[hfield.adr:hfield.adr + second.size]
  np.testing.assert_allclose(stored * hfield.size[2], second.ravel(),
                             atol=1e-7)


def test_ground_height_agrees_with_mujocos_collision_surface():
  env, _ = _terrain_after_reset(6)
  physics = env.physics
  arena = env.task.arena
  terrain_id = physics.bind(arena.ground_geoms[0]).element_id
  rng = np.random.default_rng(0)
  points = rng.uniform(-arena.half_size + 0.1, arena.half_size - 0.1,
                       size=(200, 2))
  geom_id = np.zeros(1, np.int32)
  for point in points:
    distance = mujoco.mj_ray(physics.model.ptr, physics.data.ptr,
                             np.array([*point, 1.0]), np.array([0, 0, -1.0]),
                             None, 1, -1, geom_id)
    assert geom_id[0] == terrain_id
    assert arena.ground_height(point) == pytest.approx(1.0 - distance,
                                                       abs=1e-6)


def test_terrain_is_large_enough_for_the_distance_termination():
  env, _ = _terrain_after_reset(0)
  arena, limits = env.task.arena, env.task.limits
  assert arena.half_size > limits.max_distance + 0.5


def test_flat_arena_is_at_zero():
  arena = terrain.Flat()
  np.testing.assert_array_equal(arena.ground_height(np.ones((4, 2))),
                                np.zeros(4))


@pytest.mark.parametrize('kwargs', [{'max_height': -0.01}, {'bump_size': 0},
                                    {'size': 0.1, 'bump_size': 0.2}])
def test_bad_terrain_parameters_are_refused(kwargs):
  with pytest.raises(ValueError, match=next(iter(kwargs))):
    terrain.Rough(**kwargs)


def test_renders_show_the_new_terrain():
  """A context made before a reset shows the same ground as a fresh one."""
  try:
    rendered, _ = _terrain_after_reset(7)
    rendered.physics.render(48, 64, camera_id='walker/tracking')
  except Exception as error:  # pylint: disable=broad-except
    pytest.skip(f'No offscreen OpenGL here: {error}')
  rendered.reset()
  stale_context_image = rendered.physics.render(48, 64,
                                                camera_id='walker/tracking')
  fresh, _ = _terrain_after_reset(7, resets=2)
  fresh_context_image = fresh.physics.render(48, 64,
                                             camera_id='walker/tracking')
  np.testing.assert_array_equal(stale_context_image, fresh_context_image)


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
  vertices, triangles = terrain.heightfield_mesh(heights, half_size=1.0)
  assert vertices.shape == (20, 3) and triangles.shape == (2 * 4 * 3, 3)
  for point in rng.uniform(-0.99, 0.99, size=(40, 2)):
    assert _mesh_height(vertices, triangles, point) == pytest.approx(
        terrain.heightfield_height(heights, 1.0, point), abs=1e-6)


def test_each_arena_gives_its_surface_mesh():
  env = suite.load('hexapod', 'rough_walk', task_kwargs={'random': 1})
  env.reset()
  vertices, triangles = env.task.arena.surface_mesh()
  np.testing.assert_allclose(vertices[:, 2], env.task.arena.heights.ravel(),
                             atol=1e-6)
  assert triangles.max() == len(vertices) - 1
  flat = suite.load('hexapod', 'flat_walk').task.arena.surface_mesh()
  assert np.all(flat[0][:, 2] == 0) and len(flat[1]) == 2


def test_ground_height_of_a_batch_of_terrains():
  rng = np.random.RandomState(1)
  heights = rng.uniform(0, 0.03, size=(3, 9, 9))
  xy = rng.uniform(-1.2, 1.2, size=(3, 2))  # Some off the terrain.
  batched = terrain.heightfield_height(heights, 1.0, xy)
  one_by_one = [terrain.heightfield_height(h, 1.0, p)
                for h, p in zip(heights, xy)]
  np.testing.assert_array_equal(batched, one_by_one)


def test_a_cropped_surface_mesh_covers_the_rectangle_only():
  heights = np.random.RandomState(2).uniform(0, 0.03, size=(41, 41))
  whole, _ = terrain.heightfield_mesh(heights, half_size=1.0)
  vertices, triangles = terrain.heightfield_mesh(
      heights, half_size=1.0, bounds=(-0.22, 0.31, 0.5, 2.0))
  assert vertices[:, 0].min() <= -0.22 and vertices[:, 0].max() >= 0.31
  assert vertices[:, 0].min() > -0.3 and vertices[:, 0].max() < 0.4
  assert vertices[:, 1].min() <= 0.5 and vertices[:, 1].max() == 1.0
  assert len(vertices) < len(whole) / 4
  assert triangles.max() == len(vertices) - 1
  # Every kept vertex is a vertex of the whole mesh, height included.
  whole_set = {tuple(v) for v in whole}
  assert all(tuple(v) in whole_set for v in vertices)


def test_the_highest_ground_is_the_episodes_highest_sample():
  env = suite.load('hexapod', 'rough_walk', task_kwargs={'random': 4})
  arena = env.task.arena
  for _ in range(2):
    env.reset()
    assert arena.highest_ground == arena.heights.max()
    assert arena.highest_ground == pytest.approx(arena.max_height)
  assert terrain.Flat().highest_ground == 0.0
