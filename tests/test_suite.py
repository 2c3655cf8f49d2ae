"""suite.load: dm_env conformance for every task, and refusal of bad input."""

from absl.testing import absltest
from dm_env import test_utils
import numpy as np
import pytest

from hexapod_suite import suite


def _conformance_case(task_name, action_space):
  class Conformance(test_utils.EnvironmentTestMixin, absltest.TestCase):
    """dm_env's own tests, with random actions and episodes that end."""

    def make_object_under_test(self):
      return suite.load(
          suite.DOMAIN,
          task_name,
          task_kwargs={
              'random': 0,
              'time_limit': 0.3,
              'action_space': action_space,
              'phase_observation': action_space == 'cpg',
          },
      )

    def make_action_sequence(self):
      spec = self.environment.action_spec()
      rng = np.random.default_rng(0)
      for _ in range(70):  # Two episodes of 30 steps, and into a third.
        yield rng.uniform(spec.minimum, spec.maximum, size=spec.shape)

  Conformance.__name__ = Conformance.__qualname__ = (
      f'TestConformance_{task_name}_{action_space}'
  )
  return Conformance


for _domain, _task in suite.ALL_TASKS:
  for _action_space in suite.ACTION_SPACES:
    globals()[f'TestConformance_{_task}_{_action_space}'] = _conformance_case(
        _task, _action_space
    )


def test_all_tasks_lists_the_hexapod_tasks():
  assert set(suite.ALL_TASKS) == {
      ('hexapod', 'rough_walk'),
      ('hexapod', 'flat_walk'),
      ('hexapod', 'terrain_walk'),
  }


def test_specs():
  env = suite.load(
      'hexapod',
      'rough_walk',
      task_kwargs={'random': 0, 'action_space': 'joints'},
  )
  spec = env.action_spec()
  assert spec.shape == (18,)
  assert np.all(spec.minimum < 0) and np.all(spec.maximum > 0)
  observation_spec = env.observation_spec()
  assert {key: value.shape for key, value in observation_spec.items()} == {
      'walker/attitude': (3,),
      'walker/angular_velocity': (3,),
      'walker/linear_velocity': (3,),
      'walker/foot_contacts': (6,),
      'walker/joint_torques': (18,),
      'walker/joint_velocities': (18,),
  }
  assert env.control_timestep() == pytest.approx(0.01)


def test_the_simulation_is_reachable():
  env = suite.load('hexapod', 'flat_walk')
  env.reset()
  torso = env.physics.bind(env.task.walker.root_body)
  assert torso.xpos[2] > 0.1


@pytest.mark.parametrize(
    'args, message',
    [
        (('quadruped', 'rough_walk'), "only domain is 'hexapod'"),
        (
            ('hexapod', 'run'),
            "valid tasks: \\['flat_walk', 'rough_walk', 'terrain_walk'\\]",
        ),
    ],
)
def test_unknown_names_are_refused(args, message):
  with pytest.raises(ValueError, match=message):
    suite.load(*args)


@pytest.mark.parametrize(
    'task, kwargs, message',
    [
        ('rough_walk', {'roughness': 0.1}, "'roughness'.*valid:.*'max_height'"),
        ('flat_walk', {'max_height': 0.1}, "'max_height'"),
        (
            'rough_walk',
            {'max_height': -0.01},
            'max_height must be non-negative',
        ),
        ('rough_walk', {'bump_size': 0.0}, 'bump_size must be positive'),
        ('rough_walk', {'time_limit': 0.0}, 'time_limit must be positive'),
        ('flat_walk', {'time_limit': -1.0}, 'time_limit must be positive'),
        (
            'flat_walk',
            {'gait': 'gallop'},
            "Unknown gait 'gallop'; valid gaits: "
            "\\['tetrapod', 'tripod', 'wave', 'without_left_front',",
        ),
        ('rough_walk', {'gait': 'trot', 'action_space': 'joints'}, "'trot'"),
        (
            'rough_walk',
            {'action_space': 'torques'},
            "Unknown action_space 'torques'; valid: \\['cpg', 'joints'\\]",
        ),
        (
            'flat_walk',
            {'action_space': 'joints', 'phase_observation': True},
            "needs action_space='cpg'",
        ),
    ],
)
def test_bad_task_kwargs_are_refused(task, kwargs, message):
  with pytest.raises(ValueError, match=message):
    suite.load('hexapod', task, task_kwargs=kwargs)


