"""The evaluation harness: the same ground for every controller, any backend."""

import dataclasses
import functools

import faults
import numpy as np
import pytest

from agents.ars import policies
from agents.ars import update
from agents.backends import lanes
from agents.backends import local
from agents.measuring import evaluation
from agents.recording import rerun_log
from hexapod_suite import damage
from hexapod_suite import suite

# Real processes, training runs or long episodes: not in `-m "not slow"`.
pytestmark = pytest.mark.slow


def test_terrain_seeds_are_distinct_and_never_trained_on():
  seeds = evaluation.terrain_seeds(0, 1000)
  assert len(set(seeds.tolist())) == 1000
  assert seeds.max() < update.TRAINING_SEEDS[0]
  np.testing.assert_array_equal(seeds, evaluation.terrain_seeds(0, 1000))
  assert not np.array_equal(seeds, evaluation.terrain_seeds(1, 1000))


def test_every_controller_starts_on_the_same_ground_at_the_same_place():
  starts = []
  for action_space in ('cpg', 'joints'):
    env = suite.load(
        'hexapod',
        'rough_walk',
        task_kwargs={'random': 123, 'action_space': action_space},
    )
    env.reset()
    starts.append(
        (
            np.array(env.physics.model.hfield_data),
            np.array(env.physics.bind(env.task.walker.root_body).xpos),
        )
    )
    env.close()
  np.testing.assert_array_equal(starts[0][0], starts[1][0])
  np.testing.assert_array_equal(starts[0][1], starts[1][1])


def test_the_learned_controllers_are_the_shipped_files_as_they_say():
  assert set(evaluation.ACTION_SPACES) == set(policies.SHIPPED)
  for name, action_space in evaluation.ACTION_SPACES.items():
    assert policies.load(name).action_space == action_space
  # A policy shipped for another gait than the paper's walks it always.
  assert evaluation.OWN_GAITS == {
      'rl_cpg_tetrapod': 'tetrapod',
      'rl_cpg_wave': 'wave',
  }
  controllers = evaluation.make_controllers(
      ['rl_cpg_wave', 'rl_curriculum'], 'rough_walk', 'tripod', {}
  )
  assert [c.gait for c in controllers.values()] == ['wave', 'tripod']


def test_a_learned_controller_refuses_a_policy_that_does_not_fit():
  with pytest.raises(
      ValueError,
      match="'rl_cpg' controller's policy 'rl' "
      "acts on the 'joints' action space; it needs 'cpg'",
  ):
    evaluation.make_controllers(
        ['rl_cpg'], 'rough_walk', 'tripod', {'rl_cpg': 'rl'}
    )
  with pytest.raises(
      ValueError,
      match="trained for the 'tripod' gait; this "
      "evaluation walks the 'wave' gait",
  ):
    evaluation.make_controllers(['rl_cpg'], 'rough_walk', 'wave', {})
  with pytest.raises(ValueError, match="Unknown controller 'ppo'"):
    evaluation.make_controllers(['ppo'], 'rough_walk', 'tripod', {})


def test_a_policy_trained_with_the_reflex_walks_with_it_on_any_ground(
    tmp_path,
):
  trained = policies.zero_policy(
      'rough_walk',
      'cpg',
      'tripod',
      {'damage_reflex': True, 'reflex_observation': True},
  )
  trained.save(str(tmp_path / 'robust.npz'))
  (policy,) = evaluation.make_controllers(
      ['rl_cpg'],
      'terrain_walk',
      'tripod',
      {'rl_cpg': str(tmp_path / 'robust.npz')},
      {'terrain': 'steps', 'difficulty': 0.5},
  ).values()
  assert dict(policy.task_kwargs) == {
      'terrain': 'steps',
      'difficulty': 0.5,
      'damage_reflex': True,
      'reflex_observation': True,
  }
  assert 'reflex/legs_found' in policy.observation_keys


