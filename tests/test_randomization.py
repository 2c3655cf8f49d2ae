"""Dynamics randomisation: each option does to the simulation what it says."""

import engines
import numpy as np
import pytest

from hexapod_suite import randomization
from hexapod_suite import suite

_STEPS = 150  # 1.5 s of the pure CPG tripod.
# Every option on, pushes often enough to meet several in a short walk.
_EVERY_OPTION = {
    'friction': [0.4, 1.2],
    'payload': [0.0, 1.0],
    'com_shift': [0.0, 0.03],
    'servo_gain': [0.6, 1.0],
    'force_limit': [0.6, 1.0],
    'latency': [0.02, 0.04],
    'push': [0.2, 0.5],
    'push_every': 0.4,
    'observation_noise': 1.0,
}


def _env(options, seed=1, task='rough_walk', **task_kwargs):
  return suite.load(
      'hexapod',
      task,
      task_kwargs=dict(random=seed, randomization=options, **task_kwargs),
  )


def _walk(env, steps=_STEPS):
  """The pure CPG's episode: each step's observation and torso position."""
  env.reset()
  zero = np.zeros(env.action_spec().shape)
  observations, positions = [], []
  torso = env.physics.bind(env.task.walker.root_body)
  for _ in range(steps):
    observations.append(env.step(zero).observation)
    positions.append(np.array(torso.xpos))
  return observations, np.array(positions)


@pytest.mark.parametrize(
    'options, match',
    [
        ({'gravity': [0, 1]}, "unknown options \\['gravity'\\]"),
        ({'friction': [0.0, 1.0]}, 'friction'),
        ({'friction': [1.2, 0.5]}, 'friction'),
        ({'friction': 0.5}, 'friction'),
        ({'payload': [-1.0, 1.0]}, 'payload'),
        ({'latency': [0.0, float('nan')]}, 'latency'),
        ({'servo_gain': [0.0, 1.0]}, 'servo_gain'),
        ({'push_every': 0.0}, 'push_every'),
        ({'observation_noise': -1.0}, 'observation_noise'),
    ],
)
def test_a_bad_randomization_is_refused_naming_it(options, match):
  with pytest.raises(ValueError, match=match):
    suite.load('hexapod', 'rough_walk', task_kwargs={'randomization': options})


def test_a_randomization_that_is_not_a_dict_is_a_type_error():
  with pytest.raises(TypeError, match='randomization'):
    suite.load('hexapod', 'rough_walk', task_kwargs={'randomization': [0.5]})


def test_the_model_takes_each_episode_s_draw_and_the_next_reset_another():
  options = {
      'friction': [0.3, 1.5],
      'payload': [0.5, 1.0],
      'com_shift': [0.02, 0.04],
      'servo_gain': [0.5, 0.9],
      'force_limit': [0.5, 0.9],
  }
  env, intact_env = _env(options), _env(None)
  intact_env.reset()
  intact = intact_env.physics.model
  env.reset()
  model, task = env.physics.model, env.task
  parts, drawn = task.model_parts, []
  for _ in range(3):
    dynamics = task.dynamics
    for name, value in (
        ('friction', dynamics.friction),
        ('payload', dynamics.payload),
        ('servo_gain', dynamics.servo_gain),
        ('force_limit', dynamics.force_limit),
    ):
      low, high = options[name]
      assert low <= value <= high
    np.testing.assert_array_equal(
        model.geom_friction[parts.contact_geoms, 0], dynamics.friction
    )
    torso = parts.torso
    assert model.body_mass[torso] == intact.body_mass[torso] + dynamics.payload
    shift = model.body_ipos[torso, :2] - intact.body_ipos[torso, :2]
    np.testing.assert_allclose(shift, dynamics.com_shift, atol=1e-15)
    assert np.all(np.abs(shift) <= 0.04)
    # The constants that follow: the walker's weight includes the payload.
    assert env.physics.bind(task.walker.root_body).subtreemass == pytest.approx(
        intact.body_subtreemass[torso] + dynamics.payload
    )
    a = parts.actuators
    np.testing.assert_allclose(
        model.actuator_gainprm[a, 0],
        intact.actuator_gainprm[a, 0] * dynamics.servo_gain,
    )
    np.testing.assert_allclose(
        model.actuator_biasprm[a, 1:3],
        intact.actuator_biasprm[a, 1:3] * dynamics.servo_gain,
    )
    np.testing.assert_allclose(
        model.actuator_forcerange[a],
        intact.actuator_forcerange[a] * dynamics.force_limit,
    )
    drawn.append(dynamics)
    env.reset()
  assert len(set(drawn)) == 3
  again = _env(options)
  again.reset()
  assert again.task.dynamics == drawn[0]


def test_randomization_keeps_the_ground_and_start_of_the_seed():
  plain, randomized = _env(None), _env(_EVERY_OPTION)
  for env in (plain, randomized):
    env.reset()
  np.testing.assert_array_equal(
      plain.task.arena.heights, randomized.task.arena.heights
  )
  np.testing.assert_array_equal(
      plain.task.start_position, randomized.task.start_position
  )


