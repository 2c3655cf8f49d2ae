"""The hexapod as a Composer walker, with the paper's observables."""

import dataclasses
import os
from typing import Sequence

from dm_control import composer
from dm_control import mjcf
from dm_control.composer.observation import observable
from dm_control.locomotion.walkers import base
from dm_control.locomotion.walkers import legacy_base
from dm_env import specs
import numpy as np

from hexapod_suite import kinematics
from hexapod_suite import observations

XML_PATH = os.path.join(os.path.dirname(__file__), 'assets', 'hexapod.xml')

# Section 4.1: the robot starts with its torso 0.147 m above the ground.
STANDING_HEIGHT = 0.147
# Horizontal hip-to-foot distance of the standing stance (m): a wide stance
# with the tibia close to vertical, leaving the CPG's strides room either way.
STANDING_REACH = 0.17


class Hexapod(legacy_base.Walker):
  """An 18-DoF hexapod with position-controlled hip, knee and ankle servos."""

  def _build(self, name='walker', initializer=None):
    super()._build(initializer=initializer)
    self._mjcf_root = mjcf.from_path(XML_PATH)
    if name:
      self._mjcf_root.model = name
    physics = mjcf.Physics.from_mjcf_model(self._mjcf_root)
    self._geometry = kinematics.leg_geometry(physics.model.ptr)
    self._standing_feet = standing_feet(self._geometry)
    self._standing_qpos = kinematics.inverse_kinematics(
        self._geometry, self._standing_feet
    ).ravel()
    self._prev_action = self._standing_qpos.copy()
    self._layout_model = None

  def _build_observables(self):
    return HexapodObservables(self)

  @property
  def mjcf_model(self):
    return self._mjcf_root

  @property
  def leg_geometry(self) -> kinematics.LegGeometry:
    return self._geometry

  @property
  def standing_joint_angles(self) -> np.ndarray:
    """(18,) joint angles of the standing pose, legs in ring order."""
    return self._standing_qpos.copy()

  @property
  def standing_feet(self) -> np.ndarray:
    """(6, 3) foot centres of the standing pose in the torso frame, m."""
    return self._standing_feet.copy()

  @property
  def upright_pose(self):
    return base.WalkerPose(
        qpos=self._standing_qpos, xpos=(0, 0, STANDING_HEIGHT)
    )

  @composer.cached_property
  def root_body(self):
    return self._mjcf_root.find('body', 'torso')

  @composer.cached_property
  def joints(self):
    return tuple(self._mjcf_root.find_all('joint'))

  @composer.cached_property
  def observable_joints(self):
    return self.joints

  @composer.cached_property
  def actuators(self):
    return tuple(self._mjcf_root.find_all('actuator'))

  @composer.cached_property
  def feet(self):
    return tuple(
        self._mjcf_root.find('body', f'{leg}_foot')
        for leg in kinematics.LEG_NAMES
    )

  @composer.cached_property
  def end_effectors(self):
    return self.feet

  @composer.cached_property
  def ground_contact_geoms(self):
    return tuple(
        self._mjcf_root.find('geom', f'{leg}_foot')
        for leg in kinematics.LEG_NAMES
    )

  @composer.cached_property
  def egocentric_camera(self):
    return self._mjcf_root.find('camera', 'egocentric')

  @composer.cached_property
  def foot_touch_sensors(self):
    return tuple(
        self._mjcf_root.find('sensor', f'{leg}_foot_touch')
        for leg in kinematics.LEG_NAMES
    )

  @composer.cached_property
  def joint_velocity_sensors(self):
    return tuple(self._mjcf_root.sensor.get_children('jointvel'))

  @composer.cached_property
  def servo_joints(self):
    """The joint each actuator drives, in actuator order."""
    return tuple(actuator.joint for actuator in self.actuators)

  @composer.cached_property
  def gyro_sensor(self):
    return self._mjcf_root.find('sensor', 'torso_gyro')

  @composer.cached_property
  def velocimeter_sensor(self):
    return self._mjcf_root.find('sensor', 'torso_velocimeter')

  @composer.cached_property
  def orientation_sensor(self):
    return self._mjcf_root.find('sensor', 'torso_quat')

  @composer.cached_property
  def self_contact_sensor(self):
    """How many contacts join two of the robot's own geoms."""
    return self._mjcf_root.find('sensor', 'self_contact')

  @composer.cached_property
  def world_velocity_sensor(self):
    return self._mjcf_root.find('sensor', 'torso_world_linvel')

  def layout(self, physics) -> 'DataLayout':
    """Where this walker's readings sit in `physics`' arrays.

    Found once per compiled model: a sensor read through a binding costs
    ~4 us, a slice of `data.sensordata` 0.4 us.
    """
    model = physics.model.ptr
    if self._layout_model is not model:
      self._layout = data_layout(self, physics)
      self._layout_model = model
    return self._layout

  def attitude(self, physics) -> np.ndarray:
    """Body Euler angles (phi_x, phi_y, phi_z), rad."""
    return observations.attitude_from_quaternion(
        physics.data.sensordata[self.layout(physics).quaternion]
    )

  def angular_velocity(self, physics) -> np.ndarray:
    """The torso gyro, torso frame, rad/s (a view into MjData)."""
    return physics.data.sensordata[self.layout(physics).gyro]

  def linear_velocity(self, physics) -> np.ndarray:
    """The torso velocimeter, torso frame, m/s (a view into MjData)."""
    return physics.data.sensordata[self.layout(physics).velocimeter]

  def world_velocity(self, physics) -> np.ndarray:
    """Torso linear velocity in the world frame, m/s (a view into MjData)."""
    return physics.data.sensordata[self.layout(physics).world_velocity]

  def foot_touch(self, physics) -> np.ndarray:
    """Normal force on each foot, ring order, N (a view into MjData)."""
    return physics.data.sensordata[self.layout(physics).foot_touch]

  def joint_velocities(self, physics) -> np.ndarray:
    """The 18 joint velocities, actuator order, rad/s (a view into MjData)."""
    return physics.data.sensordata[self.layout(physics).joint_velocities]

  def self_contacts(self, physics) -> float:
    """How many contacts join two of the robot's own geoms."""
    return physics.data.sensordata[self.layout(physics).self_contact][0]

  def servo_parameters(self, physics):
    """(gain (18,), bias (18, 3), force range (18, 2)) of the servos, as
    `observations.servo_torques` takes them."""
    model, actuators = physics.model, self.layout(physics).actuators
    return (
        model.actuator_gainprm[actuators, 0],
        model.actuator_biasprm[actuators, :3],
        model.actuator_forcerange[actuators],
    )

  def servo_angles(self, physics) -> np.ndarray:
    """The 18 angles of the joints the servos drive, actuator order, rad:
    what their encoders read (a view into MjData)."""
    return physics.data.qpos[self.layout(physics).servo_angles]

  def servo_targets(self, physics) -> np.ndarray:
    """The 18 targets the servos hold, rad (a view into MjData)."""
    return physics.data.ctrl[self.layout(physics).actuators]

  def servo_torques(self, physics) -> np.ndarray:
    """tau: the 18 servo torques at this instant, N m (see
    `observations.servo_torques`)."""
    layout, data = self.layout(physics), physics.data
    return observations.servo_torques(
        self.servo_targets(physics),
        self.servo_angles(physics),
        data.sensordata[layout.joint_velocities],
        *self.servo_parameters(physics),
    )

  @composer.cached_property
  def action_spec(self):
    ranges = self._geometry.joint_ranges.reshape(-1, 2)
    return specs.BoundedArray(
        shape=(len(ranges),),
        dtype=float,
        minimum=ranges[:, 0],
        maximum=ranges[:, 1],
        name='\t'.join(actuator.name for actuator in self.actuators),
    )

  def initialize_episode(self, physics, random_state):
    del physics, random_state  # Unused.
    self._prev_action = self._standing_qpos.copy()

  def apply_action(self, physics, action, random_state):
    """Sets the servo targets, straight into MjData.

    Written through a binding, the controls would mark the physics dirty and
    dm_control would run a full `mj_forward` at the next sensor read: one
    per control step, ~40% of its physics, for values the next `mj_step`
    recomputes anyway. So after a step the sensors are what MuJoCo's step
    leaves: positions and velocities of the new state, touch forces of the
    last substep; the torques are the servo law at the new state
    (`servo_torques`).
    """
    del random_state  # Unused.
    physics.data.ctrl[self.layout(physics).actuators] = action
    self._prev_action = np.array(action, dtype=float)

  @property
  def prev_action(self):
    """The joint targets of the last control step (18,), rad."""
    return self._prev_action


