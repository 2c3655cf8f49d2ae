"""Validation during training: curves in metres, and the iterate it keeps."""

import dataclasses
import json

import numpy as np
import pytest

from agents.ars import policies
from agents.ars import rollouts
from agents.ars import training
from agents.ars import update
from agents.ars import validation
from agents.backends import lanes
from agents.measuring import evaluation

_VALIDATED = training.TrainConfig(
    iterations=4,
    episode_length=40,
    seed=5,
    hyperparameters=update.ARSConfig(
        num_directions=3, top_directions=2, step_size=0.05
    ),
    validation=validation.ValidationConfig(
        every=2, terrains=2, steps=60, select=True
    ),
)


def _train(path, config=_VALIDATED, resume=False):
  backend = lanes.BatchedBackend(1)
  try:
    return training.train(config, str(path), backend, resume=resume)
  finally:
    backend.close()


def _validations(path):
  with policies.open_npz(str(path / training.CHECKPOINT)) as fields:
    return fields.json('validations', list)


@pytest.fixture(scope='module')
def validated(tmp_path_factory):
  path = tmp_path_factory.mktemp('validated') / 'run'
  return path, _train(path)


def test_validation_terrains_are_none_of_training_or_evaluation():
  seeds = validation.terrain_seeds(500)
  assert len(set(seeds.tolist())) == 500
  assert np.all(seeds >= validation.VALIDATION_SEEDS[0])
  assert np.all(seeds >= update.TRAINING_SEEDS[1])
  assert not set(seeds.tolist()) & set(
      evaluation.terrain_seeds(0, 1000).tolist()
  )
  np.testing.assert_array_equal(seeds, validation.terrain_seeds(500))


def test_validating_leaves_the_weights_of_the_run_unchanged(
    tmp_path, validated
):
  path, _ = validated
  plain = _train(
      tmp_path / 'plain',
      dataclasses.replace(_VALIDATED, validation=validation.ValidationConfig()),
  )
  final = policies.read(str(path / training.FINAL_POLICY))
  np.testing.assert_array_equal(final.weights, plain.weights)
  np.testing.assert_array_equal(final.obs_std, plain.obs_std)


def test_the_run_validates_at_the_start_every_k_iterations_and_the_end(
    validated,
):
  path, _ = validated
  rows = _validations(path)
  assert [row['iteration'] for row in rows] == [0, 2, 4]
  assert [row['env_steps'] for row in rows][0] == 0
  assert all(np.diff([row['env_steps'] for row in rows]) > 0)
  assert all(np.diff([row['wall_time_s'] for row in rows]) > 0)
  for row in rows:
    assert row['distance_mean'] == pytest.approx(np.mean(row['distances']))


def test_the_selected_policy_walks_the_distance_its_validation_recorded(
    validated,
):
  path, chosen = validated
  rows = _validations(path)
  best = rows[int(np.argmax([row['distance_mean'] for row in rows]))]
  assert chosen.metadata['selected_iteration'] == best['iteration']
  saved = policies.read(str(path / training.POLICY))
  np.testing.assert_array_equal(saved.weights, chosen.weights)
  # Walked again from the file, in a Composer environment.
  walked = [
      rollouts.run_rollout(spec).forward_distance
      for spec in validation.specs(saved, _VALIDATED.validation, None)
  ]
  np.testing.assert_array_equal(walked, best['distances'])
  # The starting policy (iteration 0) is the pure CPG: zero weights.
  if best['iteration'] == 0:
    assert not saved.weights.any()


def test_a_resumed_run_validates_and_selects_as_an_uninterrupted_one(
    tmp_path, validated
):
  path, chosen = validated

  def stop_after_three(figures):
    if figures['iteration'] == 2:
      raise KeyboardInterrupt  # After the third iteration's checkpoint.

  backend = lanes.BatchedBackend(1)
  with pytest.raises(KeyboardInterrupt):
    training.train(
        _VALIDATED, str(tmp_path / 'run'), backend, report=stop_after_three
    )
  backend.close()
  assert [row['iteration'] for row in _validations(tmp_path / 'run')] == [0, 2]
  resumed = _train(tmp_path / 'run', resume=True)
  np.testing.assert_array_equal(resumed.weights, chosen.weights)
  assert _validations(tmp_path / 'run') == [
      dict(row, time_s=mine['time_s'], wall_time_s=mine['wall_time_s'])
      for row, mine in zip(_validations(path), _validations(tmp_path / 'run'))
  ]


def test_without_selection_the_policy_is_the_last_iterate(tmp_path):
  config = dataclasses.replace(
      _VALIDATED,
      validation=dataclasses.replace(_VALIDATED.validation, select=False),
  )
  policy = _train(tmp_path / 'run', config)
  assert policy.metadata['selected_iteration'] == 4
  assert not (tmp_path / 'run' / training.FINAL_POLICY).exists()


def test_a_checkpoint_with_rows_missing_is_refused(tmp_path):
  _train(tmp_path / 'run', dataclasses.replace(_VALIDATED, iterations=2))
  path = tmp_path / 'run' / training.CHECKPOINT
  with np.load(path) as data:
    fields = dict(data)
  rows = json.loads(str(fields['validations']))
  fields['validations'] = json.dumps(rows[1:])
  np.savez(path, **fields)
  with pytest.raises(ValueError, match='validations'):
    _train(tmp_path / 'run', resume=True)


@pytest.mark.parametrize(
    'kwargs, message',
    [
        ({'every': -1}, 'every'),
        ({'terrains': 0}, 'terrains'),
        ({'steps': 0}, 'steps'),
        ({'every': 1.5}, 'every'),
        ({'select': True}, 'needs validations'),
        ({'select': 1}, 'bool'),
    ],
)
def test_settings_no_run_could_use_are_refused(kwargs, message):
  with pytest.raises((ValueError, TypeError), match=message):
    validation.ValidationConfig(**kwargs)
