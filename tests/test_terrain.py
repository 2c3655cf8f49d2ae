"""The arenas: procedural heights, MuJoCo agreement, per-episode
regeneration."""

import functools
import subprocess
import sys

import mujoco
import numpy as np
import pytest

from hexapod_suite import arguments
from hexapod_suite import suite
from hexapod_suite import terrain


def _terrain_after_reset(seed, resets=1):
  env = suite.load('hexapod', 'rough_walk', task_kwargs={'random': seed})
  for _ in range(resets):
    env.reset()
  return env, np.array(env.task.arena.heights)


def test_heights_span_the_requested_variation():
  heights = terrain.rough_heights(
      np.random.RandomState(0), (201, 201), 5.0, 0.15, 0.03
  )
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
  hfield = env.physics.bind(env.task.arena.mjcf_model.find('hfield', 'terrain'))
  stored = env.physics.model.hfield_data[hfield.adr : hfield.adr + second.size]
  np.testing.assert_allclose(stored * hfield.size[2], second.ravel(), atol=1e-7)


def test_ground_height_agrees_with_mujocos_collision_surface():
  env, _ = _terrain_after_reset(6)
  physics = env.physics
  arena = env.task.arena
  terrain_id = physics.bind(arena.ground_geoms[0]).element_id
  rng = np.random.default_rng(0)
  points = rng.uniform(
      -arena.half_size + 0.1, arena.half_size - 0.1, size=(200, 2)
  )
  geom_id = np.zeros(1, np.int32)
  for point in points:
    distance = mujoco.mj_ray(
        physics.model.ptr,
        physics.data.ptr,
        np.array([*point, 1.0]),
        np.array([0, 0, -1.0]),
        None,
        1,
        -1,
        geom_id,
    )
    assert geom_id[0] == terrain_id
    assert arena.ground_height(point) == pytest.approx(1.0 - distance, abs=1e-6)


def test_terrain_is_large_enough_for_the_distance_termination():
  env, _ = _terrain_after_reset(0)
  arena, limits = env.task.arena, env.task.limits
  assert arena.half_size > limits.max_distance + 0.5


def test_flat_arena_is_at_zero():
  arena = terrain.Flat()
  np.testing.assert_array_equal(
      arena.ground_height(np.ones((4, 2))), np.zeros(4)
  )


@pytest.mark.parametrize(
    'kwargs',
    [{'max_height': -0.01}, {'bump_size': 0}, {'size': 0.1, 'bump_size': 0.2}],
)
def test_bad_terrain_parameters_are_refused(kwargs):
  with pytest.raises(ValueError, match=next(iter(kwargs))):
    terrain.Rough(**kwargs)


def test_renders_show_the_new_terrain():
  """A context made before a reset shows the same ground as a fresh one."""
  try:
    rendered, _ = _terrain_after_reset(7)
    rendered.physics.render(48, 64, camera_id='walker/tracking')
  except Exception as error:  # noqa: BLE001
    pytest.skip(f'No offscreen OpenGL here: {error}')
  rendered.reset()
  stale_context_image = rendered.physics.render(
      48, 64, camera_id='walker/tracking'
  )
  fresh, _ = _terrain_after_reset(7, resets=2)
  fresh_context_image = fresh.physics.render(
      48, 64, camera_id='walker/tracking'
  )
  np.testing.assert_array_equal(stale_context_image, fresh_context_image)


def test_each_arena_gives_its_surface_mesh():
  env = suite.load('hexapod', 'rough_walk', task_kwargs={'random': 1})
  env.reset()
  vertices, triangles = env.task.arena.surface_mesh()
  np.testing.assert_allclose(
      vertices[:, 2], env.task.arena.heights.ravel(), atol=1e-6
  )
  assert triangles.max() == len(vertices) - 1
  flat = suite.load('hexapod', 'flat_walk').task.arena.surface_mesh()
  assert np.all(flat[0][:, 2] == 0) and len(flat[1]) == 2


def test_the_highest_ground_is_the_episodes_highest_sample():
  env = suite.load('hexapod', 'rough_walk', task_kwargs={'random': 4})
  arena = env.task.arena
  for _ in range(2):
    env.reset()
    assert arena.highest_ground == arena.heights.max()
    assert arena.highest_ground == pytest.approx(arena.max_height)
  assert terrain.Flat().highest_ground == 0.0


_SPIKES = """
import numpy as np
from hexapod_suite import suite
heights = np.where(np.indices((80, 80)).sum(axis=0) % 2 == 0, {value}, -{value})
try:
  env = suite.load('hexapod', 'terrain_walk', task_kwargs={{
      'terrain': heights, 'terrain_spacing': 0.05}})
  env.reset()
  for _ in range(3):
    time_step = env.step(np.zeros(7))
  print('finite', all(np.isfinite(v).all()
                      for v in time_step.observation.values()))
except ValueError as error:
  print('ValueError', error)
"""


def test_heights_of_1e308_are_refused_instead_of_crashing_mujoco():
  # They overflowed the shift to the lowest sample to NaN, and MuJoCo died
  # of a segmentation fault on it: hence a process of its own.
  result = subprocess.run(
      [sys.executable, '-c', _SPIKES.format(value=1e308)],
      capture_output=True,
      text=True,
      timeout=300,
      check=False,
  )
  assert result.returncode == 0, result.stderr[-2000:]
  assert 'ValueError Terrain heights must be within +-100.0 m' in (
      result.stdout
  )


