"""Training end to end on tiny runs: backends, resume, dead workers, errors."""

import dataclasses
import functools
import json
import os
import shutil
import signal
import subprocess
import sys
import time

import faults
import numpy as np
import pytest

from agents.ars import curriculum
from agents.ars import policies
from agents.ars import training
from agents.ars import update
from agents.ars import validation
from agents.backends import factory
from agents.backends import lanes
from agents.backends import local
from agents.backends import ray_actors
from agents.recording import rerun_log
from agents.recording import training_curves
from hexapod_suite import atomic_files

# Real processes, training runs or long episodes: not in `-m "not slow"`.
pytestmark = pytest.mark.slow

_TINY = training.TrainConfig(
    task='rough_walk',
    iterations=2,
    episode_length=40,
    seed=3,
    hyperparameters=update.ARSConfig(num_directions=3, top_directions=2),
)


def _train(tmp_path, name, backend, config=_TINY, resume=False):
  try:
    return training.train(
        config,
        str(tmp_path / name),
        backend,
        resume=resume,
        curves=training_curves.write,
    )
  finally:
    backend.close()


def _train_then_resume(tmp_path, config, first_iterations):
  """`config`'s run: its first iterations on two local workers, the rest
  resumed on the batched engine."""
  first = training.TrainConfig(
      **{**config.__dict__, 'iterations': first_iterations}
  )
  _train(tmp_path, 'resumed', local.LocalBackend(2), config=first)
  return _train(
      tmp_path, 'resumed', lanes.BatchedBackend(1), config=config, resume=True
  )


@pytest.fixture(scope='module')
def reference(tmp_path_factory):
  """The tiny run on one local worker: what every other way must give."""
  return _train(
      tmp_path_factory.mktemp('reference'), 'run', local.LocalBackend(1)
  )


def test_a_run_directory_holds_config_checkpoint_policy_and_curves(
    tmp_path, reference
):
  policy = _train(tmp_path, 'run', local.LocalBackend(2))
  run = tmp_path / 'run'
  for name in (
      training.CONFIG,
      training.CHECKPOINT,
      training.POLICY,
      training.CURVES,
  ):
    assert (run / name).exists(), name
  curves = rerun_log.read_scalars(str(run / training.CURVES))
  steps, values = curves['return/mean']
  np.testing.assert_array_equal(steps, [0, 1])
  assert np.all(np.isfinite(values))
  assert {
      'reward_terms/forward',
      'episode/falls',
      'env/steps',
      'time/iteration_s',
  } <= set(curves)
  views = {
      name for _, name, _ in rerun_log.read_views(str(run / training.CURVES))
  }
  assert {
      'Return: mean, max, min; mean best of the top directions',
      'Forward distance per rollout, m',
      'Falls and diverged rollouts',
      'Power of the 18 joints, W',
      'Reward terms, unweighted, mean per step',
      'Terrain level (difficulty, with a curriculum)',
  } <= views
  # The top directions' best returns lie between the mean and the max.
  top = curves['return/top_directions'][1]
  assert np.all(values < top) and np.all(top <= curves['return/max'][1])
  power = curves['episode/power'][1]
  np.testing.assert_array_equal(power, -curves['reward_terms/energy'][1])
  assert np.all(power > 0)
  saved = policies.read(str(run / training.POLICY))
  np.testing.assert_array_equal(saved.weights, policy.weights)
  assert not np.all(policy.weights == 0)  # It learned something.


def test_the_number_of_workers_does_not_change_the_weights(tmp_path, reference):
  policy = _train(tmp_path, 'run', local.LocalBackend(2))
  np.testing.assert_array_equal(policy.weights, reference.weights)
  np.testing.assert_array_equal(policy.obs_mean, reference.obs_mean)


def test_ray_gives_the_same_weights_as_local_processes(tmp_path, reference):
  pytest.importorskip('ray')
  policy = _train(tmp_path, 'run', ray_actors.RayBackend(2))
  np.testing.assert_array_equal(policy.weights, reference.weights)


