"""Analytic forward and inverse kinematics of the hexapod's 3-DoF legs.

Every leg is a hip yaw joint followed by a planar knee-ankle chain (see
`assets/hexapod.xml`). The leg dimensions are read from the MJCF model, so the
XML stays the one description of the robot.

Shapes: a leading batch shape `...` is allowed everywhere; legs are the
second-to-last axis (6) and (hip, knee, ankle) or (x, y, z) the last (3).
Positions are in the torso frame (x right, y forward, z up), in metres.
"""

import math
from typing import NamedTuple

import mujoco
import numpy as np

from hexapod_suite import compiled

LEG_NAMES = (
    'right_front',
    'left_front',
    'left_middle',
    'left_rear',
    'right_rear',
    'right_middle',
)
JOINT_NAMES = ('hip', 'knee', 'ankle')


class LegGeometry(NamedTuple):
  """Dimensions of the six legs (a named tuple: compiled formulas take it).

  Attributes:
    hip_positions: (6, 3) hip joint positions in the torso frame, m.
    hip_yaws: (6,) outward direction of each leg at zero hip angle, rad from +x.
    coxa: hip-to-knee length, m.
    femur: knee-to-ankle length, m.
    tibia: ankle-to-foot-centre length, m.
    foot_radius: radius of the foot sphere, m.
    joint_ranges: (6, 3, 2) lower and upper limits of every joint, rad.
  """

  hip_positions: np.ndarray
  hip_yaws: np.ndarray
  coxa: float
  femur: float
  tibia: float
  foot_radius: float
  joint_ranges: np.ndarray


def leg_geometry(model: mujoco.MjModel, prefix: str = '') -> LegGeometry:
  """Reads the leg dimensions from a compiled model of the hexapod.

  Args:
    model: the robot alone or inside an arena.
    prefix: prepended to element names, e.g. 'walker/' inside a Composer arena.
  """

  def body(name):
    return model.body(prefix + name)

  first = LEG_NAMES[0]
  coxas = [body(f'{leg}_coxa') for leg in LEG_NAMES]
  return LegGeometry(
      hip_positions=np.array([coxa.pos for coxa in coxas]),
      hip_yaws=np.array(
          [2 * np.arctan2(coxa.quat[3], coxa.quat[0]) for coxa in coxas]
      ),
      coxa=float(body(f'{first}_femur').pos[0]),
      femur=float(body(f'{first}_tibia').pos[0]),
      tibia=float(-body(f'{first}_foot').pos[2]),
      foot_radius=float(model.geom(prefix + f'{first}_foot').size[0]),
      joint_ranges=np.array(
          [
              [
                  model.joint(prefix + f'{leg}_{joint}').range
                  for joint in JOINT_NAMES
              ]
              for leg in LEG_NAMES
          ]
      ),
  )


def forward_kinematics(
    geometry: LegGeometry, joint_angles: np.ndarray
) -> np.ndarray:
  """Foot centres (..., 6, 3) in the torso frame at joint angles
  (..., 6, 3)."""
  hip, knee, ankle = np.moveaxis(np.asarray(joint_angles, float), -1, 0)
  reach = (
      geometry.coxa
      + geometry.femur * np.cos(knee)
      + geometry.tibia * np.sin(knee + ankle)
  )
  height = geometry.femur * np.sin(knee) - geometry.tibia * np.cos(knee + ankle)
  heading = geometry.hip_yaws + hip
  offset = np.stack(
      [reach * np.cos(heading), reach * np.sin(heading), height], axis=-1
  )
  return geometry.hip_positions + offset


@compiled.formula
def inverse_kinematics(
    geometry: LegGeometry, foot_positions: np.ndarray
) -> np.ndarray:
  """Joint angles (..., 6, 3) that put the foot centres at (..., 6, 3).

  The knee-up branch is taken. A target out of reach gives the closest
  reachable pose (a stretched or folded leg), and every angle is clipped to its
  joint range, so the result is always finite and valid.
  """
  local = foot_positions - geometry.hip_positions
  across, along, height = local[..., 0], local[..., 1], local[..., 2]
  hip = _wrap(np.arctan2(along, across) - geometry.hip_yaws)
  radial = np.hypot(across, along)
  # A foot behind the hip axis is reached with the leg pointing outward and
  # the knee-ankle chain folded back under it.
  behind = np.abs(hip) > np.pi / 2
  if behind.any():
    hip = np.where(behind, _wrap(hip + np.pi), hip)
    radial = np.where(behind, -radial, radial)
  reach = radial - geometry.coxa
  femur, tibia = geometry.femur, geometry.tibia
  cos_bend = (reach**2 + height**2 - femur**2 - tibia**2) / (2 * femur * tibia)
  # Tibia relative to femur.
  bend = -np.arccos(np.minimum(np.maximum(cos_bend, -1.0), 1.0))
  angles = np.empty(hip.shape + (3,))
  angles[..., 0] = hip
  angles[..., 1] = _wrap(
      np.arctan2(height, reach)
      - np.arctan2(tibia * np.sin(bend), femur + tibia * np.cos(bend))
  )
  angles[..., 2] = bend + np.pi / 2
  ranges = geometry.joint_ranges
  return np.minimum(np.maximum(angles, ranges[..., 0]), ranges[..., 1])


@compiled.formula
def _wrap(angle):
  return (angle + np.pi) % (2 * np.pi) - np.pi


@compiled.formula
def map_to_feet(
    x: np.ndarray,
    y: np.ndarray,
    nominal_feet: np.ndarray,
    stride: np.ndarray,
    lift: float,
    stance_depth: float,
    compensation: np.ndarray,
    stride_direction: float = 0.0,
) -> np.ndarray:
  """Eq. 5: oscillator outputs (..., 6) to foot targets (..., 6, 3).

  f_x = f_x0 + k0 x sin(phi), f_y = f_y0 + k0 x cos(phi), and
  f_z = f_z0 - k1 y + b in the swing half (y < 0), f_z0 - k2 y + b in the
  stance half: the paper's f_z with y replaced by -y. The paper lifts the
  foot for y >= 0, the half that Eq. 2 runs at the stance frequency; taken
  literally the feet would be in the air for the fraction eps of the cycle
  and the robot would walk backwards.

  Args:
    x, y: oscillator outputs, (..., 6).
    nominal_feet: (6, 3) initial foot positions (f_x0, f_y0, f_z0), m.
    stride: k0 per leg (..., 6) or scalar, m per unit of x.
    lift: k1, m per unit of y.
    stance_depth: k2, m per unit of y.
    compensation: b per leg, (..., 6), m.
    stride_direction: phi, rad from the torso's +y axis towards +x.
  """
  along = stride * x
  height = -np.where(y < 0, lift, stance_depth) * y + compensation
  feet = np.empty(np.broadcast_shapes(along.shape, height.shape) + (3,))
  feet[..., 0] = along * math.sin(stride_direction)
  feet[..., 1] = along * math.cos(stride_direction)
  feet[..., 2] = height
  feet += nominal_feet
  return feet