def test_heights_at_the_bound_are_a_heightfield_mujoco_holds():
  bound = terrain.MAX_ABS_HEIGHT
  heights = np.full((41, 41), bound)
  heights[0, 0] = -bound  # A pit 200 m deep in a corner.
  env = suite.load(
      'hexapod',
      'terrain_walk',
      task_kwargs={'terrain': heights, 'terrain_spacing': 0.05, 'random': 0},
  )
  env.reset()
  physics = env.physics
  hfield = physics.bind(env.task.arena.mjcf_model.find('hfield', 'terrain'))
  data = physics.model.hfield_data[hfield.adr : hfield.adr + heights.size]
  assert hfield.size[2] == 2 * bound
  assert set(np.unique(data)) == {0.0, 1.0}
  for _ in range(3):
    time_step = env.step(np.zeros(7))
    assert np.isfinite(time_step.reward)
    assert all(
        np.isfinite(value).all() for value in time_step.observation.values()
    )


@pytest.mark.parametrize(
    'heights, error, message',
    [
        (np.ones((41, 41)) * (1 + 1j), TypeError, 'got dtype complex128'),
        (np.ones((41, 41), bool), TypeError, 'got dtype bool'),
        (np.full((41, 41), 0.1, object), TypeError, 'got dtype object'),
        (np.full((41, 41), '0.1'), TypeError, 'got dtype <U3'),
        ([[0.0] * 41] * 40 + [[0.0]], TypeError, 'no array of this list'),
        ({'a': 1}, TypeError, 'got dtype object'),
        (None, TypeError, 'got dtype object'),
        (0.0, ValueError, 'must be a 2-D array'),
        (np.zeros((41, 41, 1)), ValueError, 'must be a 2-D array'),
        (np.zeros((0, 41)), ValueError, 'the robot needs at least'),
        (np.full((41, 41), np.inf), ValueError, 'must be finite'),
        (np.full((41, 41), 100.001), ValueError, 'within \\+-100.0 m'),
        (np.full((41, 41), np.float128(1e400)), ValueError, 'must be finite'),
        (
            np.zeros((2050, 2050), np.float32),
            ValueError,
            'is 4202500 samples; a heightfield holds at most 4198401',
        ),
    ],
)
def test_heights_that_cannot_be_the_ground_are_refused(heights, error, message):
  with pytest.raises(error, match=message):
    terrain.check_heights(heights, 0.05)


def test_heights_of_integers_and_float32_are_floats():
  for heights in (
      np.ones((41, 41), np.int8),
      np.ones((41, 41), np.float32),
      [[1] * 41] * 41,
  ):
    checked = terrain.check_heights(heights, 0.05)
    assert checked.dtype == np.float64
    np.testing.assert_array_equal(checked, np.ones((41, 41)))


@pytest.mark.parametrize(
    'value, expected',
    [
        (2, 2.0),
        (np.float32(0.5), 0.5),
        (np.int64(3), 3.0),
        (np.array(1.5), 1.5),
        (-0.0, None),
        (float('nan'), None),
        (float('inf'), None),
        (10**400, None),
    ],
)
def test_a_number_argument_is_a_finite_real(value, expected):
  check = functools.partial(
      arguments.checked_real,
      name='size',
      bound='positive',
      within=lambda number: number > 0,
  )
  if expected is None:
    with pytest.raises(ValueError, match='size must be positive, got'):
      check(value)
  else:
    assert check(value) == expected
    assert type(check(value)) is float


@pytest.mark.parametrize(
    'value',
    [
        True,
        np.bool_(False),
        '1',
        None,
        [1.0],
        np.array([1.0]),
        np.array('1'),
        1j,
    ],
)
def test_a_number_argument_of_another_type_is_a_type_error(value):
  with pytest.raises(TypeError, match='size must be a real number, positive'):
    arguments.checked_real(value, 'size', 'positive', lambda number: True)


def test_the_grid_of_a_square_is_bounded_before_it_is_allocated():
  assert terrain.grid_shape(16.0, 0.025) == (641, 641)
  assert terrain.grid_shape(51.2, 0.025) == (2049, 2049)
  for size, spacing in ((51.3, 0.025), (1e4, 0.025), (20_000, 1e-300)):
    with pytest.raises(ValueError, match='samples a side'):
      terrain.grid_shape(size, spacing)
  for size in (1e7, 1e308, float('inf')):
    with pytest.raises(ValueError, match='terrain_size must be .* 20000'):
      terrain.grid_shape(size, 0.025)
  # 5 samples 1e308 m apart made MuJoCo's heightfield infinite, and crashed it.
  with pytest.raises(ValueError, match='its sides are at most 20000.0 m'):
    terrain.check_heights(np.zeros((5, 5)), 1e308)
  with pytest.raises(ValueError, match='the robot needs at least'):
    terrain.grid_shape(1.0, 0.3)  # 4 samples 0.3 m apart: 0.9 m.


@pytest.mark.parametrize(
    'kwargs, message',
    [
        ({'elevation': float('nan')}, 'elevation must be non-negative'),
        ({'elevation': 1e308}, 'at most 400.0 m'),
        ({'spacing': 0.0}, 'spacing must be a positive number'),
        ({'shape': (10**5, 10**5)}, 'a heightfield holds at most'),
        ({'difficulty': 2.0}, 'difficulty must be'),
    ],
)
def test_a_heightfield_arena_checks_what_it_is_built_with(kwargs, message):
  arguments = {
      'draw': lambda random_state, difficulty: np.zeros((41, 41)),
      'shape': (41, 41),
      'spacing': 0.05,
      'elevation': 0.1,
      **kwargs,
  }
  with pytest.raises(ValueError, match=message):
    terrain.Heightfield(**arguments)
