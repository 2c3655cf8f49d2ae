"""The walking tasks: start, termination, determinism and standing still."""

from dm_control import composer
from dm_control import mjcf
import dm_env
import faults
import mujoco
import numpy as np
import pytest

from hexapod_suite import rewards
from hexapod_suite import suite
from hexapod_suite import tasks
from hexapod_suite import terrain
from hexapod_suite import walker as walker_module


def _load(task='rough_walk', seed=0, **kwargs):
  """The joint-space environment: these tests drive the servos directly."""
  return suite.load(
      'hexapod',
      task,
      task_kwargs={'random': seed, 'action_space': 'joints', **kwargs},
  )


def _quaternion_about(axis, angle):
  quaternion = np.zeros(4)
  quaternion[0], quaternion[1 + axis] = np.cos(angle / 2), np.sin(angle / 2)
  return quaternion


def _step_from_state(env, position=None, quaternion=None):
  """Puts the torso at a constructed pose and takes one control step."""
  physics, walker = env.physics, env.task.walker
  free_joint = physics.bind(mjcf.get_frame_freejoint(walker.mjcf_model))
  with physics.reset_context():
    if position is not None:
      free_joint.qpos[:3] = position
    if quaternion is not None:
      free_joint.qpos[3:] = quaternion
    free_joint.qvel = 0.0
  return env.step(walker.standing_joint_angles)


def test_robot_starts_standing_on_the_terrain_facing_plus_y():
  env = _load(seed=0)
  for _ in range(20):
    time_step = env.reset()
    physics, walker = env.physics, env.task.walker
    assert physics.data.ncon == 0 or physics.data.contact.dist.min() > -1e-6
    np.testing.assert_allclose(
        time_step.observation['walker/attitude'], 0, atol=1e-9
    )
    torso = physics.bind(walker.root_body)
    np.testing.assert_allclose(
        torso.xmat.reshape(3, 3)[:, 1], [0, 1, 0], atol=1e-9
    )
    clearance = _ground_clearance(env)
    feet = [
        clearance[geom.full_identifier] for geom in walker.ground_contact_geoms
    ]
    assert 0 < min(feet) <= 1.5e-3  # The highest foot all but touches.
    assert max(feet) < env.task.arena.max_height + 2e-3
    assert min(clearance.values()) > 0


def _ground_clearance(env, margin=0.05):
  """Distance (m) from each walker geom within `margin` of the ground to it.

  Widens the ground's contact margin so that MuJoCo's own collider reports
  the gap of every nearby geom, then restores it.
  """
  physics = env.physics
  ground = physics.bind(env.task.arena.ground_geoms[0])
  original = float(ground.margin)
  ground.margin = margin
  try:
    mujoco.mj_collision(physics.model.ptr, physics.data.ptr)
    names = {}
    for contact in physics.data.contact:
      other = (
          contact.geom2
          if contact.geom1 == ground.element_id
          else (contact.geom1)
      )
      name = physics.model.id2name(other, 'geom')
      names[name] = min(names.get(name, np.inf), contact.dist)
  finally:
    ground.margin = original
    physics.forward()
  return names


@pytest.mark.parametrize('task', ['flat_walk', 'rough_walk'])
def test_holding_the_standing_pose_for_ten_seconds_stays_up(task):
  for seed in range(3):
    env = _load(task, seed)
    env.reset()
    walker = env.task.walker
    for _ in range(1000):
      time_step = env.step(walker.standing_joint_angles)
      assert not time_step.last(), env.task.termination_reason
    physics = env.physics
    torso = physics.bind(walker.root_body).xpos
    height = torso[2] - env.task.arena.ground_height(torso[:2])
    assert 0.13 < height < 0.16
    assert np.abs(walker.attitude(physics)).max() < 0.05
    assert np.linalg.norm(torso[:2] - env.task.start_position) < 0.03
    assert time_step.observation['walker/foot_contacts'].sum() >= 4


def test_same_seed_gives_the_same_trajectory():
  def rollout():
    env = _load(seed=11)
    rng = np.random.default_rng(0)
    stand = env.task.walker.standing_joint_angles
    time_step = env.reset()
    trajectory = [time_step.observation]
    for _ in range(150):
      time_step = env.step(stand + rng.normal(scale=0.1, size=18))
      trajectory.append(dict(time_step.observation, reward=time_step.reward))
    return trajectory

  first, second = rollout(), rollout()
  for a, b in zip(first, second):
    for key in a:
      np.testing.assert_array_equal(a[key], b[key])


def test_resets_start_from_different_states():
  env = _load(seed=2)
  heights = set()
  for _ in range(3):
    env.reset()
    heights.add(float(env.physics.bind(env.task.walker.root_body).xpos[2]))
  assert len(heights) == 3


