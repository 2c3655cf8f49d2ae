"""PPO (agents.ppo): resumable to the bit, its numpy actor acting as SB3's,
and measured by the study runner. Needs the [examples] extra."""

import dataclasses
import json
import os

import numpy as np
import pytest

pytest.importorskip('stable_baselines3')

from agents.ars import validation
from agents.backends import lanes
from agents.ppo import config as ppo_config
from agents.ppo import mlp_policy
from agents.ppo import training
from agents.studies import configs
from agents.studies import runner

# Real processes, training runs or long episodes: not in `-m "not slow"`.
pytestmark = pytest.mark.slow

_VALIDATION = validation.ValidationConfig(
    every=1, terrains=2, steps=30, select=True
)


def _tiny(action_space='cpg', iterations=3, **changes):
  return ppo_config.PPOConfig(
      action_space=action_space,
      iterations=iterations,
      num_envs=2,
      n_steps=16,
      batch_size=32,
      n_epochs=2,
      time_limit=0.1,
      validation=_VALIDATION,
      **changes,
  )


@pytest.fixture(scope='module')
def backend():
  backend = lanes.BatchedBackend(1)
  yield backend
  backend.close()


def _layers(policy):
  return [array for layer in policy.layers for array in layer]


@pytest.mark.parametrize('action_space', ['cpg', 'joints'])
def test_a_resumed_run_ends_with_the_weights_of_an_unbroken_one(
    tmp_path, backend, action_space
):
  whole = training.train(_tiny(action_space), str(tmp_path / 'whole'), backend)
  broken = str(tmp_path / 'broken')
  training.train(_tiny(action_space, iterations=1), broken, backend)
  # The same run, asked for more iterations than the stopped one held.
  with open(os.path.join(broken, training.CONFIG), 'w') as f:
    json.dump(_tiny(action_space).to_json(), f)
  resumed = training.train(_tiny(action_space), broken, backend, resume=True)
  for a, b in zip(_layers(whole), _layers(resumed)):
    np.testing.assert_array_equal(a, b)
  np.testing.assert_array_equal(whole.obs_mean, resumed.obs_mean)

  def walked(directory):  # The rows but their wall time.
    return [
        {k: v for k, v in row.items() if k != 'wall_time_s'}
        for row in training.validations(directory)
    ]

  assert walked(str(tmp_path / 'whole')) == walked(broken)
  # Only the last chunk's state is kept.
  states = [n for n in os.listdir(broken) if n.startswith('state_')]
  assert states == ['state_0000003']


def test_the_numpy_actor_acts_as_sb3s_deterministic_policy(tmp_path):
  from stable_baselines3.common.vec_env import VecNormalize  # noqa: PLC0415

  config = _tiny('joints', iterations=1)
  venv = VecNormalize(training._training_env(config))
  model = training._new_model(config, venv)
  model.learn(total_timesteps=config.steps_per_iteration)
  like = training.template(config)
  policy = training.policy_of(model, venv, like)
  observations = (
      np.random.default_rng(0)
      .normal(size=(64, like.observation_size))
      .astype(np.float32)
      * 3
  )
  expected, _ = model.predict(
      venv.normalize_obs(observations), deterministic=True
  )
  # The environment maps the normalised joint action around the stance.
  targets = like.action_offset + like.action_scale * np.clip(expected, -1, 1)
  np.testing.assert_allclose(policy.act(observations), targets, atol=1e-5)
  path = str(tmp_path / 'policy.npz')
  policy.save(path)
  again = mlp_policy.read(path)
  np.testing.assert_array_equal(
      again.act(observations), policy.act(observations)
  )
  venv.close()


def test_a_damaged_policy_file_is_refused_naming_the_field(tmp_path, backend):
  policy = training.train(_tiny(iterations=1), str(tmp_path / 'run'), backend)
  fields = dict(np.load(tmp_path / 'run' / training.POLICY))
  fields['layer_1_weight'] = fields['layer_1_weight'][:, :3]
  np.savez(tmp_path / 'bad.npz', **fields)
  with pytest.raises(ValueError, match='layer_1_weight'):
    mlp_policy.read(str(tmp_path / 'bad.npz'))
  assert policy.metadata['selected_iteration'] in (0, 1)


def test_the_study_runner_trains_and_measures_ppo(tmp_path, backend):
  config = configs.StudyConfig(
      'ppo_cpg',
      'a tiny ppo_cpg',
      train_config=lambda seed: _tiny(iterations=2, seed=seed),
  )
  plan = runner.Plan(num_terrains=2, steps=30, cpg_validation=_VALIDATION)
  reported = []
  runner.run(
      str(tmp_path), config, [0], backend, plan, train_report=reported.append
  )
  # The figures ARS reports too, which `python -m agents.study` prints.
  assert [(r['iteration'], r['iterations']) for r in reported] == [
      (-1, 2),
      (0, 2),
      (1, 2),
  ]
  assert all(r['validation_distance'] > -1 for r in reported)
  with open(tmp_path / 'ppo_cpg' / runner.RESULTS) as f:
    lines = f.read().splitlines()
  assert len(lines) == 1 + 2 * 2 * 2  # Selected and last, 2 settings.
  with open(tmp_path / 'ppo_cpg' / runner.CURVES) as f:
    curves = f.read().splitlines()
  assert len(curves) == 1 + 3  # Iterations 0, 1 and 2.
  # Stopped after the seed and started again, the study keeps what it has.
  runner.run(str(tmp_path), config, [0], backend, plan)
  with open(tmp_path / 'ppo_cpg' / runner.RESULTS) as f:
    assert f.read().splitlines() == lines


def test_the_study_configurations_give_ppo_the_ars_budgets():
  ars = configs.config('rl_cpg').train_config(0)
  ppo = configs.config('ppo_cpg').train_config(0)
  rollout_steps = 2 * ars.hyperparameters.num_directions * ars.episode_length
  assert (
      abs(
          ppo.iterations * ppo.steps_per_iteration
          - ars.iterations * rollout_steps
      )
      < ppo.steps_per_iteration
  )
  joints = configs.config('ppo_joints').train_config(1)
  assert joints.seed == 1 and joints.normalized_actions
  assert joints.iterations * joints.steps_per_iteration >= 18_000_000
  assert dataclasses.replace(joints, seed=0) == configs.PPO_JOINTS
