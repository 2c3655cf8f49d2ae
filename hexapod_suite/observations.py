"""The paper's observation o_t = {phi, omega, v, S, tau, theta_dot}, Section
3.1.

Pure functions of raw sensor arrays (compiled, `compiled.formula`), so that
the Composer walker and any batched engine compute the observation the same
way. A leading batch shape `...` is allowed everywhere.
"""

import numpy as np

from hexapod_suite import compiled

# Normal force (N) above which a foot counts as touching the ground: about 1%
# of the load one foot carries when three feet hold the 2.4 kg robot.
CONTACT_FORCE_THRESHOLD = 0.1


@compiled.formula
def attitude_from_quaternion(quaternion: np.ndarray) -> np.ndarray:
  """Body Euler angles phi = (phi_x, phi_y, phi_z) (..., 3) from (..., 4) wxyz.

  The convention of PyBullet, the paper's simulator: R = Rz(phi_z) Ry(phi_y)
  Rx(phi_x), each angle a rotation about a world axis. The paper labels phi_x
  roll and phi_y pitch (Table 2); phi_z is the heading, 0 when the robot faces
  world +y.
  """
  w, x, y, z = (
      quaternion[..., 0],
      quaternion[..., 1],
      quaternion[..., 2],
      quaternion[..., 3],
  )
  attitude = np.empty(quaternion.shape[:-1] + (3,))
  attitude[..., 0] = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
  attitude[..., 1] = np.arcsin(
      np.minimum(np.maximum(2 * (w * y - z * x), -1.0), 1.0)
  )
  attitude[..., 2] = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
  return attitude


@compiled.formula
def servo_torques(
    targets: np.ndarray,
    angles: np.ndarray,
    velocities: np.ndarray,
    gain: np.ndarray,
    bias: np.ndarray,
    force_range: np.ndarray,
) -> np.ndarray:
  """The torques tau (..., n) that position servos apply at this instant.

  MuJoCo's affine actuator on a joint (gear 1): gain * target + bias_0 +
  bias_1 * angle + bias_2 * velocity, within the force range (for a servo
  of stiffness kp and damping kv: kp (target - angle) - kv velocity). MuJoCo
  computes its actuator forces, and its actuatorfrc sensors, in the
  acceleration stage, which after `mj_step` describes the start of the last
  substep; the servo law gives them at the state the other sensors read.
  """
  force = gain * targets + (
      bias[..., 0] + bias[..., 1] * angles + bias[..., 2] * velocities
  )
  return np.minimum(np.maximum(force, force_range[..., 0]), force_range[..., 1])


@compiled.formula
def foot_contacts(touch_forces: np.ndarray) -> np.ndarray:
  """The 6-D boolean touchdown vector S (..., 6), as floats 0 or 1."""
  return (touch_forces > CONTACT_FORCE_THRESHOLD).astype(np.float64)
