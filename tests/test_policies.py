"""Policy files: save, load, refuse, act in the environment."""

import dataclasses
import io
import zipfile

import numpy as np
import pytest

from agents.ars import policies
from hexapod_suite import actions
from hexapod_suite import suite
from hexapod_suite import tasks


def _policy(action_space='cpg', task='flat_walk'):
  env = suite.load('hexapod', task, task_kwargs={'action_space': action_space})
  policy = policies.new_policy(env, task, action_space, 'tripod')
  rng = np.random.default_rng(0)
  policy.weights = rng.normal(scale=0.1, size=policy.weights.shape)
  policy.obs_mean = rng.normal(size=policy.observation_size)
  policy.obs_std = rng.uniform(0.5, 2.0, size=policy.observation_size)
  policy.metadata = {'iterations': 3}
  return policy


def test_save_and_read_give_the_same_policy(tmp_path):
  policy = _policy()
  path = str(tmp_path / 'p.npz')
  policy.save(path)
  again = policies.load(path)
  for field in (
      'weights',
      'obs_mean',
      'obs_std',
      'action_offset',
      'action_scale',
  ):
    np.testing.assert_array_equal(getattr(again, field), getattr(policy, field))
  assert again.observation_keys == policy.observation_keys
  assert (again.task, again.action_space, again.gait) == (
      'flat_walk',
      'cpg',
      'tripod',
  )
  assert again.metadata == {'iterations': 3}
  with np.load(path, allow_pickle=False) as data:  # No pickled objects.
    assert all(data[key].dtype != object for key in data.files)


def test_zero_weights_are_the_pure_cpg_and_the_standing_pose():
  for action_space in ('cpg', 'joints'):
    env = suite.load(
        'hexapod', 'flat_walk', task_kwargs={'action_space': action_space}
    )
    policy = policies.new_policy(env, 'flat_walk', action_space, 'tripod')
    action = policy(env.reset())
    expected = (
        np.zeros(7)
        if action_space == 'cpg'
        else env.task.walker.standing_joint_angles
    )
    np.testing.assert_allclose(action, expected)


@pytest.mark.parametrize('action_space', ['cpg', 'joints'])
def test_a_policy_drives_its_environment_like_the_viewer_would(action_space):
  policy = _policy(action_space)
  env = policy.make_environment(random=0)
  policy.reset()
  time_step = env.reset()
  spec = env.action_spec()
  for _ in range(20):
    action = policy(time_step)
    assert action.shape == spec.shape
    assert np.all(action >= spec.minimum) and np.all(action <= spec.maximum)
    time_step = env.step(action)


def test_a_policy_refuses_an_environment_it_does_not_fit():
  policy = _policy('cpg')
  joints = suite.load(
      'hexapod', 'flat_walk', task_kwargs={'action_space': 'joints'}
  )
  with pytest.raises(ValueError, match='actions of size 7'):
    policy.check_environment(joints)
  phases = suite.load(
      'hexapod', 'flat_walk', task_kwargs={'phase_observation': True}
  )
  policy.observation_keys = policy.observation_keys + ('cpg/phases',)
  with pytest.raises(ValueError, match='observation keys'):
    policy.check_environment(phases)


def test_unknown_names_and_corrupt_files_are_refused(tmp_path):
  with pytest.raises(ValueError, match="shipped policies \\['rl', 'rl_cpg'"):
    policies.load('best_policy')
  bad = tmp_path / 'bad.npz'
  bad.write_bytes(b'garbage')
  with pytest.raises(ValueError, match='Cannot read'):
    policies.load(str(bad))
  good = tmp_path / 'good.npz'
  _policy().save(str(good))
  truncated = tmp_path / 'truncated.npz'
  truncated.write_bytes(good.read_bytes()[:-100])
  with pytest.raises(ValueError, match='Cannot read'):
    policies.load(str(truncated))


def test_a_policy_with_broken_numbers_is_refused(tmp_path):
  policy = _policy()
  policy.obs_std = np.zeros_like(policy.obs_std)
  path = str(tmp_path / 'p.npz')
  policy.save(path)
  with pytest.raises(ValueError, match='non-positive'):
    policies.load(path)


@pytest.mark.parametrize(
    'name, action_space', [('rl_cpg', 'cpg'), ('rl', 'joints')]
)
def test_shipped_policies_load_and_fit_their_environment(name, action_space):
  policy = policies.load(name)
  assert policy.action_space == action_space
  assert policy.task == 'rough_walk' and policy.gait == 'tripod'
  env = policy.make_environment(random=0)
  time_step = env.reset()
  for _ in range(10):
    time_step = env.step(policy(time_step))


@pytest.mark.parametrize('name', ['rl_cpg_curriculum', 'rl_curriculum'])
def test_ladder_policies_keep_their_terrain_and_save_it(name, tmp_path):
  policy = policies.load(name)
  assert policy.task == 'terrain_walk'
  assert dict(policy.task_kwargs)['terrain'] == 'mixed'
  env = policy.make_environment(random=0)
  assert env.task.arena.difficulty == dict(policy.task_kwargs)['difficulty']
  time_step = env.reset()
  for _ in range(10):
    time_step = env.step(policy(time_step))
  path = str(tmp_path / 'copy.npz')
  policy.save(path)
  assert policies.read(path).task_kwargs == policy.task_kwargs