@pytest.mark.parametrize(
    'kwargs, message',
    [
        (
            {'frame_skip': 3},
            "'frame_skip'.*valid:.*'raise_exception_on_physics_error'",
        ),
        ({'time_limit': 3.0}, "'time_limit'"),
    ],
)
def test_bad_environment_kwargs_are_refused(kwargs, message):
  with pytest.raises(ValueError, match=message):
    suite.load('hexapod', 'flat_walk', environment_kwargs=kwargs)


def test_environment_kwargs_reach_the_environment():
  env = suite.load(
      'hexapod',
      'flat_walk',
      environment_kwargs={'strip_singleton_obs_buffer_dim': False},
  )
  assert env.reset().observation['walker/attitude'].shape == (1, 3)


@pytest.mark.parametrize(
    'task, kwargs, message',
    [
        # Issue 23, 7: these were OverflowErrors, a ZeroDivisionError, numpy's
        # words or a MemoryError (an exabyte of heights).
        (
            'flat_walk',
            {'time_limit': float('inf')},
            'time_limit must be positive',
        ),
        (
            'flat_walk',
            {'time_limit': float('nan')},
            'time_limit must be positive',
        ),
        ('flat_walk', {'time_limit': 10**400}, 'time_limit must be positive'),
        ('flat_walk', {'time_limit': -0.0}, 'time_limit must be positive'),
        ('flat_walk', {'time_limit': 3600.1}, 'at most 3600 s'),
        ('flat_walk', {'time_limit': 1e-9}, 'at least one control step'),
        ('rough_walk', {'terrain_size': float('inf')}, 'terrain_size must be'),
        (
            'rough_walk',
            {'terrain_size': 0.5},
            'terrain_size must be .* in \\[1.0, ',
        ),
        (
            'rough_walk',
            {'terrain_size': 1e7},
            'terrain_size must be a number of metres in \\[1.0, 20000\\]',
        ),
        ('rough_walk', {'terrain_size': 100.0}, 'terrain_size 100.0 m at'),
        ('rough_walk', {'max_height': float('inf')}, 'max_height must be'),
        ('rough_walk', {'max_height': 1e308}, 'at most 100.0 m'),
        (
            'rough_walk',
            {'bump_size': float('nan')},
            'bump_size must be positive',
        ),
        (
            'rough_walk',
            {'bump_size': 1e-300},
            'bump_size must be at least size',
        ),
        (
            'terrain_walk',
            {'terrain_size': float('inf')},
            'terrain_size must be',
        ),
        ('terrain_walk', {'terrain_size': 1e7}, 'terrain_size must be'),
        (
            'terrain_walk',
            {'terrain_size': 100.0},
            (
                'terrain_size 100.0 m at terrain_spacing 0.025 m is 4e\\+03 '
                'samples a '
                'side; a heightfield holds at most 4198401 in all'
            ),
        ),
        (
            'terrain_walk',
            {'terrain': np.zeros((5, 5)), 'terrain_spacing': 1e308},
            'its sides are at most 20000.0 m',
        ),
        (
            'terrain_walk',
            {'terrain_spacing': 0},
            'terrain_spacing must be a positive number of metres',
        ),
        (
            'terrain_walk',
            {'terrain_spacing': -0.025},
            'terrain_spacing must be',
        ),
        (
            'terrain_walk',
            {'terrain_spacing': float('nan')},
            'terrain_spacing must be',
        ),
        ('terrain_walk', {'terrain_spacing': 1e-300}, 'samples a side'),
        ('terrain_walk', {'difficulty': float('nan')}, 'difficulty must be'),
        ('terrain_walk', {'difficulty': True}, 'difficulty must be'),
        ('terrain_walk', {'difficulty': '0.5'}, 'difficulty must be'),
        (
            'flat_walk',
            {'random': -1},
            'random must be a seed in \\[0, 2\\*\\*32\\)',
        ),
        ('flat_walk', {'random': 2**32}, 'random must be a seed'),
        (
            'flat_walk',
            {'gait_schedule': ((-1, 'wave'),)},
            'must be finite and not below zero',
        ),
    ],
)
def test_edge_task_kwargs_are_a_value_error_naming_them(task, kwargs, message):
  with pytest.raises(ValueError, match=message):
    suite.load('hexapod', task, task_kwargs=kwargs)