def test_resume_ends_with_the_weights_of_an_uninterrupted_run(
    tmp_path, reference
):
  first = training.TrainConfig(**{**_TINY.__dict__, 'iterations': 1})
  _train(tmp_path, 'run', local.LocalBackend(2), config=first)
  resumed = _train(tmp_path, 'run', local.LocalBackend(2), resume=True)
  np.testing.assert_array_equal(resumed.weights, reference.weights)
  curves = rerun_log.read_scalars(str(tmp_path / 'run' / training.CURVES))
  np.testing.assert_array_equal(curves['return/mean'][0], [0, 1])


def _backend(name: str, **kwargs):
  if name == 'ray':
    ray = pytest.importorskip('ray')
    # The actors do not have tests/ on their path: send the faults by value.
    ray.cloudpickle.register_pickle_by_value(faults)
  return factory.make_backend(name, 2, **kwargs)


@pytest.mark.parametrize('backend_name', ['local', 'ray'])
def test_a_worker_that_dies_is_replaced_and_its_rollouts_redone(
    tmp_path, reference, backend_name
):
  marker = tmp_path / 'crashed'
  backend = faults.FaultyBackend(
      functools.partial(faults.crash_once_then, str(marker)),
      _backend(backend_name),
  )
  policy = _train(tmp_path, 'run', backend)
  assert marker.exists()
  assert backend.restarts == 1
  np.testing.assert_array_equal(policy.weights, reference.weights)


@pytest.mark.parametrize('backend_name', ['local', 'ray'])
def test_a_worker_that_hangs_is_stopped_and_its_rollouts_redone(
    tmp_path, reference, backend_name
):
  marker = tmp_path / 'hung'
  backend = faults.FaultyBackend(
      functools.partial(faults.hang_once_then, str(marker)),
      # Long enough for a replacement worker to start on a loaded machine.
      _backend(backend_name, job_timeout_s=20.0),
  )
  began = time.time()
  policy = _train(tmp_path, 'run', backend)
  assert marker.exists()
  assert backend.restarts >= 1 and time.time() - began < 120
  np.testing.assert_array_equal(policy.weights, reference.weights)


def test_a_rollout_that_always_kills_its_worker_stops_the_run(tmp_path):
  with pytest.raises(RuntimeError, match='killed its worker 3 times'):
    _train(
        tmp_path,
        'run',
        faults.FaultyBackend(faults.always_crash, local.LocalBackend(1)),
    )


@pytest.mark.parametrize('backend_name', ['local', 'batched'])
def test_a_worker_killed_between_iterations_is_replaced(
    tmp_path, reference, backend_name
):
  backend = factory.make_backend(backend_name, 2)
  first = training.TrainConfig(**{**_TINY.__dict__, 'iterations': 1})
  training.train(first, str(tmp_path / 'run'), backend)
  os.kill(backend.worker_pids()[0], signal.SIGKILL)
  policy = _train(tmp_path, 'run', backend, resume=True)
  np.testing.assert_array_equal(policy.weights, reference.weights)


def test_a_killed_ray_actor_is_replaced(tmp_path, reference):
  pytest.importorskip('ray')
  backend = ray_actors.RayBackend(2)
  pids = backend.worker_pids()
  os.kill(pids[0], signal.SIGKILL)
  policy = _train(tmp_path, 'run', backend)
  np.testing.assert_array_equal(policy.weights, reference.weights)


def test_an_existing_run_is_not_overwritten(tmp_path, reference):
  _train(tmp_path, 'run', local.LocalBackend(1))
  with pytest.raises(ValueError, match='--resume'):
    _train(tmp_path, 'run', local.LocalBackend(1))


def test_a_corrupt_checkpoint_is_refused(tmp_path):
  run = tmp_path / 'run'
  run.mkdir()
  (run / training.CHECKPOINT).write_bytes(b'not a checkpoint')
  with pytest.raises(ValueError, match='unreadable'):
    _train(tmp_path, 'run', local.LocalBackend(1), resume=True)


def test_a_truncated_checkpoint_is_refused(tmp_path):
  first = training.TrainConfig(**{**_TINY.__dict__, 'iterations': 1})
  _train(tmp_path, 'run', local.LocalBackend(1), config=first)
  checkpoint = tmp_path / 'run' / training.CHECKPOINT
  checkpoint.write_bytes(checkpoint.read_bytes()[:-200])
  with pytest.raises(ValueError, match='unreadable'):
    _train(tmp_path, 'run', local.LocalBackend(1), resume=True)