def test_observations_are_finite_and_do_not_alias_physics():
  env = _load(seed=1)
  stand = env.task.walker.standing_joint_angles
  time_step = env.reset()
  for _ in range(20):
    previous = time_step.observation
    snapshot = {key: np.copy(value) for key, value in previous.items()}
    time_step = env.step(stand + 0.2)
    for key, value in time_step.observation.items():
      assert np.all(np.isfinite(value)), key
      np.testing.assert_array_equal(previous[key], snapshot[key])
  assert len(time_step.observation) == 6
  sizes = {key: value.size for key, value in time_step.observation.items()}
  assert sum(sizes.values()) == 3 + 3 + 3 + 6 + 18 + 18


@pytest.mark.parametrize(
    'axis, reason', [(0, 'roll'), (1, 'pitch'), (2, 'yaw')]
)
def test_attitude_beyond_its_limit_is_a_failure(axis, reason):
  env = _load('flat_walk')
  env.reset()
  limits = env.task.limits
  limit = (limits.max_roll, limits.max_pitch, limits.max_yaw)[axis]
  time_step = _step_from_state(
      env, position=(0, 0, 0.3), quaternion=_quaternion_about(axis, limit + 0.1)
  )
  assert time_step.last()
  assert time_step.discount == 0.0
  assert env.task.termination_reason == reason
  assert env.task.termination.is_failure


def test_attitude_within_limits_goes_on():
  env = _load('flat_walk')
  env.reset()
  time_step = _step_from_state(
      env, position=(0, 0, 0.16), quaternion=_quaternion_about(0, 0.2)
  )
  assert time_step.mid()
  assert env.task.termination_reason is None


def test_flipped_robot_is_a_failure():
  env = _load('flat_walk')
  env.reset()
  time_step = _step_from_state(
      env, position=(0, 0, 0.3), quaternion=_quaternion_about(0, np.pi)
  )
  assert time_step.last() and time_step.discount == 0.0
  assert env.task.termination_reason == 'roll'


def test_lowered_body_is_a_failure():
  env = _load('rough_walk', seed=3)
  env.reset()
  start = env.task.start_position
  ground = env.task.arena.ground_height(start)
  low = env.task.limits.min_height - 0.01
  time_step = _step_from_state(env, position=(*start, ground + low))
  assert time_step.last() and time_step.discount == 0.0
  assert env.task.termination_reason == 'low_body'


def test_self_collision_is_a_failure():
  env = _load('flat_walk')
  env.reset()
  walker = env.task.walker
  # Swing the right front and left front legs towards each other.
  action = walker.standing_joint_angles
  action[0], action[3] = 0.8, -0.8
  for step in range(100):  # noqa: B007  Read after the loop.
    time_step = env.step(action)
    if time_step.last():
      break
  assert env.task.termination_reason == 'self_collision'
  assert time_step.discount == 0.0


def test_the_self_contact_sensor_ignores_ground_and_joint_neighbours():
  env = _load('flat_walk')
  env.reset()
  for _ in range(50):  # Standing: feet on the ground, legs at rest.
    env.step(env.task.walker.standing_joint_angles)
  physics = env.physics
  assert physics.data.ncon >= 6  # The feet touch the ground...
  sensor = physics.bind(env.task.walker.self_contact_sensor).sensordata[0]
  assert sensor == 0  # ...and no robot geom touches another.
  np.testing.assert_array_equal(
      rewards.self_collision(np.array([0.0, 2.0])), [False, True]
  )


def test_travelling_past_the_distance_is_not_a_failure():
  env = _load('flat_walk')
  env.reset()
  start = env.task.start_position
  far = env.task.limits.max_distance + 0.1
  time_step = _step_from_state(env, position=(start[0], start[1] + far, 0.16))
  assert time_step.last() and time_step.discount == 1.0
  assert env.task.termination_reason == 'distance'
  assert not env.task.termination.is_failure


def test_time_limit_is_not_a_failure():
  env = _load('flat_walk', time_limit=0.1)
  time_step = env.reset()
  steps = 0
  while not time_step.last():
    time_step = env.step(env.task.walker.standing_joint_angles)
    steps += 1
  assert steps == 10
  assert time_step.discount == 1.0
  assert env.task.termination_reason == 'time_limit'


def test_default_episode_is_the_papers_5000_steps():
  env = _load('flat_walk')
  assert env.task.step_limit == 5000
  assert env.task.time_limit == pytest.approx(50.0)


