"""The one episode driver on both engines, a diverging simulation included."""

import numpy as np

from agents.ars import driver
from agents.measuring import episodes
from hexapod_suite import batched


def _diverging(model):
  """Servos of an absurd stiffness and force: MuJoCo cannot integrate them."""
  model.actuator_gainprm[:, 0] *= 1e9
  model.actuator_biasprm[:, 1] *= 1e9
  model.actuator_forcerange[:] *= 1e9


def test_one_episode_walks_the_same_on_both_engines():
  policy = episodes.controller('rl_cpg', 'rough_walk', 'tripod')
  env = episodes.walk_environment(policy, 7, 150)
  composer = driver.ComposerEngine(env)
  engine = batched.BatchedWalk('rough_walk', {
      'time_limit': episodes.episode_length(150) * 0.01})
  walked = [driver.walk(e, policy, [policy.weights], e.reset([7]),
                        max_steps=150) for e in (composer, engine)]
  np.testing.assert_array_equal(walked[0][0], walked[1][0])
  for name in walked[0][1]:
    np.testing.assert_array_equal(walked[0][1][name], walked[1][1][name])
  np.testing.assert_array_equal(composer.torso_positions,
                                engine.torso_positions)
  assert composer.steps[0] == engine.steps[0] == 150


def test_a_diverging_simulation_ends_its_episode_as_a_failure():
  policy = episodes.pure_cpg('flat_walk', 'tripod')
  env = episodes.walk_environment(policy, 0, 200)
  composer = driver.ComposerEngine(env)
  observation = composer.reset([0])
  _diverging(env.physics.model)
  total, terms = driver.walk(composer, policy, [policy.weights], observation,
                             max_steps=200)
  assert composer.diverged[0] and composer.failed[0]
  assert composer.steps[0] < 200 and not len(composer.running)
  assert np.isfinite(total).all()
  assert all(np.isfinite(value).all() for value in terms.values())