@pytest.mark.parametrize(
    'change, field',
    [
        ({'action_space': 'joints'}, 'action_space'),
        ({'task': 'flat_walk'}, 'task'),
        ({'gait': 'wave'}, 'gait'),
        ({'damage_reflex': True}, 'damage_reflex'),
        (
            {'conditions': {'damage': {'leg': 'left_rear', 'kind': 'lost'}}},
            'conditions',
        ),
    ],
)
def test_a_checkpoint_of_another_run_is_refused(tmp_path, change, field):
  first = training.TrainConfig(**{**_TINY.__dict__, 'iterations': 1})
  _train(tmp_path, 'run', local.LocalBackend(1), config=first)
  other = training.TrainConfig(**{**_TINY.__dict__, **change})
  with pytest.raises(ValueError, match=field):
    _train(tmp_path, 'run', local.LocalBackend(1), config=other, resume=True)


@pytest.mark.parametrize(
    'flags, name',
    [
        (['--task=swim'], 'task'),
        (['--iterations=-1'], 'iterations'),
        (['--num_directions=4', '--top_directions=5'], 'top_directions'),
        (['--backend=slurm'], 'backend'),
        (['--train_damage={"leg": 1'], 'train_damage'),
        (['--train_damage={"leg": "tail", "kind": "lost"}'], 'tail'),
        (['--damage_reflex', '--action_space=joints'], 'damage_reflex'),
        (['--train_randomization={"mass": [0, 1]}'], 'mass'),
    ],
)
def test_bad_flags_exit_nonzero_naming_the_flag(tmp_path, flags, name):
  result = subprocess.run(
      [
          sys.executable,
          '-m',
          'agents.train',
          f'--logdir={tmp_path}/run',
          *flags,
      ],
      capture_output=True,
      text=True,
      timeout=120,
  )
  assert result.returncode != 0
  assert name in result.stderr
  assert not (tmp_path / 'run').exists()


@pytest.mark.parametrize('num_workers', [1, 2])
def test_the_batched_engine_gives_the_same_weights(
    tmp_path, reference, num_workers
):
  policy = _train(tmp_path, 'run', lanes.BatchedBackend(num_workers))
  np.testing.assert_array_equal(policy.weights, reference.weights)
  np.testing.assert_array_equal(policy.obs_mean, reference.obs_mean)
  np.testing.assert_array_equal(policy.obs_std, reference.obs_std)


_CURRICULUM = training.TrainConfig(
    task='terrain_walk',
    terrain='mixed',
    schedule='curriculum',
    iterations=3,
    episode_length=60,
    seed=5,
    hyperparameters=update.ARSConfig(num_directions=3, top_directions=2),
)


@pytest.fixture(scope='module')
def curriculum_reference(tmp_path_factory):
  """A tiny curriculum run on one local worker."""
  run = tmp_path_factory.mktemp('curriculum')
  policy = _train(run, 'run', local.LocalBackend(1), config=_CURRICULUM)
  return policy, run / 'run'


def _levels(run):
  with np.load(run / training.CHECKPOINT) as data:
    return np.array(data['levels'])


def test_a_curriculum_run_is_the_same_on_every_backend_and_resumes(
    tmp_path, curriculum_reference
):
  reference, reference_run = curriculum_reference
  assert reference.task_kwargs == (('difficulty', 0.5), ('terrain', 'mixed'))
  policy = _train(
      tmp_path, 'batched', lanes.BatchedBackend(2), config=_CURRICULUM
  )
  np.testing.assert_array_equal(policy.weights, reference.weights)
  np.testing.assert_array_equal(
      _levels(tmp_path / 'batched'), _levels(reference_run)
  )
  resumed = _train_then_resume(tmp_path, _CURRICULUM, first_iterations=2)
  np.testing.assert_array_equal(resumed.weights, reference.weights)