@pytest.mark.parametrize(
    'task, kwargs, message',
    [
        ('flat_walk', {'time_limit': '5'}, 'time_limit must be a real number'),
        ('flat_walk', {'time_limit': True}, 'time_limit must be a real number'),
        ('rough_walk', {'terrain_size': None}, 'terrain_size must be a real'),
        (
            'rough_walk',
            {'max_height': np.zeros(2)},
            'max_height must be a real',
        ),
        (
            'terrain_walk',
            {'terrain_spacing': '0.05'},
            'terrain_spacing must be',
        ),
        ('flat_walk', {'random': 1.5}, 'random must be None, an int seed'),
        ('flat_walk', {'random': True}, 'random must be None, an int seed'),
        ('flat_walk', {'random': 'seed'}, 'random must be None, an int seed'),
        ('flat_walk', {'gait': ['tripod']}, 'gait must be a string'),
        ('flat_walk', {'action_space': None}, 'action_space must be a string'),
        (
            'flat_walk',
            {'phase_observation': 1},
            'phase_observation must be a bool',
        ),
        ('flat_walk', {'gait_schedule': 5}, 'gait_schedule must be a list'),
        (
            'flat_walk',
            {'gait_schedule': np.array([[0.0, 1.0]])},
            'gait_schedule must be a list',
        ),
        ('flat_walk', {'reward_config': 'x'}, 'must be a rewards.RewardConfig'),
        ('flat_walk', {'limits': {}}, 'must be a rewards.TerminationLimits'),
    ],
)
def test_wrong_types_of_task_kwargs_are_a_type_error_naming_them(
    task, kwargs, message
):
  with pytest.raises(TypeError, match=message):
    suite.load('hexapod', task, task_kwargs=kwargs)


@pytest.mark.parametrize(
    'args, kwargs, error, message',
    [
        (
            ('hexapod', ['flat_walk']),
            {},
            TypeError,
            'task_name must be a string',
        ),
        (
            ('hexapod', 'flat_walk'),
            {'task_kwargs': [('random', 0)]},
            TypeError,
            'task_kwargs must be a mapping',
        ),
        (
            ('hexapod', 'flat_walk'),
            {'task_kwargs': {0: 1}},
            TypeError,
            'task_kwargs must be a mapping',
        ),
        (
            ('hexapod', 'flat_walk'),
            {'environment_kwargs': 3},
            TypeError,
            'environment_kwargs must be a mapping',
        ),
        (
            ('hexapod', 'flat_walk'),
            {'environment_kwargs': {'fixed_initial_state': 'yes'}},
            TypeError,
            'fixed_initial_state must be a bool',
        ),
        (
            ('hexapod', 'flat_walk'),
            {'environment_kwargs': {'max_reset_attempts': 0}},
            ValueError,
            'max_reset_attempts must be a positive int',
        ),
        (
            ('hexapod', 'flat_walk'),
            {'environment_kwargs': {'delayed_observation_padding': 0}},
            TypeError,
            'delayed_observation_padding must be',
        ),
        # The task counts its time limit in its own control steps: more
        # substeps would have made every episode longer than its time limit.
        (
            ('hexapod', 'flat_walk'),
            {'environment_kwargs': {'n_sub_steps': 4}},
            ValueError,
            "Unknown environment_kwargs \\['n_sub_steps'\\]",
        ),
    ],
)
def test_bad_load_arguments_are_refused(args, kwargs, error, message):
  with pytest.raises(error, match=message):
    suite.load(*args, **kwargs)


def test_arguments_are_checked_before_the_terrain_is_drawn():
  calls = []

  def ground(random_state, difficulty):
    calls.append(difficulty)
    return np.zeros((41, 41))

  for bad in (
      {'time_limit': float('inf')},
      {'random': -1},
      {'terrain_spacing': 0.0},
      {'difficulty': float('nan')},
      {'gait_schedule': ((0.5, 'gallop'),)},
  ):
    with pytest.raises(ValueError):
      suite.load(
          'hexapod',
          'terrain_walk',
          task_kwargs={'terrain': ground, 'terrain_spacing': 0.05, **bad},
      )
  assert not calls


def test_numbers_of_numpy_and_the_longest_time_limit_work():
  env = suite.load(
      'hexapod',
      'terrain_walk',
      task_kwargs={
          'terrain': 'steps',
          'terrain_size': np.float32(2.0),
          'terrain_spacing': np.float64(0.05),
          'difficulty': np.array(0.25),
          'time_limit': np.int64(3600),
          'random': np.uint32(7),
      },
  )
  assert env.task.step_limit == 360_000
  assert env.task.arena.heights.shape == (41, 41)
  time_step = env.reset()
  assert all(
      np.isfinite(value).all() for value in time_step.observation.values()
  )
  assert env.task.arena.episode_difficulty == 0.25