def test_the_callable_policy_low_passes_its_actions_per_episode():
  policy = _policy('cpg')
  env = policy.make_environment(random=1)
  time_step = env.reset()
  smooth = policy.action_filter()
  blend = policy.control_timestep / policy.action_time_constant
  previous = policy.action_offset
  for _ in range(10):
    raw = policy.act(policy.flatten(time_step.observation))
    expected = smooth(raw)
    np.testing.assert_allclose(expected, previous + blend * (raw - previous))
    np.testing.assert_allclose(policy(time_step), expected)
    previous = expected
    time_step = env.step(expected)
  # A new episode starts the filter again from the zero-weight action.
  first = env.reset()
  raw = policy.act(policy.flatten(first.observation))
  np.testing.assert_allclose(
      policy(first), policy.action_offset + blend * (raw - policy.action_offset)
  )


def test_a_batch_of_actions_is_each_observation_acting_alone():
  rng = np.random.default_rng(4)
  observations = rng.normal(size=(5, 11))
  weights = rng.normal(scale=0.1, size=(5, 3, 11))  # Mostly unclipped.
  mean, std = rng.normal(size=11), rng.uniform(0.5, 2.0, size=11)
  offset, scale = rng.normal(size=3), rng.uniform(0.5, 2.0, size=3)
  batch = policies.linear_action(
      observations, weights, mean, std, offset, scale
  )
  for i in range(5):
    np.testing.assert_array_equal(
        batch[i],
        policies.linear_action(
            observations[i], weights[i], mean, std, offset, scale
        ),
    )
  expected = offset + scale * np.clip(
      np.einsum('nao,no->na', weights, (observations - mean) / std), -1, 1
  )
  np.testing.assert_allclose(batch, expected, rtol=1e-12, atol=1e-12)


def _saved(tmp_path) -> str:
  path = str(tmp_path / 'policy.npz')
  _policy().save(path)
  return path


def _rewritten(path: str, field: str, value) -> str:
  """The policy file at `path` with `field` set to `value` (None: gone)."""
  with np.load(path) as data:
    fields = {key: data[key] for key in data.files}
  if value is None:
    del fields[field]
  else:
    fields[field] = value
  with open(path, 'wb') as f:
    np.savez(f, **fields)
  return path


_BAD_FIELDS = [
    ('format_version', 2),
    ('format_version', 1.0),
    ('weights', np.zeros((7, 51), complex)),
    ('weights', np.zeros(357)),
    ('weights', np.zeros((7, 51), int)),
    ('weights', np.zeros((7, 0))),
    ('weights', np.full((7, 51), np.nan)),
    ('weights', None),
    ('obs_mean', np.zeros(50)),
    ('obs_mean', np.full(51, np.inf)),
    ('obs_std', np.full(51, -1.0)),
    ('obs_std', np.full(51, np.nan)),
    ('obs_std', np.ones(51, np.float128)),
    ('observation_keys', np.array(['a', 'a'])),
    ('observation_keys', np.array(['a', ''])),
    ('observation_keys', np.array([1, 2])),
    ('observation_keys', np.array([['a', 'b']])),
    ('observation_keys', np.array([f'key{i}' for i in range(52)])),
    ('action_offset', np.zeros(6)),
    ('action_offset', np.zeros(7, complex)),
    ('action_scale', np.zeros(7)),
    ('action_scale', np.ones(7, bool)),
    ('task', 'swim'),
    ('task', np.array(['rough_walk'])),
    ('task', 3),
    ('action_space', 'torques'),
    ('gait', 'gallop'),
    ('metadata', 'not json'),
    ('metadata', '[1, 2]'),
    ('metadata', '[' * 100_000),
    ('task_kwargs', '["mixed"]'),
    ('action_time_constant', -0.05),
    ('action_time_constant', np.inf),
    ('action_time_constant', np.nan),
    ('action_time_constant', 0.05j),
    ('action_time_constant', np.array([0.05, 0.05])),
    ('control_timestep', 0.0),
    ('control_timestep', -0.01),
    ('control_timestep', 0.02),
    ('control_timestep', np.nan),
    ('control_timestep', '0.01'),
    ('control_timestep', None),
]


@pytest.mark.parametrize(
    'field, value',
    _BAD_FIELDS,
    ids=[f'{f}-{i}' for i, (f, _) in enumerate(_BAD_FIELDS)],
)
def test_a_bad_field_is_refused_naming_the_file_and_the_field(
    tmp_path, field, value
):
  path = _rewritten(_saved(tmp_path), field, value)
  with pytest.raises(ValueError) as error:
    policies.load(path)
  assert path in str(error.value) and repr(field) in str(error.value)


def test_a_zero_control_timestep_would_have_frozen_the_policy_to_the_cpg():
  # Why the step is checked: the filter then never leaves the offset.
  policy = _policy()
  policy.control_timestep = 0.0
  smooth = policy.action_filter()
  action = smooth(np.ones(policy.action_size))
  np.testing.assert_array_equal(action, policy.action_offset)