def test_the_curriculum_level_is_logged_and_moves_with_progress(
    curriculum_reference,
):
  _, run = curriculum_reference
  curves = rerun_log.read_scalars(str(run / training.CURVES))
  steps, difficulty = curves['terrain/difficulty']
  np.testing.assert_array_equal(steps, [0, 1, 2])
  assert difficulty[0] == 0.0  # Every slot starts on the easiest level.
  # On nearly flat ground the gait makes its flat-ground pace, so slots are
  # promoted: the mean level rises and the checkpoint holds it.
  assert difficulty[2] > difficulty[0]
  levels = _levels(run)
  assert levels.shape == (3,) and levels.max() > 0
  assert np.mean(levels) / (curriculum.LEVELS - 1) >= difficulty[2]


def test_a_checkpoint_of_another_schedule_is_refused(
    tmp_path, curriculum_reference
):
  _, run = curriculum_reference
  uniform = training.TrainConfig(
      **{**_CURRICULUM.__dict__, 'schedule': 'uniform'}
  )
  with pytest.raises(ValueError, match='schedule'):
    training.train(uniform, str(run), local.LocalBackend(1), resume=True)


@pytest.mark.parametrize(
    'kwargs, message',
    [
        ({'task': 'rough_walk', 'terrain': 'steps'}, 'terrain_walk task'),
        ({'task': 'terrain_walk'}, 'terrain_walk task'),
        ({'schedule': 'curriculum'}, 'needs a terrain family'),
        (
            {'task': 'terrain_walk', 'terrain': 'cliffs'},
            'Unknown terrain family',
        ),
        (
            {
                'task': 'terrain_walk',
                'terrain': 'steps',
                'schedule': 'sometimes',
            },
            'Unknown difficulty schedule',
        ),
    ],
)
def test_inconsistent_terrain_settings_are_refused(kwargs, message):
  with pytest.raises(ValueError, match=message):
    training.TrainConfig(**kwargs)


@pytest.mark.parametrize('where', ['under a file', 'read-only filesystem'])
def test_an_unwritable_run_directory_fails_before_any_rollout(tmp_path, where):
  if where == 'under a file':
    (tmp_path / 'file').write_text('')
    logdir = tmp_path / 'file' / 'run'
  else:
    logdir = '/proc/hexapod_suite_run'
  backend = local.LocalBackend(1)
  with pytest.raises(ValueError, match=f'Cannot lock the folder.*{logdir}'):
    training.train(_TINY, str(logdir), backend)
  assert backend.worker_pids() == []  # No rollout ran.
  result = subprocess.run(
      [
          sys.executable,
          '-m',
          'agents.train',
          f'--logdir={logdir}',
          '--iterations=1',
      ],
      capture_output=True,
      text=True,
      timeout=300,
  )
  assert result.returncode != 0
  assert str(logdir) in result.stderr and 'Traceback' not in result.stderr


class _KillingAWorkerEveryOtherIteration:
  """A backend whose first worker is killed in every second iteration:
  `before` it starts, or `during` it, once the first result is in and the
  other jobs are still out."""

  def __init__(self, backend, when: str):
    self._backend = backend
    self._when = when
    self.kills = 0
    self._calls = 0

  def _kill(self, *unused_progress):
    pids = self._backend.worker_pids()
    if pids:
      os.kill(pids[0], signal.SIGKILL)
      self.kills += 1

  def run(self, jobs, progress=None):
    del progress  # Training asks for none.
    self._calls += 1
    if self._calls % 2:
      return self._backend.run(jobs)
    if self._when == 'before':
      self._kill()
      return self._backend.run(jobs)
    kills = self.kills
    return self._backend.run(
        jobs, lambda *_: self._kill() if self.kills == kills else None
    )

  def close(self):
    self._backend.close()


@pytest.fixture(scope='module')
def six_iterations(tmp_path_factory):
  config = training.TrainConfig(**{**_TINY.__dict__, 'iterations': 6})
  return config, _train(
      tmp_path_factory.mktemp('six'),
      'run',
      local.LocalBackend(1),
      config=config,
  )


@pytest.mark.parametrize('when', ['before', 'during'])
@pytest.mark.parametrize('backend_name', ['local', 'batched', 'ray'])
def test_repeatedly_killed_workers_leave_the_weights_unchanged(
    tmp_path, six_iterations, backend_name, when
):
  config, reference = six_iterations
  backend = _KillingAWorkerEveryOtherIteration(_backend(backend_name), when)
  policy = _train(tmp_path, 'run', backend, config=config)
  assert backend.kills == 3
  # A kill after a pool's last result is found at the next run, or never
  # after the final iteration's.
  assert backend._backend.restarts >= 2
  np.testing.assert_array_equal(policy.weights, reference.weights)