def test_friction_near_zero_lets_the_feet_slip_and_the_walk_fall_short():
  # A slow walk needs little grip: on flat ground the pure tripod loses
  # distance only below about 0.005 (docs/randomization.md).
  def walked(friction):
    env = _env({'friction': [friction, friction]}, task='flat_walk')
    _, positions = _walk(env, steps=1000)
    return positions[-1, 1] - positions[0, 1]

  assert walked(0.001) < 0.5 * walked(1.0)
  # On friction 1 (the model's own) the walk is the plain one's.
  _, grip = _walk(_env({'friction': [1.0, 1.0]}), steps=200)
  _, plain = _walk(_env(None), steps=200)
  np.testing.assert_array_equal(grip, plain)


def test_a_target_reaches_the_servos_latency_steps_after_it_is_sent():
  env = _env({'latency': [0.03, 0.03]})
  env.reset()
  assert env.task.dynamics.latency_steps == 3
  sent, arrived = [], []
  actuators = env.task.walker.layout(env.physics).actuators
  rng = np.random.RandomState(0)
  for _ in range(10):
    env.step(rng.uniform(-1, 1, 7))
    sent.append(env.joint_targets)
    arrived.append(np.array(env.physics.data.ctrl[actuators]))
  standing = env.task.walker.standing_joint_angles
  for k in range(3):
    np.testing.assert_array_equal(arrived[k], standing)
  for k in range(3, 10):
    np.testing.assert_array_equal(arrived[k], sent[k - 3])


def test_a_push_changes_the_torso_velocity_by_its_draw_and_nothing_before():
  options = {'push': [0.4, 0.4], 'push_every': 0.5}
  pushed_env = _env(options)
  _, pushed = _walk(pushed_env, steps=60)
  _, plain = _walk(_env(None), steps=60)
  (first_push, vx, vy), *_ = pushed_env.task.dynamics.pushes
  assert first_push == 50 and np.hypot(vx, vy) == pytest.approx(0.4)
  np.testing.assert_array_equal(pushed[:first_push], plain[:first_push])
  # One control step after the push the torso has moved about v * dt more.
  moved = (pushed - plain)[first_push, :2]
  dt = pushed_env.control_timestep()
  np.testing.assert_allclose(
      moved, np.array([vx, vy]) * dt, atol=0.3 * 0.4 * dt
  )


def test_observation_noise_has_legged_gym_s_scales_and_moves_no_body():
  strength = 0.5
  noisy_observations, noisy_path = _walk(
      _env({'observation_noise': strength}), steps=300
  )
  clean_observations, clean_path = _walk(_env(None), steps=300)
  # The pure CPG does not read its observation: the same walk.
  np.testing.assert_array_equal(noisy_path, clean_path)
  for key in noisy_observations[0]:
    difference = np.array(
        [
            n[key] - c[key]
            for n, c in zip(noisy_observations, clean_observations)
        ]
    )
    scale = randomization.NOISE_SCALES.get(key, 0.0) * strength
    if scale == 0:
      np.testing.assert_array_equal(difference, 0, err_msg=key)
    else:
      assert np.std(difference) == pytest.approx(scale, rel=0.1), key
      assert abs(np.mean(difference)) < 0.1 * scale, key


@pytest.mark.parametrize(
    'task, task_kwargs',
    [
        ('rough_walk', {}),
        (
            'rough_walk',
            {
                'damage': {'leg': 'random', 'kind': 'passive', 'at': 0.3},
                'damage_reflex': True,
            },
        ),
        ('terrain_walk', {'terrain': 'steps', 'action_space': 'joints'}),
    ],
)
def test_the_batched_engine_walks_randomization_as_the_composer_task(
    task, task_kwargs
):
  size = 18 if task_kwargs.get('action_space') == 'joints' else 7
  actions = np.random.RandomState(0).uniform(-1, 1, (100, 3, size))
  if size == 18:
    actions *= 0.3
  # Seed 1 twice: the batch copies a repeated seed's reset.
  _, envs = engines.walk_both(
      task,
      dict(task_kwargs, randomization=_EVERY_OPTION, time_limit=1.0),
      [1, 2, 1],
      actions,
  )
  assert all(
      e.task.dynamics.pushes and e.task.dynamics.latency_steps for e in envs
  )


def test_a_hashable_randomization_is_what_engines_are_keyed_by():
  parsed = randomization.parse(_EVERY_OPTION)
  assert parsed == randomization.parse(dict(_EVERY_OPTION))
  assert hash(parsed) == hash(randomization.parse(dict(_EVERY_OPTION)))
  assert randomization.parse(parsed) is parsed


def test_gymnasium_environments_walk_the_randomized_robot():
  gym_envs = pytest.importorskip('hexapod_suite.gym_envs')
  from hexapod_suite import gym_vector  # noqa: PLC0415  Gymnasium's extra.

  kwargs = {'randomization': _EVERY_OPTION, 'time_limit': 0.5}
  single = gym_envs.HexapodEnv('rough_walk', **kwargs)
  vector = gym_vector.HexapodVectorEnv(2, 'rough_walk', **kwargs)
  observation, _ = single.reset(seed=3)
  observations, _ = vector.reset(seed=[3, 4])
  np.testing.assert_array_equal(observations[0], observation)
  for _ in range(45):  # Past the first push, at 0.4 s.
    action = single.action_space.sample()
    observation, reward, *_ = single.step(action)
    observations, rewards, *_ = vector.step(np.stack([action, action]))
    np.testing.assert_array_equal(observations[0], observation)
    assert rewards[0] == reward
  single.close()
  vector.close()
