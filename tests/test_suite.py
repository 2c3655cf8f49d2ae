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
      return suite.load(suite.DOMAIN, task_name, task_kwargs={
          'random': 0, 'time_limit': 0.3, 'action_space': action_space,
          'phase_observation': action_space == 'cpg'})

    def make_action_sequence(self):
      spec = self.environment.action_spec()
      rng = np.random.default_rng(0)
      for _ in range(70):  # Two episodes of 30 steps, and into a third.
        yield rng.uniform(spec.minimum, spec.maximum, size=spec.shape)

  Conformance.__name__ = Conformance.__qualname__ = (
      f'TestConformance_{task_name}_{action_space}')
  return Conformance


for _domain, _task in suite.ALL_TASKS:
  for _action_space in suite.ACTION_SPACES:
    globals()[f'TestConformance_{_task}_{_action_space}'] = (
        _conformance_case(_task, _action_space))


def test_all_tasks_lists_the_hexapod_tasks():
  assert set(suite.ALL_TASKS) == {('hexapod', 'rough_walk'),
                                  ('hexapod', 'flat_walk'),
                                  ('hexapod', 'terrain_walk')}


def test_specs():
  env = suite.load('hexapod', 'rough_walk',
                   task_kwargs={'random': 0, 'action_space': 'joints'})
  spec = env.action_spec()
  assert spec.shape == (18,)
  assert np.all(spec.minimum < 0) and np.all(spec.maximum > 0)
  observation_spec = env.observation_spec()
  assert {key: value.shape for key, value in observation_spec.items()} == {
      'walker/attitude': (3,), 'walker/angular_velocity': (3,),
      'walker/linear_velocity': (3,), 'walker/foot_contacts': (6,),
      'walker/joint_torques': (18,), 'walker/joint_velocities': (18,)}
  assert env.control_timestep() == pytest.approx(0.01)


def test_the_simulation_is_reachable():
  env = suite.load('hexapod', 'flat_walk')
  env.reset()
  torso = env.physics.bind(env.task.walker.root_body)
  assert torso.xpos[2] > 0.1


@pytest.mark.parametrize('args, message', [
    (('quadruped', 'rough_walk'), "only domain is 'hexapod'"),
    (('hexapod', 'run'), "valid tasks: \\['flat_walk', 'rough_walk', 'terrain_walk'\\]"),
])
def test_unknown_names_are_refused(args, message):
  with pytest.raises(ValueError, match=message):
    suite.load(*args)


@pytest.mark.parametrize('task, kwargs, message', [
    ('rough_walk', {'roughness': 0.1}, "'roughness'.*valid:.*'max_height'"),
    ('flat_walk', {'max_height': 0.1}, "'max_height'"),
    ('rough_walk', {'max_height': -0.01}, 'max_height must be non-negative'),
    ('rough_walk', {'bump_size': 0.0}, 'bump_size must be positive'),
    ('rough_walk', {'time_limit': 0.0}, 'time_limit must be positive'),
    ('flat_walk', {'time_limit': -1.0}, 'time_limit must be positive'),
    ('flat_walk', {'gait': 'gallop'},
     "Unknown gait 'gallop'; valid gaits: \\['tetrapod', 'tripod', 'wave'\\]"),
    ('rough_walk', {'gait': 'trot', 'action_space': 'joints'}, "'trot'"),
    ('rough_walk', {'action_space': 'torques'},
     "Unknown action_space 'torques'; valid: \\['cpg', 'joints'\\]"),
    ('flat_walk', {'action_space': 'joints', 'phase_observation': True},
     "needs action_space='cpg'"),
])
def test_bad_task_kwargs_are_refused(task, kwargs, message):
  with pytest.raises(ValueError, match=message):
    suite.load('hexapod', task, task_kwargs=kwargs)


@pytest.mark.parametrize('kwargs, message', [
    ({'frame_skip': 3}, "'frame_skip'.*valid:.*'raise_exception_on_physics_error'"),
    ({'time_limit': 3.0}, "'time_limit'"),
])
def test_bad_environment_kwargs_are_refused(kwargs, message):
  with pytest.raises(ValueError, match=message):
    suite.load('hexapod', 'flat_walk', environment_kwargs=kwargs)


def test_environment_kwargs_reach_the_environment():
  env = suite.load('hexapod', 'flat_walk',
                   environment_kwargs={'strip_singleton_obs_buffer_dim': False})
  assert env.reset().observation['walker/attitude'].shape == (1, 3)