@pytest.mark.parametrize(
    'kwargs, name',
    [
        ({'seed': -1}, 'seed'),
        ({'seed': 1.5}, 'seed'),
        ({'seed': True}, 'seed'),
        ({'iterations': 2.5}, 'iterations'),
        ({'iterations': -1}, 'iterations'),
        ({'episode_length': 0}, 'episode_length'),
        ({'difficulty': float('nan')}, 'difficulty'),
        ({'step_size': float('inf')}, 'step_size'),
        ({'noise': float('nan')}, 'noise'),
        ({'noise': float('inf')}, 'noise'),
        ({'num_directions': 2.5, 'top_directions': 2}, 'num_directions'),
        ({'num_directions': 4, 'top_directions': 5}, 'top_directions'),
        ({'normalize_observations': 'yes'}, 'normalize_observations'),
        ({'hyperparameters': {'num_directions': 8}}, 'hyperparameters'),
        ({'task': ['rough_walk']}, 'task'),
        ({'damage_reflex': 1}, 'damage_reflex'),
        ({'reflex_observation': True}, 'reflex_observation'),
        ({'damage_reflex': True, 'action_space': 'joints'}, 'damage_reflex'),
        ({'conditions': {'payload': 1.0}}, 'payload'),
        ({'conditions': {'randomization': {'latency': [1, 0]}}}, 'latency'),
        ({'conditions': {'damage': {'leg': 'tail', 'kind': 'lost'}}}, 'tail'),
        ({'conditions': [('damage', None)]}, 'conditions'),
        ({'second_share': 0}, 'second_share'),
        (
            {'second_terrain': 'mixed', 'top_directions': 1},
            'cannot be shared between grounds',
        ),
        ({'second_terrain': 'mixed', 'second_share': 0.1}, 'none of 8'),
        ({'second_terrain': 'mixed', 'second_difficulty': 2}, 'difficulty'),
        (
            {
                'task': 'terrain_walk',
                'terrain': 'steps',
                'schedule': 'curriculum',
                'second_terrain': 'mixed',
            },
            'fixed schedule',
        ),
    ],
)
def test_a_config_that_could_not_run_is_refused_naming_the_field(kwargs, name):
  hyper = {
      key: kwargs.pop(key)
      for key in list(kwargs)
      if key in update.ARSConfig.__dataclass_fields__
  }
  with pytest.raises((ValueError, TypeError), match=name):
    if hyper:
      kwargs['hyperparameters'] = update.ARSConfig(**hyper)
    training.TrainConfig(**kwargs)


def test_numpy_numbers_in_a_config_are_stored_as_plain_ones(tmp_path):
  config = training.TrainConfig(
      seed=np.int64(3),
      iterations=np.int32(2),
      hyperparameters=update.ARSConfig(
          num_directions=np.int64(3),
          top_directions=np.uint8(2),
          step_size=np.float32(0.015),
      ),
  )
  assert type(config.seed) is int and config.seed == 3
  assert type(config.hyperparameters.top_directions) is int
  assert type(config.hyperparameters.step_size) is float
  json.dumps(config.to_json())  # numpy numbers would not serialise.


def _checkpoint_fields(run) -> dict:
  with np.load(run / training.CHECKPOINT) as data:
    return {key: data[key] for key in data.files}


def _write_fields(run, fields: dict) -> None:
  with open(run / training.CHECKPOINT, 'wb') as f:
    np.savez(f, **fields)


@pytest.fixture(scope='module')
def one_iteration(tmp_path_factory):
  """A run directory after one of _TINY's two iterations."""
  first = training.TrainConfig(**{**_TINY.__dict__, 'iterations': 1})
  root = tmp_path_factory.mktemp('one')
  _train(root, 'run', local.LocalBackend(1), config=first)
  return root / 'run'


def _history_with(row_change) -> str:
  def changed(fields):
    history = json.loads(str(fields['history']))
    row_change(history)
    return json.dumps(history)

  return changed


