"""hexapod_suite.terrain_families and the terrain_walk task built on them."""

from dm_control.composer.variation import distributions
import mujoco
import numpy as np
import pytest

from hexapod_suite import suite
from hexapod_suite import terrain
from hexapod_suite import terrain_families

_SHAPE = (161, 161)  # 4 m at 2.5 cm: fast, and the families' pieces fit.


def _draw(name, difficulty, seed=0):
  return terrain_families.FAMILIES[name](
      np.random.RandomState(seed), difficulty, _SHAPE, 0.025
  )


def _relief(heights):
  return float(heights.max() - heights.min())


@pytest.mark.parametrize('name', sorted(terrain_families.FAMILIES))
def test_every_family_grows_with_difficulty(name):
  # Mean over seeds: a single draw's relief also depends on its pieces.
  reliefs = [
      np.mean([_relief(_draw(name, d, seed)) for seed in range(4)])
      for d in (0.0, 0.5, 1.0)
  ]
  assert reliefs[0] < reliefs[1] < reliefs[2]
  assert reliefs[0] < 0.5 * terrain_families.FOOT_LIFT or name in (
      'stairs',
      'mixed',
  )  # Flights of 4 mm risers still add up.


@pytest.mark.parametrize('name', sorted(terrain_families.FAMILIES))
def test_a_seed_fixes_the_terrain(name):
  np.testing.assert_array_equal(_draw(name, 0.7, 1), _draw(name, 0.7, 1))
  assert np.abs(_draw(name, 0.7, 1) - _draw(name, 0.7, 2)).max() > 1e-3


def test_the_sizes_are_the_named_functions_of_difficulty():
  d = 0.6
  rugged = _draw('rugged', d)
  assert _relief(rugged) == pytest.approx(terrain_families.rugged_relief(d))
  assert rugged.max() - rugged.min() > 3 * terrain_families.FOOT_LIFT * 0.6
  assert _relief(_draw('steps', d)) <= terrain_families.block_height(d)
  stairs = _draw('stairs', d)[:, 0]
  rises = np.abs(np.diff(stairs))
  rises = rises[rises > 1e-12]
  np.testing.assert_allclose(rises, terrain_families.stair_riser(d))
  slopes = _draw('slopes', d)
  grade = np.abs(np.diff(slopes.mean(axis=1))) / 0.025
  assert np.median(
      grade[grade > 0.5 * terrain_families.slope_grade(d)]
  ) == pytest.approx(terrain_families.slope_grade(d), rel=0.05)


def test_at_the_top_of_the_ladder_rugged_is_three_foot_lifts():
  assert terrain_families.rugged_relief(1.0) >= 3 * terrain_families.FOOT_LIFT


@pytest.mark.parametrize('name', ['stairs', 'slopes'])
def test_the_start_is_level(name):
  heights = _draw(name, 1.0)
  centre = _SHAPE[0] // 2
  pad = int(0.45 / 0.025)
  rows = heights[centre - pad : centre + pad].mean(axis=1)
  assert np.ptp(rows) < 0.5 * terrain_families.slope_noise(1.0) + 1e-9


def test_mixed_joins_tiles_of_the_other_families():
  heights = _draw('mixed', 1.0, seed=3)
  # Joined at the level where the previous tile ends: no cliff between
  # neighbouring rows beyond a family's own largest step.
  jumps = np.abs(np.diff(heights.mean(axis=1)))
  assert jumps.max() <= terrain_families.block_height(1.0) + 1e-9
  assert _relief(heights) < terrain_families.ELEVATION


@pytest.mark.parametrize('name', sorted(terrain_families.FAMILIES))
def test_terrain_walk_starts_the_robot_on_the_ground_without_penetration(name):
  env = suite.load(
      'hexapod',
      'terrain_walk',
      task_kwargs={
          'terrain': name,
          'difficulty': 1.0,
          'random': 5,
          'terrain_size': 6.0,
      },
  )
  env.reset()
  physics = env.physics
  arena = env.task.arena
  assert arena.episode_difficulty == 1.0
  assert arena.heights.min() == 0.0
  mujoco.mj_forward(physics.model.ptr, physics.data.ptr)
  assert physics.data.contact.dist.min(initial=0.0) >= 0.0
  # Then it comes down onto its feet and walks off: no failure.
  for _ in range(50):
    time_step = env.step(np.zeros(7))
  assert not time_step.last()
  torso = physics.bind(env.task.walker.root_body).xpos
  assert torso[2] - arena.ground_height(torso[:2]) > 0.1


