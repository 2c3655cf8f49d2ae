"""The one episode driver on both engines, a diverging simulation included."""

import faults
import numpy as np
import pytest

from agents.ars import driver
from agents.measuring import episodes
from hexapod_suite import batched
from hexapod_suite import rewards


def test_one_episode_walks_the_same_on_both_engines():
  policy = episodes.controller('rl_cpg', 'rough_walk', 'tripod')
  env = driver.walk_environment(policy, 7, 150)
  composer = driver.ComposerEngine(env)
  engine = batched.BatchedWalk(
      'rough_walk', {'time_limit': driver.episode_length(150) * 0.01}
  )
  walked = [
      driver.walk(e, policy, [policy.weights], e.reset([7]), max_steps=150)
      for e in (composer, engine)
  ]
  np.testing.assert_array_equal(walked[0][0], walked[1][0])
  for name in walked[0][1]:
    np.testing.assert_array_equal(walked[0][1][name], walked[1][1][name])
  np.testing.assert_array_equal(
      composer.torso_positions, engine.torso_positions
  )
  assert composer.steps[0] == engine.steps[0] == 150


@pytest.mark.parametrize('action_space', ['cpg', 'joints'])
def test_a_diverging_simulation_ends_the_same_on_both_engines(action_space):
  policy = episodes.pure_cpg('flat_walk', 'tripod')
  if action_space == 'joints':
    policy = episodes.controller('rl', 'flat_walk', 'tripod')
  env = driver.walk_environment(policy, 0, 200)
  composer = driver.ComposerEngine(env)
  engine = batched.BatchedWalk(
      'flat_walk', {'action_space': action_space, 'time_limit': 2.0}, nthread=1
  )
  ends = []
  for e in (composer, engine):
    observation = e.reset([0])
    if e is composer:
      faults.absurd_servos(env.physics.model)
    else:
      models = [e._batch.get_model(0)]
      faults.absurd_servos(models[0])
      e._batch.set_models(models)
    total, terms = driver.walk(
        e, policy, [policy.weights], observation, max_steps=200
    )
    assert e.diverged[0] and e.failed[0] and not len(e.running)
    assert np.isfinite(total).all() and abs(total[0]) < 100
    assert all(np.isfinite(value).all() for value in terms.values())
    ends.append((int(e.termination[0]), int(e.steps[0])))
  assert ends[0] == ends[1]
  assert ends[0][0] == rewards.Termination.DIVERGED and ends[0][1] < 200