_LEVELS = curriculum.LEVELS
_BAD_CHECKPOINT_FIELDS = [
    ('version', lambda f: 3),
    ('version', lambda f: 1.0),
    ('config', lambda f: '[1, 2]'),
    ('config', lambda f: '{'),
    ('config', lambda f: np.array([1, 2])),
    ('weights', lambda f: f['weights'].astype(complex)),
    ('weights', lambda f: f['weights'][:, :-1]),
    ('weights', lambda f: np.full_like(f['weights'], np.nan)),
    ('stats_count', lambda f: -1.0),
    ('stats_count', lambda f: np.nan),
    ('stats_count', lambda f: 1.5),
    ('stats_count', lambda f: np.inf),
    ('stats_count', lambda f: 0.0),  # With statistics of samples.
    ('stats_mean', lambda f: np.full_like(f['stats_mean'], np.nan)),
    ('stats_mean', lambda f: f['stats_mean'][:-1]),
    ('stats_m2', lambda f: -f['stats_m2'] - 1),
    ('stats_m2', lambda f: np.full_like(f['stats_m2'], np.nan)),
    ('history', lambda f: '{"iteration": 0}'),
    ('history', lambda f: '[1]'),
    ('history', _history_with(lambda h: h[0].pop('return_mean'))),
    ('history', _history_with(lambda h: h[0].update(falls='none'))),
    ('history', _history_with(lambda h: h[0].update(iteration=5))),
    ('next_iteration', lambda f: 2),
    ('next_iteration', lambda f: -1),
    ('next_iteration', lambda f: 1.0),
    ('next_iteration', lambda f: np.uint64(2**64 - 1)),
    ('levels', lambda f: np.full(3, np.nan)),
    ('levels', lambda f: np.full(3, _LEVELS)),
    ('levels', lambda f: np.full(3, -1)),
    ('levels', lambda f: np.zeros(2, int)),
    ('stats_m2', lambda f: None),
    ('history', lambda f: None),
    # Version 2 holds every field that version 1 could lack.
    ('levels', lambda f: None),
    ('validations', lambda f: None),
    ('best_weights', lambda f: None),
    (
        'config',
        lambda f: json.dumps(
            {
                k: v
                for k, v in json.loads(str(f['config'])).items()
                if k != 'schedule'
            }
        ),
    ),
    ('history', _history_with(lambda h: h[0].pop('diverged'))),
]


@pytest.mark.parametrize(
    'field, change',
    _BAD_CHECKPOINT_FIELDS,
    ids=[f'{f}-{i}' for i, (f, _) in enumerate(_BAD_CHECKPOINT_FIELDS)],
)
def test_a_checkpoint_with_a_bad_field_is_refused_naming_file_and_field(
    tmp_path, one_iteration, field, change
):
  run = tmp_path / 'run'
  shutil.copytree(one_iteration, run)
  fields = _checkpoint_fields(run)
  value = change(fields)
  if value is None:
    del fields[field]
  else:
    fields[field] = value
  _write_fields(run, fields)
  backend = local.LocalBackend(1)
  with pytest.raises(ValueError) as error:
    _train(tmp_path, 'run', backend, resume=True)
  message = str(error.value)
  assert str(run / training.CHECKPOINT) in message
  assert repr(field) in message, message
  assert backend.worker_pids() == []  # No rollout ran.


def _as_version_1(fields: dict) -> dict:
  """A version-1 file of the same run from before curricula, validation
  and counting diverged rollouts apart."""
  config = json.loads(str(fields['config']))
  history = json.loads(str(fields['history']))
  for row in history:
    assert row.pop('diverged') == 0
  dropped = (
      'levels',
      'validations',
      'best_weights',
      'best_stats_count',
      'best_stats_mean',
      'best_stats_m2',
  )
  return dict(
      {k: v for k, v in fields.items() if k not in dropped},
      version=1,
      history=json.dumps(history),
      config=json.dumps(
          {
              k: v
              for k, v in config.items()
              if k not in ('schedule', 'terrain', 'difficulty')
              and not k.startswith('validation_')
          }
      ),
  )