def test_the_difficulty_is_drawn_every_episode_from_a_variation():
  env = suite.load(
      'hexapod',
      'terrain_walk',
      task_kwargs={
          'terrain': 'rugged',
          'terrain_size': 2.0,
          'random': 0,
          'difficulty': distributions.Uniform(0.0, 1.0),
      },
  )
  drawn = set()
  for _ in range(3):
    env.reset()
    drawn.add(env.task.arena.episode_difficulty)
    assert _relief(env.task.arena.heights) == pytest.approx(
        terrain_families.rugged_relief(env.task.arena.episode_difficulty)
    )
  assert len(drawn) == 3


def test_setting_the_difficulty_between_episodes_and_none_restores_it():
  env = suite.load(
      'hexapod',
      'terrain_walk',
      task_kwargs={'terrain': 'rugged', 'difficulty': 0.2, 'terrain_size': 2.0},
  )
  arena = env.task.arena
  arena.difficulty = 0.9
  env.reset()
  assert _relief(arena.heights) == pytest.approx(
      terrain_families.rugged_relief(0.9)
  )
  arena.difficulty = None
  env.reset()
  assert _relief(arena.heights) == pytest.approx(
      terrain_families.rugged_relief(0.2)
  )


def test_your_own_function_is_called_every_episode_with_the_difficulty():
  calls = []

  def ramp(random_state, difficulty):
    calls.append(difficulty)
    rows = np.linspace(0.0, 0.1 * difficulty, 81)
    return np.repeat(rows[:, None], 41, axis=1) + random_state.uniform(
        0, 0.001, size=(81, 41)
    )

  env = suite.load(
      'hexapod',
      'terrain_walk',
      task_kwargs={
          'terrain': ramp,
          'difficulty': 0.5,
          'terrain_spacing': 0.05,
          'random': 1,
      },
  )
  assert calls == [1.0]  # Sized once, at difficulty 1.
  env.reset()
  env.reset()
  assert calls == [1.0, 0.5, 0.5]
  arena = env.task.arena
  assert arena.heights.shape == (81, 41)
  np.testing.assert_allclose(arena.half_extents, [1.0, 2.0])
  # Rows run along +y: the ground rises ahead of the robot.
  ahead, behind = arena.ground_height(np.array([[0.0, 1.5], [0.0, -1.5]]))
  assert ahead > behind + 0.03


def test_a_fixed_array_is_the_ground_of_every_episode():
  heights = np.random.default_rng(0).uniform(0, 0.02, size=(61, 61))
  env = suite.load(
      'hexapod',
      'terrain_walk',
      task_kwargs={'terrain': heights, 'terrain_spacing': 0.05},
  )
  env.reset()
  np.testing.assert_allclose(env.task.arena.heights, heights - heights.min())
  physics = env.physics
  geom = physics.bind(env.task.arena.ground_geoms[0]).element_id
  point = np.array([0.3, -0.7])
  geom_id = np.zeros(1, np.int32)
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
  assert geom_id[0] == geom
  assert 1.0 - distance == pytest.approx(
      float(env.task.arena.ground_height(point)), abs=1e-6
  )


@pytest.mark.parametrize(
    'kwargs, message',
    [
        (
            {'terrain': 'cliffs'},
            "valid: \\['mixed', 'rugged', 'slopes', 'stairs', " "'steps'\\]",
        ),
        (
            {'difficulty': 1.5},
            'difficulty must be a finite number in \\[0, 1\\]',
        ),
        ({'difficulty': float('nan')}, 'difficulty must be a finite number'),
        ({'difficulty': 'hard'}, 'difficulty must be a finite number'),
        ({'terrain': np.zeros(50)}, 'must be a 2-D array'),
        ({'terrain': np.full((50, 50), np.nan)}, 'must be finite'),
        ({'terrain': np.zeros((20, 50))}, 'the robot needs at least'),
        (
            {'terrain': np.zeros((50, 50)), 'terrain_spacing': 0.0},
            'terrain_spacing must be a positive',
        ),
        (
            {'terrain': lambda random_state, difficulty: np.zeros((3, 3, 3))},
            'must be a 2-D array',
        ),
    ],
)
def test_malformed_terrain_is_a_value_error(kwargs, message):
  with pytest.raises(ValueError, match=message):
    suite.load('hexapod', 'terrain_walk', task_kwargs=kwargs)


