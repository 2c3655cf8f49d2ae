"""Rollouts: a diverging simulation is a failed rollout that leaves the
normaliser's statistics finite."""

import dataclasses

import faults
import numpy as np

from agents.ars import driver
from agents.ars import noise
from agents.ars import rollouts
from agents.ars import training
from agents.measuring import episodes


def test_a_diverging_rollout_fails_with_finite_statistics():
  config = training.TrainConfig(task='flat_walk', episode_length=100)
  policy = episodes.pure_cpg('flat_walk', 'tripod')
  _, specs = training.iteration_rollouts(config, policy, 0, noise.DEFAULT_SIZE)
  spec = dataclasses.replace(specs[0], sign=0)  # The pure CPG gait.
  env = driver.walk_environment(policy, 0, 100)
  engine = driver.ComposerEngine(env)
  env.reset()  # Composer builds its physics on the first reset.
  model = env.physics.model
  faults.absurd_servos(model)
  (result,) = rollouts.run_rollouts(engine, [spec])
  assert result.diverged and result.failed and result.steps < 100
  assert np.isfinite(result.total_reward)
  stats = rollouts.stats_of([result], policy.observation_size)
  assert stats.count == result.steps
  assert np.isfinite(stats.mean).all() and np.isfinite(stats.std).all()