def test_a_version_1_checkpoint_resumes_to_the_same_weights(
    tmp_path, one_iteration, reference
):
  run = tmp_path / 'run'
  shutil.copytree(one_iteration, run)
  _write_fields(run, _as_version_1(_checkpoint_fields(run)))
  resumed = _train(tmp_path, 'run', local.LocalBackend(1), resume=True)
  np.testing.assert_array_equal(resumed.weights, reference.weights)
  np.testing.assert_array_equal(resumed.obs_mean, reference.obs_mean)
  fields = _checkpoint_fields(run)  # Written again, as version 2.
  assert int(fields['version']) == 2
  assert [row['diverged'] for row in json.loads(str(fields['history']))] == [
      0,
      0,
  ]
  assert {'levels', 'validations', 'best_weights'} <= set(fields)


def test_a_version_1_checkpoint_of_another_run_is_refused(
    tmp_path, one_iteration
):
  run = tmp_path / 'run'
  shutil.copytree(one_iteration, run)
  _write_fields(run, _as_version_1(_checkpoint_fields(run)))
  # A version-1 file without validation settings ran without validation.
  validated = training.TrainConfig(
      **{**_TINY.__dict__, 'validation': validation.ValidationConfig(every=1)}
  )
  with pytest.raises(ValueError, match='validation_every=0.*every=1'):
    _train(
        tmp_path, 'run', local.LocalBackend(1), config=validated, resume=True
    )


def test_a_run_without_a_curves_writer_writes_no_curves(tmp_path):
  first = training.TrainConfig(**{**_TINY.__dict__, 'iterations': 1})
  backend = local.LocalBackend(1)
  try:
    training.train(first, str(tmp_path / 'run'), backend)
  finally:
    backend.close()
  assert (tmp_path / 'run' / training.POLICY).exists()
  assert not (tmp_path / 'run' / training.CURVES).exists()


def test_resuming_with_fewer_iterations_than_done_is_refused(
    tmp_path, reference
):
  _train(tmp_path, 'run', local.LocalBackend(1))
  fewer = training.TrainConfig(**{**_TINY.__dict__, 'iterations': 1})
  with pytest.raises(ValueError, match='holds 2 iterations.*iterations=1'):
    _train(tmp_path, 'run', local.LocalBackend(1), config=fewer, resume=True)
  # As many as done: nothing more to run, the same policy written again.
  (tmp_path / 'run' / training.POLICY).unlink()
  again = _train(tmp_path, 'run', local.LocalBackend(1), resume=True)
  np.testing.assert_array_equal(again.weights, reference.weights)
  assert (
      policies.read(str(tmp_path / 'run' / training.POLICY)).metadata[
          'iterations'
      ]
      == 2
  )


def test_a_held_run_directory_is_refused_naming_the_holder(tmp_path):
  run = tmp_path / 'run'
  backend = local.LocalBackend(1)
  with atomic_files.exclusive_directory(str(run)):
    with pytest.raises(
        atomic_files.DirectoryInUse, match=f'process {os.getpid()}'
    ):
      _train(tmp_path, 'run', backend)
  assert backend.worker_pids() == []
  assert not (run / training.CHECKPOINT).exists()


def test_resuming_a_missing_run_makes_no_directory(tmp_path):
  with pytest.raises(ValueError, match='Nothing to resume'):
    _train(tmp_path, 'run', local.LocalBackend(1), resume=True)
  assert not (tmp_path / 'run').exists()


def test_a_checkpoint_that_is_a_directory_is_refused(tmp_path):
  (tmp_path / 'run' / training.CHECKPOINT).mkdir(parents=True)
  with pytest.raises(ValueError, match='unreadable.*Is a directory'):
    _train(tmp_path, 'run', local.LocalBackend(1), resume=True)
  with pytest.raises(ValueError, match='already holds a run'):
    _train(tmp_path, 'run', local.LocalBackend(1))


# A leg lost at a time drawn per episode, half the episodes spared: the
# training's episodes differ from one another, as training under damage
# wants them.
_UNDER_DAMAGE = training.TrainConfig(
    **{
        **_TINY.__dict__,
        'damage_reflex': True,
        'conditions': {
            'damage': {'kinds': ['lost'], 'probability': 0.5, 'at': [0, 0.2]}
        },
    }
)


@pytest.fixture(scope='module')
def damage_reference(tmp_path_factory):
  """A tiny run under damage on one local worker, and its directory."""
  run = tmp_path_factory.mktemp('damage')
  policy = _train(run, 'run', local.LocalBackend(1), config=_UNDER_DAMAGE)
  return policy, run / 'run'