def test_an_episode_of_another_shape_is_a_value_error():
  shapes = iter([(60, 60), (60, 61)])

  def changing(random_state, difficulty):
    del random_state, difficulty  # Unused.
    return np.zeros(next(shapes))

  env = suite.load(
      'hexapod',
      'terrain_walk',
      task_kwargs={'terrain': changing, 'terrain_spacing': 0.05},
  )
  with pytest.raises(ValueError, match='built for \\(60, 60\\)'):
    env.reset()


def test_flat_ground_has_no_difficulty_to_set():
  env = suite.load('hexapod', 'flat_walk')
  env.task.arena.difficulty = None
  with pytest.raises(ValueError, match='no difficulty'):
    env.task.arena.difficulty = 0.5


def test_rough_walk_is_the_paper_setting_unchanged():
  paper = suite.load('hexapod', 'rough_walk', task_kwargs={'random': 4})
  paper.reset()
  expected = terrain.rough_heights(
      np.random.RandomState(4), (641, 641), 16.0, 0.025, 0.03
  )
  np.testing.assert_array_equal(paper.task.arena.heights, expected)
  assert paper.task.arena.half_size == 8.0


@pytest.mark.parametrize(
    'kwargs, error, message',
    [
        (
            {'terrain_size': 0.5},
            ValueError,
            'terrain_size must be .* in \\[1.0, ',
        ),
        ({'terrain_size': 1e7}, ValueError, 'terrain_size must be .* 20000'),
        ({'terrain_size': 60.0}, ValueError, 'terrain_size 60.0 m at'),
        ({'terrain_size': float('inf')}, ValueError, 'terrain_size must be'),
        (
            {'terrain_spacing': 0.3, 'terrain_size': 1.0},
            ValueError,
            'the robot needs at least',
        ),
        (
            {'terrain_spacing': 0},
            ValueError,
            'terrain_spacing must be a positive',
        ),
        (
            {'terrain_spacing': float('nan')},
            ValueError,
            'terrain_spacing must be',
        ),
        ({'terrain': ['rugged']}, TypeError, 'got dtype <U6'),
        (
            {'terrain': np.full((41, 41), 1e308), 'terrain_spacing': 0.05},
            ValueError,
            'within \\+-100.0 m',
        ),
        (
            {'terrain': np.ones((41, 41)) * 1j, 'terrain_spacing': 0.05},
            TypeError,
            'got dtype complex128',
        ),
        (
            {'terrain': lambda random_state, difficulty: 'flat'},
            TypeError,
            'got dtype <U4',
        ),
        (
            {'terrain': lambda random_state, difficulty: None},
            TypeError,
            'got dtype object',
        ),
        (
            {'terrain': lambda: np.zeros((41, 41))},
            ValueError,
            'The terrain function .* raised TypeError',
        ),
    ],
)
def test_bad_terrain_walk_arguments_are_refused_when_loading(
    kwargs, error, message
):
  with pytest.raises(error, match=message):
    suite.load('hexapod', 'terrain_walk', task_kwargs=kwargs)


def test_a_terrain_function_that_raises_is_a_value_error_chained_to_it():
  failure = KeyError('no such terrain')

  def broken(random_state, difficulty):
    del random_state  # Unused.
    if difficulty < 1:
      raise failure
    return np.zeros((41, 41))

  env = suite.load(
      'hexapod',
      'terrain_walk',
      task_kwargs={
          'terrain': broken,
          'terrain_spacing': 0.05,
          'difficulty': 0.5,
      },
  )
  with pytest.raises(
      ValueError, match='raised KeyError.*difficulty 0.5'
  ) as error:
    env.reset()
  assert error.value.__cause__ is failure


@pytest.mark.parametrize(
    'episode, error, message',
    [
        (np.full((41, 41), np.nan), ValueError, 'must be finite'),
        (np.full((41, 41), -1e308), ValueError, 'within \\+-100.0 m'),
        (np.zeros((41, 41), complex), TypeError, 'got dtype complex128'),
    ],
)
def test_a_terrain_function_drawing_bad_heights_later_is_refused(
    episode, error, message
):
  draws = iter([np.zeros((41, 41)), episode])
  env = suite.load(
      'hexapod',
      'terrain_walk',
      task_kwargs={
          'terrain': lambda random_state, difficulty: next(draws),
          'terrain_spacing': 0.05,
      },
  )
  with pytest.raises(error, match=message):
    env.reset()