def test_auto_reset_after_the_last_step():
  env = _load('flat_walk', time_limit=0.05)
  env.reset()
  stand = env.task.walker.standing_joint_angles
  for _ in range(5):
    time_step = env.step(stand)
  assert time_step.last()
  time_step = env.step(stand)
  assert time_step.step_type == dm_env.StepType.FIRST
  assert env.task.termination_reason is None


def test_out_of_range_actions_are_clipped():
  env = _load('flat_walk')
  env.reset()
  spec = env.action_spec()
  env.step(np.full(18, 10.0))
  ctrl = env.physics.bind(env.task.walker.actuators).ctrl
  np.testing.assert_array_equal(ctrl, spec.maximum)


@pytest.mark.parametrize(
    'action, message',
    [
        (np.zeros(17), 'shape'),
        (np.zeros((18, 1)), 'shape'),
        (np.full(18, np.nan), 'finite'),
        (np.array([np.inf] + [0.0] * 17), 'finite'),
    ],
)
def test_bad_actions_are_refused(action, message):
  env = _load('flat_walk')
  env.reset()
  with pytest.raises(ValueError, match=message):
    env.step(action)


@pytest.mark.parametrize(
    'action', [np.zeros(18, complex), np.array(['0.1'] * 18)]
)
def test_actions_that_are_not_real_numbers_are_a_type_error(action):
  """A complex action lost its imaginary part without a word."""
  env = _load('flat_walk')
  env.reset()
  with pytest.raises(TypeError, match='must be real numbers'):
    env.step(action)


def test_a_default_episode_of_standing_lasts_exactly_5000_steps():
  env = _load('flat_walk')
  time_step = env.reset()
  stand = env.task.walker.standing_joint_angles
  steps = 0
  while not time_step.last():
    time_step = env.step(stand)
    steps += 1
  assert steps == 5000
  assert env.task.termination_reason == 'time_limit'
  assert time_step.discount == 1.0


# In CPG space MuJoCo finds the state invalid; in joint space the robot is
# flung at km/s without a warning, beyond the physical bounds.
@pytest.mark.parametrize('action_space', ['cpg', 'joints'])
def test_a_diverging_simulation_ends_the_episode_named_with_discount_0(
    action_space,
):
  env = suite.load(
      'hexapod',
      'flat_walk',
      task_kwargs={'random': 0, 'action_space': action_space},
  )
  env.reset()
  faults.absurd_servos(env.physics.model)
  action = (
      np.zeros(7)
      if action_space == 'cpg'
      else env.task.walker.standing_joint_angles
  )
  for step in range(100):  # noqa: B007  Read after the loop.
    time_step = env.step(action)
    if time_step.last():
      break
  assert time_step.last() and step < 99
  assert time_step.discount == 0.0 and time_step.reward == 0.0
  assert env.task.termination_reason == 'diverged'
  assert env.task.termination.is_failure
  assert all(
      np.isfinite(value).all() for value in time_step.observation.values()
  )
  assert env.step(action).first()  # The next episode starts as usual.


@pytest.mark.parametrize(
    'time_limit, message',
    [
        (float('inf'), 'time_limit must be positive'),
        (float('nan'), 'time_limit must be positive'),
        (10**400, 'time_limit must be positive'),
        (tasks.MAX_TIME_LIMIT * (1 + 1e-12), 'at most 3600 s'),
        (1e-9, 'at least one control step'),
    ],
)
def test_a_time_limit_out_of_range_is_a_value_error(time_limit, message):
  with pytest.raises(ValueError, match=message):
    tasks.Walk(walker_module.Hexapod(), terrain.Flat(), time_limit=time_limit)


def test_the_longest_and_the_shortest_time_limits_count_their_steps():
  assert tasks.check_time_limit(tasks.MAX_TIME_LIMIT) == 3600.0
  assert tasks.step_count(tasks.MAX_TIME_LIMIT, tasks.CONTROL_TIMESTEP) == (
      360_000
  )
  env = _load('flat_walk', time_limit=1e-3)
  assert env.task.step_limit == 1
  env.reset()
  assert env.step(env.task.walker.standing_joint_angles).last()


def test_ground_the_walker_cannot_stand_on_is_a_value_error():
  # Spikes 20 m tall every 5 cm: lifting the walker out of one leaves it in
  # the next, and drawing the episode again (a fixed terrain) cannot help.
  spikes = np.where(np.indices((41, 41)).sum(axis=0) % 2 == 0, 10.0, -10.0)
  env = suite.load(
      'hexapod',
      'terrain_walk',
      task_kwargs={'terrain': spikes, 'terrain_spacing': 0.05, 'random': 0},
      environment_kwargs={'max_reset_attempts': 2},
  )
  with pytest.raises(ValueError, match='Could not place the walker') as error:
    env.reset()
  assert isinstance(error.value, composer.EpisodeInitializationError)