def test_training_under_damage_walks_damaged_rollouts_and_saves_a_whole_robot(
    damage_reference, reference
):
  policy, run = damage_reference
  # The policy's own environment: the reflex, and no damage.
  assert policy.task_kwargs == (('damage_reflex', True),)
  saved = policies.load(str(run / training.POLICY))
  assert saved.task_kwargs == policy.task_kwargs
  _, specs = training.iteration_rollouts(_UNDER_DAMAGE, policy, 0, 2**20)
  assert all(
      dict(spec.policy.task_kwargs)['damage']
      == _UNDER_DAMAGE.condition_kwargs['damage']
      for spec in specs
  )
  # The same seed and directions as the intact run, walked on the damaged
  # robot: other returns, so other weights.
  assert not np.array_equal(policy.weights, reference.weights)


def test_training_under_damage_is_the_same_on_every_backend_and_resumes(
    tmp_path, damage_reference
):
  reference, _ = damage_reference
  policy = _train(
      tmp_path, 'batched', lanes.BatchedBackend(2), config=_UNDER_DAMAGE
  )
  np.testing.assert_array_equal(policy.weights, reference.weights)
  resumed = _train_then_resume(tmp_path, _UNDER_DAMAGE, first_iterations=1)
  np.testing.assert_array_equal(resumed.weights, reference.weights)


def test_a_checkpoint_from_before_the_damage_fields_resumes(tmp_path):
  first = training.TrainConfig(**{**_TINY.__dict__, 'iterations': 1})
  _train(tmp_path, 'run', local.LocalBackend(1), config=first)
  fields = _checkpoint_fields(tmp_path / 'run')
  config = json.loads(str(fields['config']))
  del config['damage_reflex'], config['conditions']
  del config['reflex_observation']
  for name in ('second_terrain', 'second_difficulty', 'second_share'):
    del config[name]
  fields['config'] = np.array(json.dumps(config))
  _write_fields(tmp_path / 'run', fields)
  resumed = _train(tmp_path, 'run', local.LocalBackend(1), resume=True)
  whole = _train(tmp_path, 'whole', local.LocalBackend(1))
  np.testing.assert_array_equal(resumed.weights, whole.weights)


# Every other direction on the ladder's mixed ground at 0.6.
_ON_TWO_GROUNDS = training.TrainConfig(
    **{
        **_TINY.__dict__,
        'hyperparameters': update.ARSConfig(num_directions=4, top_directions=2),
        'second_terrain': 'mixed',
        'second_difficulty': 0.6,
    }
)


def test_a_second_ground_walks_its_directions_and_keeps_the_tasks_policy(
    tmp_path,
):
  policy = _train(
      tmp_path, 'run', local.LocalBackend(1), config=_ON_TWO_GROUNDS
  )
  assert (policy.task, policy.task_kwargs) == ('rough_walk', ())
  _, specs = training.iteration_rollouts(_ON_TWO_GROUNDS, policy, 0, 2**20)
  grounds = [
      (spec.policy.task, dict(spec.policy.task_kwargs), spec.difficulty)
      for spec in specs
  ]
  own, second = ('rough_walk', {}, None), (
      'terrain_walk',
      {'terrain': 'mixed', 'difficulty': 0.6},
      0.6,
  )
  # Both signs of a direction on one ground; slots 1 and 3 on the second.
  assert grounds == [own, own, second, second] * 2
  one_ground = _train(
      tmp_path,
      'one_ground',
      local.LocalBackend(1),
      config=dataclasses.replace(_ON_TWO_GROUNDS, second_terrain=None),
  )
  # The same directions and terrain seeds: other returns, other weights.
  assert not np.array_equal(policy.weights, one_ground.weights)
  batched = _train(
      tmp_path, 'batched', lanes.BatchedBackend(2), config=_ON_TWO_GROUNDS
  )
  np.testing.assert_array_equal(batched.weights, policy.weights)
  resumed = _train_then_resume(tmp_path, _ON_TWO_GROUNDS, first_iterations=1)
  np.testing.assert_array_equal(resumed.weights, policy.weights)