def standing_feet(geometry: kinematics.LegGeometry) -> np.ndarray:
  """(6, 3) foot centres of the standing stance, torso frame, m."""
  radial = np.stack(
      [np.cos(geometry.hip_yaws), np.sin(geometry.hip_yaws), np.zeros(6)],
      axis=-1,
  )
  feet = geometry.hip_positions + STANDING_REACH * radial
  feet[:, 2] = geometry.foot_radius - STANDING_HEIGHT
  return feet


@dataclasses.dataclass(frozen=True)
class DataLayout:
  """Columns of one compiled model's arrays that hold a walker's readings:
  slices where they are contiguous (views, no copy), else index arrays.

  Attributes:
    quaternion, gyro, velocimeter, world_velocity, foot_touch,
      joint_velocities, self_contact: its sensors' `sensordata` columns.
    actuators: its servos' rows of `ctrl` and of the actuator arrays.
    servo_angles: the `qpos` address of the joint each servo drives.
    torso: the torso's body id.
  """

  quaternion: slice | np.ndarray
  gyro: slice | np.ndarray
  velocimeter: slice | np.ndarray
  world_velocity: slice | np.ndarray
  foot_touch: slice | np.ndarray
  joint_velocities: slice | np.ndarray
  self_contact: slice | np.ndarray
  actuators: slice | np.ndarray
  servo_angles: slice | np.ndarray
  torso: int


