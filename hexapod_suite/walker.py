"""The hexapod as a Composer walker, with the paper's observables."""

import os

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
        self._geometry, self._standing_feet).ravel()
    self._prev_action = self._standing_qpos.copy()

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
    return base.WalkerPose(qpos=self._standing_qpos,
                           xpos=(0, 0, STANDING_HEIGHT))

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
    return tuple(self._mjcf_root.find('body', f'{leg}_foot')
                 for leg in kinematics.LEG_NAMES)

  @composer.cached_property
  def end_effectors(self):
    return self.feet

  @composer.cached_property
  def ground_contact_geoms(self):
    return tuple(self._mjcf_root.find('geom', f'{leg}_foot')
                 for leg in kinematics.LEG_NAMES)

  @composer.cached_property
  def egocentric_camera(self):
    return self._mjcf_root.find('camera', 'egocentric')

  @composer.cached_property
  def foot_touch_sensors(self):
    return tuple(self._mjcf_root.find('sensor', f'{leg}_foot_touch')
                 for leg in kinematics.LEG_NAMES)

  @composer.cached_property
  def joint_velocity_sensors(self):
    return tuple(self._mjcf_root.sensor.get_children('jointvel'))

  @composer.cached_property
  def servo_joints(self):
    """The joint each actuator drives, in actuator order."""
    return tuple(actuator.joint for actuator in self.actuators)

  def servo_parameters(self, physics):
    """(gain (18,), bias (18, 3), force range (18, 2)) of the servos, as
    `observations.servo_torques` takes them."""
    actuators = physics.bind(self.actuators)
    return (np.array(actuators.gainprm[:, 0]),
            np.array(actuators.biasprm[:, :3]),
            np.array(actuators.forcerange))

  def servo_torques(self, physics) -> np.ndarray:
    """tau: the 18 servo torques at this instant, N m (see
    `observations.servo_torques`)."""
    return observations.servo_torques(
        physics.data.ctrl[physics.bind(self.actuators).element_id],
        physics.bind(self.servo_joints).qpos,
        physics.bind(self.joint_velocity_sensors).sensordata,
        *self.servo_parameters(physics))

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

  def attitude(self, physics) -> np.ndarray:
    """Body Euler angles (phi_x, phi_y, phi_z), rad."""
    return observations.attitude_from_quaternion(
        physics.bind(self.orientation_sensor).sensordata)

  def world_velocity(self, physics) -> np.ndarray:
    """Torso linear velocity in the world frame, m/s."""
    return np.array(physics.bind(self.world_velocity_sensor).sensordata)

  @composer.cached_property
  def action_spec(self):
    ranges = self._geometry.joint_ranges.reshape(-1, 2)
    return specs.BoundedArray(
        shape=(len(ranges),), dtype=float, minimum=ranges[:, 0],
        maximum=ranges[:, 1],
        name='\t'.join(actuator.name for actuator in self.actuators))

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
    physics.data.ctrl[physics.bind(self.actuators).element_id] = action
    self._prev_action = np.array(action, dtype=float)

  @property
  def prev_action(self):
    """The joint targets of the last control step (18,), rad."""
    return self._prev_action


def standing_feet(geometry: kinematics.LegGeometry) -> np.ndarray:
  """(6, 3) foot centres of the standing stance, torso frame, m."""
  radial = np.stack([np.cos(geometry.hip_yaws), np.sin(geometry.hip_yaws),
                     np.zeros(6)], axis=-1)
  feet = geometry.hip_positions + STANDING_REACH * radial
  feet[:, 2] = geometry.foot_radius - STANDING_HEIGHT
  return feet


class HexapodObservables(legacy_base.WalkerObservables):
  """The paper's o_t (Section 3.1) plus the legacy walker observables."""

  @composer.observable
  def attitude(self):
    """phi: body Euler angles (phi_x, phi_y, phi_z), rad."""
    return observable.Generic(self._entity.attitude)

  @composer.observable
  def angular_velocity(self):
    """omega: body angular velocity from the IMU gyro, torso frame, rad/s."""
    return observable.MJCFFeature('sensordata', self._entity.gyro_sensor)

  @composer.observable
  def linear_velocity(self):
    """v: body linear velocity from the IMU velocimeter, torso frame, m/s."""
    return observable.MJCFFeature('sensordata',
                                  self._entity.velocimeter_sensor)

  @composer.observable
  def foot_contacts(self):
    """S: 1 where a foot touches the ground, in ring order."""
    def contacts(physics):
      return observations.foot_contacts(
          physics.bind(self._entity.foot_touch_sensors).sensordata)
    return observable.Generic(contacts)

  @composer.observable
  def joint_torques(self):
    """tau: the 18 servo torques, N m."""
    return observable.Generic(self._entity.servo_torques)

  @composer.observable
  def joint_velocities(self):
    """theta_dot: the 18 joint velocities, rad/s."""
    return observable.MJCFFeature('sensordata',
                                  self._entity.joint_velocity_sensors)

  @property
  def paper_observation(self):
    """The observables that make up o_t, in the paper's order."""
    return [self.attitude, self.angular_velocity, self.linear_velocity,
            self.foot_contacts, self.joint_torques, self.joint_velocities]
