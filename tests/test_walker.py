"""The robot model: structure, kinematics and the standing stance."""

from dm_control import mjcf
import mujoco
import numpy as np
import pytest

from hexapod_suite import kinematics
from hexapod_suite import walker as walker_module


@pytest.fixture(scope='module')
def hexapod():
  return walker_module.Hexapod()


@pytest.fixture(scope='module')
def model():
  return mujoco.MjModel.from_xml_path(walker_module.XML_PATH)


def test_model_compiles_and_every_element_is_named(model):
  assert (model.nq, model.nv, model.nu) == (18, 18, 18)
  for kind, count in [
      (mujoco.mjtObj.mjOBJ_BODY, model.nbody),
      (mujoco.mjtObj.mjOBJ_JOINT, model.njnt),
      (mujoco.mjtObj.mjOBJ_GEOM, model.ngeom),
      (mujoco.mjtObj.mjOBJ_SITE, model.nsite),
      (mujoco.mjtObj.mjOBJ_ACTUATOR, model.nu),
      (mujoco.mjtObj.mjOBJ_SENSOR, model.nsensor),
  ]:
    first = 1 if kind == mujoco.mjtObj.mjOBJ_BODY else 0  # Skip the world.
    names = [mujoco.mj_id2name(model, kind, i) for i in range(first, count)]
    assert all(names), f'unnamed {kind.name}'
    assert len(set(names)) == len(names)


def test_every_leg_segment_has_a_collision_geom(model):
  for leg in kinematics.LEG_NAMES:
    for segment in ('coxa', 'femur', 'tibia', 'foot'):
      geom = model.geom(f'{leg}_{segment}')
      assert geom.contype[0] and geom.conaffinity[0]
  assert model.geom('torso').contype[0]


def test_legs_are_sixty_degrees_apart(hexapod):
  geometry = hexapod.leg_geometry
  yaws = np.unwrap(geometry.hip_yaws)
  np.testing.assert_allclose(np.diff(yaws), np.pi / 3, atol=1e-9)
  np.testing.assert_allclose(
      np.linalg.norm(geometry.hip_positions, axis=1),
      np.linalg.norm(geometry.hip_positions[0]),
  )


def test_servos_are_torque_limited_position_actuators(model):
  np.testing.assert_array_equal(model.actuator_ctrlrange, model.jnt_range)
  assert np.all(model.actuator_forcelimited)
  assert np.all(model.actuator_gainprm[:, 0] > 0)


def test_forward_kinematics_matches_mujoco(hexapod, model):
  geometry = hexapod.leg_geometry
  data = mujoco.MjData(model)
  rng = np.random.default_rng(0)
  for _ in range(20):
    angles = rng.uniform(
        geometry.joint_ranges[..., 0], geometry.joint_ranges[..., 1]
    )
    data.qpos[:] = angles.ravel()
    mujoco.mj_kinematics(model, data)
    feet = np.array(
        [data.body(f'{leg}_foot').xpos for leg in kinematics.LEG_NAMES]
    )
    np.testing.assert_allclose(
        kinematics.forward_kinematics(geometry, angles), feet, atol=1e-12
    )


def test_inverse_kinematics_round_trips_the_joint_space(hexapod):
  geometry = hexapod.leg_geometry
  rng = np.random.default_rng(1)
  angles = rng.uniform(
      geometry.joint_ranges[..., 0],
      geometry.joint_ranges[..., 1],
      size=(1000, 6, 3),
  )
  feet = kinematics.forward_kinematics(geometry, angles)
  solved = kinematics.inverse_kinematics(geometry, feet)
  np.testing.assert_allclose(
      kinematics.forward_kinematics(geometry, solved), feet, atol=1e-9
  )


def test_unreachable_targets_give_valid_joint_angles(hexapod):
  geometry = hexapod.leg_geometry
  targets = np.array(
      [
          [5.0, 5.0, -5.0],
          [0.0, 0.0, 0.0],
          [0.1, 0.0, 1.0],
          [-3.0, 0.2, 0.1],
          [0.2, -0.2, -0.01],
          [0.0, 0.3, -0.3],
      ]
  )
  angles = kinematics.inverse_kinematics(geometry, targets)
  assert np.all(np.isfinite(angles))
  assert np.all(angles >= geometry.joint_ranges[..., 0])
  assert np.all(angles <= geometry.joint_ranges[..., 1])