def data_layout(walker: Hexapod, physics) -> DataLayout:
  """`walker`'s `DataLayout` in `physics`."""

  def sensor_columns(sensors):
    bound = physics.bind(sensors)
    return _columns(
        np.concatenate(
            [
                np.arange(adr, adr + dim)
                for adr, dim in zip(bound.adr, bound.dim)
            ]
        )
    )

  return DataLayout(
      quaternion=sensor_columns([walker.orientation_sensor]),
      gyro=sensor_columns([walker.gyro_sensor]),
      velocimeter=sensor_columns([walker.velocimeter_sensor]),
      world_velocity=sensor_columns([walker.world_velocity_sensor]),
      foot_touch=sensor_columns(walker.foot_touch_sensors),
      joint_velocities=sensor_columns(walker.joint_velocity_sensors),
      self_contact=sensor_columns([walker.self_contact_sensor]),
      actuators=_columns(physics.bind(walker.actuators).element_id),
      servo_angles=_columns(physics.bind(walker.servo_joints).qposadr),
      torso=int(physics.bind(walker.root_body).element_id),
  )


def _columns(index: Sequence[int] | np.ndarray) -> slice | np.ndarray:
  columns = np.asarray(index, int)
  start, stop = int(columns[0]), int(columns[0]) + len(columns)
  if np.array_equal(columns, np.arange(start, stop)):
    return slice(start, stop)
  return columns


class HexapodObservables(legacy_base.WalkerObservables):
  """The paper's o_t (Section 3.1) plus the legacy walker observables."""

  @composer.observable
  def attitude(self):
    """phi: body Euler angles (phi_x, phi_y, phi_z), rad."""
    return observable.Generic(self._entity.attitude)

  @composer.observable
  def angular_velocity(self):
    """omega: body angular velocity from the IMU gyro, torso frame, rad/s."""
    return observable.Generic(self._entity.angular_velocity)

  @composer.observable
  def linear_velocity(self):
    """v: body linear velocity from the IMU velocimeter, torso frame, m/s."""
    return observable.Generic(self._entity.linear_velocity)

  @composer.observable
  def foot_contacts(self):
    """S: 1 where a foot touches the ground, in ring order."""

    def contacts(physics):
      return observations.foot_contacts(self._entity.foot_touch(physics))

    return observable.Generic(contacts)

  @composer.observable
  def joint_torques(self):
    """tau: the 18 servo torques, N m."""
    return observable.Generic(self._entity.servo_torques)

  @composer.observable
  def joint_velocities(self):
    """theta_dot: the 18 joint velocities, rad/s."""
    return observable.Generic(self._entity.joint_velocities)

  @property
  def paper_observation(self):
    """The observables that make up o_t, in the paper's order."""
    return [
        self.attitude,
        self.angular_velocity,
        self.linear_velocity,
        self.foot_contacts,
        self.joint_torques,
        self.joint_velocities,
    ]