def test_results_do_not_depend_on_the_backend_or_the_workers():
  controllers = evaluation.make_controllers(
      ['cpg', 'rl_cpg', 'rl'],
      'rough_walk',
      'tripod',
      {'rl_cpg': 'rl_cpg', 'rl': 'rl'},
  )
  seeds = evaluation.terrain_seeds(3, 2)
  rows, attitudes = [], []
  for backend in (
      local.LocalBackend(1),
      local.LocalBackend(2),
      lanes.BatchedBackend(2),
  ):
    results = evaluation.evaluate(controllers, seeds, 40, backend)
    rows.append([r.row for r in results])
    attitudes.append(np.concatenate([r.attitudes for r in results]))
    backend.close()
  assert rows[0] == rows[1] == rows[2]
  np.testing.assert_array_equal(attitudes[0], attitudes[2])
  assert [(r['controller'], r['terrain']) for r in rows[0]] == [
      ('cpg', 0),
      ('cpg', 1),
      ('rl_cpg', 0),
      ('rl_cpg', 1),
      ('rl', 0),
      ('rl', 1),
  ]


def test_a_killed_episode_worker_is_replaced_and_its_episode_redone(tmp_path):
  controllers = evaluation.make_controllers(['cpg'], 'flat_walk', 'tripod', {})
  backend = faults.FaultyBackend(
      functools.partial(faults.crash_once_then, str(tmp_path / 'crashed')),
      local.LocalBackend(2),
  )
  results = evaluation.evaluate(controllers, [5, 6], 30, backend)
  backend.close()
  assert (tmp_path / 'crashed').exists()
  assert backend.restarts == 1
  assert [r.row['seed'] for r in results] == [5, 6]
  assert [r.row['steps'] for r in results] == [30, 30]


def test_without_scenes_the_evaluation_recording_has_no_3d_views(tmp_path):
  controllers = evaluation.make_controllers(['cpg'], 'rough_walk', 'tripod', {})
  backend = local.LocalBackend(1)
  try:
    results = evaluation.evaluate(controllers, [11], 20, backend)
  finally:
    backend.close()
  summary = evaluation.summarise(results, np.random.RandomState(0))
  config = {'num_terrains': 1, 'steps': 20}
  for scenes, directory in ((None, 'without'), (controllers, 'with')):
    evaluation.write_outputs(
        str(tmp_path / directory), results, summary, config, 0.01, scenes=scenes
    )
  views = {
      directory: {
          kind
          for kind, _, _ in rerun_log.read_views(
              str(tmp_path / directory / 'evaluation.rrd')
          )
      }
      for directory in ('without', 'with')
  }
  assert '3D' not in views['without'] and '3D' in views['with']
  scene_paths = {
      directory: {
          path
          for path in rerun_log.static_entity_paths(
              str(tmp_path / directory / 'evaluation.rrd')
          )
          if path.startswith(evaluation.SCENES)
      }
      for directory in views
  }
  assert not scene_paths['without']
  assert f'{evaluation.SCENES}/cpg/world/terrain' in scene_paths['with']


def test_a_policy_switched_on_damage_walks_alike_on_every_backend(tmp_path):
  intact = policies.load('rl_cpg')
  branch = dataclasses.replace(
      intact,
      weights=-0.5 * intact.weights,
      task_kwargs=(('damage_reflex', True),),
  )
  policies.switched_on_damage(intact, branch).save(str(tmp_path / 's.npz'))
  controllers = evaluation.make_controllers(
      ['rl_cpg'],
      'rough_walk',
      'tripod',
      {'rl_cpg': str(tmp_path / 's.npz')},
      {'damage': damage.parse({'leg': 'random', 'kind': 'locked', 'at': 0.3})},
  )
  seeds = evaluation.terrain_seeds(2, 4)
  rows = []
  for backend in (local.LocalBackend(1), lanes.BatchedBackend(1)):
    rows.append(
        [r.row for r in evaluation.evaluate(controllers, seeds, 150, backend)]
    )
    backend.close()
  assert rows[0] == rows[1]