def test_standing_stance_holds_the_torso_at_the_papers_height(hexapod):
  # Section 4.1: 0.147 m; the feet are the lowest points of the robot.
  feet = kinematics.forward_kinematics(
      hexapod.leg_geometry, hexapod.standing_joint_angles.reshape(6, 3)
  )
  foot_bottoms = feet[:, 2] - hexapod.leg_geometry.foot_radius
  np.testing.assert_allclose(
      foot_bottoms, -walker_module.STANDING_HEIGHT, atol=1e-9
  )
  physics = mjcf.Physics.from_mjcf_model(hexapod.mjcf_model)
  physics.data.qpos[:] = hexapod.standing_joint_angles
  physics.forward()
  model, data = physics.model, physics.data
  for geom in range(model.ngeom):
    axis_z = data.geom_xmat[geom].reshape(3, 3)[2, 2]
    radius, half_length = model.geom_size[geom, :2]
    if model.geom_type[geom] == mujoco.mjtGeom.mjGEOM_SPHERE:
      half_length = 0.0
    elif model.geom_type[geom] == mujoco.mjtGeom.mjGEOM_CYLINDER:
      radius, half_length = 0.0, half_length  # Level disc: its bottom face.
    lowest = data.geom_xpos[geom, 2] - abs(axis_z) * half_length - radius
    name = model.geom(geom).name
    if name.endswith('_foot'):
      assert lowest == pytest.approx(foot_bottoms.min(), abs=1e-9)
    else:
      assert lowest > foot_bottoms.min() + 0.003, name


def test_walker_exposes_its_parts(hexapod):
  assert hexapod.root_body.name == 'torso'
  assert len(hexapod.actuators) == len(hexapod.joints) == 18
  assert len(hexapod.feet) == len(hexapod.ground_contact_geoms) == 6
  assert len(hexapod.foot_touch_sensors) == 6
  assert [a.joint for a in hexapod.actuators] == list(hexapod.joints)


def test_servo_torques_are_mujocos_actuator_forces_at_the_observed_state():
  from hexapod_suite import suite  # noqa: PLC0415

  env = suite.load(
      'hexapod',
      'rough_walk',
      task_kwargs={'random': 5, 'action_space': 'joints'},
  )
  env.reset()
  physics, hexapod = env.physics, env.task.walker
  model, data = physics.model.ptr, physics.data.ptr
  servos = physics.bind(hexapod.actuators).element_id
  scratch = mujoco.MjData(model)
  rng = np.random.default_rng(0)
  saturated = 0
  for _ in range(60):
    env.step(hexapod.standing_joint_angles + rng.uniform(-0.4, 0.4, size=18))
    torques = hexapod.servo_torques(physics)
    mujoco.mj_copyData(scratch, model, data)
    mujoco.mj_forward(model, scratch)
    np.testing.assert_array_equal(torques, scratch.actuator_force[servos])
    saturated += np.sum(np.abs(torques) == 4.0)
  assert saturated > 0  # The force range was exercised.


def test_readings_are_the_named_sensors_also_inside_a_bigger_model():
  """The data layout points at the walker's own sensors, actuators and joints
  wherever the arena puts them (here after another robot's elements)."""
  from hexapod_suite import observations  # noqa: PLC0415
  from hexapod_suite import terrain  # noqa: PLC0415

  arena = terrain.Flat()
  first, second = walker_module.Hexapod(name='first'), walker_module.Hexapod(
      name='second'
  )
  for hexapod in (first, second):
    arena.attach(hexapod).add('freejoint')
  physics = mjcf.Physics.from_mjcf_model(arena.mjcf_model)
  rng = np.random.default_rng(1)
  physics.data.qpos[:] = rng.uniform(-0.3, 0.3, physics.model.nq)
  physics.data.qvel[:] = rng.uniform(-1, 1, physics.model.nv)
  physics.data.ctrl[:] = rng.uniform(-0.5, 0.5, physics.model.nu)
  physics.forward()

  def sensed(sensors):
    return np.array(physics.bind(sensors).sensordata)

  for hexapod in (first, second):
    np.testing.assert_array_equal(
        hexapod.angular_velocity(physics), sensed(hexapod.gyro_sensor)
    )
    np.testing.assert_array_equal(
        hexapod.linear_velocity(physics), sensed(hexapod.velocimeter_sensor)
    )
    np.testing.assert_array_equal(
        hexapod.world_velocity(physics), sensed(hexapod.world_velocity_sensor)
    )
    np.testing.assert_array_equal(
        hexapod.foot_touch(physics), sensed(hexapod.foot_touch_sensors)
    )
    np.testing.assert_array_equal(
        hexapod.joint_velocities(physics),
        sensed(hexapod.joint_velocity_sensors),
    )
    np.testing.assert_array_equal(
        hexapod.attitude(physics),
        observations.attitude_from_quaternion(
            sensed(hexapod.orientation_sensor)
        ),
    )
    layout = hexapod.layout(physics)
    np.testing.assert_array_equal(
        physics.data.ctrl[layout.actuators],
        physics.bind(hexapod.actuators).ctrl,
    )
    np.testing.assert_array_equal(
        physics.data.qpos[layout.servo_angles],
        physics.bind(hexapod.servo_joints).qpos,
    )
    assert layout.torso == physics.bind(hexapod.root_body).element_id
  assert first.layout(physics).gyro != second.layout(physics).gyro


def test_columns_are_slices_where_contiguous_and_indices_elsewhere():
  assert walker_module._columns([4, 5, 6]) == slice(4, 7)
  np.testing.assert_array_equal(walker_module._columns([4, 6, 5]), [4, 6, 5])