def _with_header(path: str, field: str, shape: tuple[int, ...]) -> str:
  """`field` replaced by a member whose header declares `shape` of float64
  but which holds only a few bytes."""
  header = io.BytesIO()
  np.lib.format.write_array_header_1_0(
      header, {'descr': '<f8', 'fortran_order': False, 'shape': shape}
  )
  with np.load(path) as data:
    fields = {key: data[key] for key in data.files if key != field}
  with zipfile.ZipFile(path, 'w') as archive:
    for key, value in fields.items():
      with archive.open(f'{key}.npy', 'w') as f:
        np.lib.format.write_array(f, value)
    archive.writestr(f'{field}.npy', header.getvalue() + b'\0' * 64)
  return path


def test_a_header_declaring_a_huge_array_is_refused_before_allocating(tmp_path):
  path = _with_header(_saved(tmp_path), 'weights', (10**6, 10**6))
  with pytest.raises(ValueError, match="'weights'.*more than the file"):
    policies.load(path)
  # A header within reason but longer than the member: refused alike.
  (tmp_path / 'other').mkdir()
  path = _with_header(_saved(tmp_path / 'other'), 'obs_mean', (51,))
  with pytest.raises(ValueError, match="'obs_mean'.*more than the file"):
    policies.load(path)


@pytest.mark.parametrize('what', ['a directory', 'an .npy array', 'text'])
def test_a_path_that_is_no_policy_file_is_refused(tmp_path, what):
  path = tmp_path / 'policy.npz'
  if what == 'a directory':
    path.mkdir()
  elif what == 'an .npy array':
    with open(path, 'wb') as f:
      np.save(f, np.zeros(3))
  else:
    path.write_text('weights = 0')
  with pytest.raises(ValueError, match='Cannot read the policy file'):
    policies.load(str(path))


def test_float32_arrays_are_read_as_the_float64_numbers_they_hold(tmp_path):
  path = _saved(tmp_path)
  weights = np.random.default_rng(1).normal(size=(7, 51)).astype(np.float32)
  policy = policies.load(_rewritten(path, 'weights', weights))
  assert policy.weights.dtype == np.float64
  np.testing.assert_array_equal(policy.weights, weights)


@pytest.mark.parametrize('name', sorted(policies.SHIPPED))
def test_shipped_policies_read_as_the_very_arrays_they_hold(name):
  policy = policies.load(name)
  with np.load(policies.SHIPPED[name]) as data:
    for field in (
        'weights',
        'obs_mean',
        'obs_std',
        'action_offset',
        'action_scale',
    ):
      assert getattr(policy, field).dtype == data[field].dtype == np.float64
      np.testing.assert_array_equal(getattr(policy, field), data[field])
  assert policy.control_timestep == tasks.CONTROL_TIMESTEP
  assert policy.action_time_constant == actions.ACTION_TIME_CONSTANT


def _walked_actions(policy, task_kwargs, steps):
  env = policy.make_environment(random=3, **task_kwargs)
  time_step, taken = env.reset(), []
  policy.reset()
  for _ in range(steps):
    taken.append(policy(time_step))
    time_step = env.step(taken[-1])
  return np.array(taken), env


def test_a_policy_switched_on_damage_acts_as_intact_until_a_leg_is_found(
    tmp_path,
):
  intact = policies.load('rl_cpg')
  damaged = dataclasses.replace(
      intact,
      weights=-0.5 * intact.weights,
      task_kwargs=(('damage_reflex', True),),
  )
  switched = policies.switched_on_damage(intact, damaged)
  switched.save(tmp_path / 'switched.npz')
  switched = policies.read(str(tmp_path / 'switched.npz'))
  assert dict(switched.task_kwargs) == {
      'damage_reflex': True,
      'reflex_observation': True,
  }
  # Intact, the very actions of the intact policy.
  alone, _ = _walked_actions(intact, {'damage_reflex': True}, 300)
  both, _ = _walked_actions(switched, {}, 300)
  np.testing.assert_array_equal(both, alone)
  # Damaged, the same until the reflex finds the leg, then others.
  struck = {'damage': {'leg': 'left_front', 'kind': 'lost', 'at': 1.0}}
  alone, _ = _walked_actions(intact, dict(struck, damage_reflex=True), 300)
  both, env = _walked_actions(switched, struck, 300)
  fired = env.reflex_fired_at
  assert fired is not None and 100 < fired < 300
  np.testing.assert_array_equal(both[:fired], alone[:fired])
  assert not np.allclose(both[fired + 1 :], alone[fired + 1 :])


def test_only_policies_of_one_environment_switch_on_damage():
  intact = policies.load('rl_cpg')
  with pytest.raises(ValueError, match='damage_reflex'):
    policies.switched_on_damage(intact, intact)
  with pytest.raises(ValueError, match='gait'):
    policies.switched_on_damage(
        intact,
        dataclasses.replace(
            policies.load('rl_cpg_wave'),
            task_kwargs=(('damage_reflex', True),),
        ),
    )
