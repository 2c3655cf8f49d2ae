"""The paper's reward terms (Section 3.2) and termination tests (Section 3.3).

Pure functions of arrays with an optional leading batch shape `...`, compiled
(`compiled.formula`), so that the Composer task, a batched trainer and the
evaluation all compute the very same numbers, fast. Angles in rad, angular
velocities in rad/s, distances in m.
"""

import dataclasses
import enum
import numbers
from typing import Any, Callable, Mapping, NamedTuple

import numpy as np

from hexapod_suite import compiled


class RewardTerms(NamedTuple):
  """One value per term of Section 3.2, by name: the unweighted terms
  (arrays (...,)), or the weights of their sum (`total_reward`)."""

  balance: Any
  rotation: Any
  forward: Any
  energy: Any


TERM_NAMES = RewardTerms._fields
# The largest weight or delta a RewardConfig takes: a million times the
# defaults', where a step's reward is still far from overflowing (1e308 as a
# weight made it -inf).
MAX_REWARD_PARAMETER = 1e6


def _default_weights():
  # Progress outweighs the penalties about 8 to 1 for the pure CPG; how the
  # weights were chosen, and what the others learned:
  # docs/decisions/reward-weights.md.
  return {'balance': 1.0, 'rotation': 1.0, 'forward': 1.0, 'energy': 0.025}


@dataclasses.dataclass(frozen=True)
class RewardConfig:
  """How the four terms combine: r = sum_k weights[k] * r_k.

  Attributes:
    weights: one weight per name in `TERM_NAMES`; energy's is in 1/W.
    delta_attitude: delta_1 of Eq. 8, 1/rad.
    delta_rate: delta_2 of Eq. 8, s/rad.
  """

  weights: Mapping[str, float] = dataclasses.field(
      default_factory=_default_weights
  )
  delta_attitude: float = 1.0
  delta_rate: float = 0.1

  def __post_init__(self):
    if set(self.weights) != set(TERM_NAMES):
      raise ValueError(
          f'Reward weights must name exactly {TERM_NAMES}, '
          f'got {tuple(self.weights)}.'
      )
    values = list(self.weights.values()) + [
        self.delta_attitude,
        self.delta_rate,
    ]
    if not all(
        isinstance(v, numbers.Real) and not isinstance(v, bool) for v in values
    ):
      raise TypeError(f'Reward weights must be real numbers, got {self}.')
    if not (
        np.all(np.isfinite(values))
        and np.all(np.abs(values) <= MAX_REWARD_PARAMETER)
    ):
      raise ValueError(
          'Reward weights and deltas must be finite and within '
          f'+-{MAX_REWARD_PARAMETER:g}, got {self}.'
      )

  @property
  def term_weights(self) -> RewardTerms:
    """The weights by term, as `total_reward` takes them."""
    return RewardTerms(
        **{name: float(weight) for name, weight in self.weights.items()}
    )


@compiled.formula
def _sum_last(values: np.ndarray) -> np.ndarray:
  """Sum over the last axis, left to right, whatever the leading shape.

  numpy's own sum takes another order for (18,) than for rows of (n, 18),
  which changes the last bit; a batched engine must get the very same
  rewards as one episode at a time. A running sum has one order only.
  """
  total = values[..., 0] + 0.0
  for k in range(1, values.shape[-1]):
    total = total + values[..., k]
  return total


@compiled.formula
def _max_last(values: np.ndarray) -> np.ndarray:
  """Maximum over the last axis, whatever the leading shape (NaN if any is)."""
  largest = values[..., 0] + 0.0
  for k in range(1, values.shape[-1]):
    largest = np.maximum(largest, values[..., k])
  return largest


@compiled.formula
def balance_reward(
    attitude: np.ndarray, angular_velocity: np.ndarray
) -> np.ndarray:
  """Eq. 7: r_balance = |min(phi o omega, 0)|, summed over the three axes.

  Positive exactly when the body rotates back towards level (and towards the
  initial heading), which is what leg compensation should achieve.
  """
  return _sum_last(np.abs(np.minimum(attitude * angular_velocity, 0.0)))


@compiled.formula
def rotation_penalty(
    attitude: np.ndarray,
    angular_velocity: np.ndarray,
    delta_attitude: float,
    delta_rate: float,
) -> np.ndarray:
  """Eq. 8: r_rotation = -(delta_1 sum|phi| + delta_2 sum|omega|).

  Keeps Eq. 7 from being farmed by rocking the body back and forth.
  """
  return -(
      delta_attitude * _sum_last(np.abs(attitude))
      + delta_rate * _sum_last(np.abs(angular_velocity))
  )


@compiled.formula
def forward_reward(
    forward_velocity: np.ndarray, forward_distance: np.ndarray
) -> np.ndarray:
  """Eq. 9: r_forward = v + d, both along world +y.

  `forward_distance` is measured from the episode's start, so the return
  rewards covering ground early, not only being fast.
  """
  return forward_velocity + forward_distance


@compiled.formula
def energy_penalty(
    joint_torques: np.ndarray, joint_velocities: np.ndarray
) -> np.ndarray:
  """Eq. 10: the mechanical power of the 18 joints, as a penalty (W).

  The paper writes sum(tau_i * theta_dot_i); a servo cannot bank the negative
  work of braking, so each joint's power counts by its magnitude.
  """
  return -_sum_last(np.abs(joint_torques * joint_velocities))


def reward_terms(
    config: RewardConfig,
    attitude,
    angular_velocity,
    forward_velocity,
    forward_distance,
    joint_torques,
    joint_velocities,
) -> dict[str, np.ndarray]:
  """The four unweighted terms of Section 3.2, keyed by `TERM_NAMES`."""
  return paper_terms(
      attitude,
      angular_velocity,
      forward_velocity,
      forward_distance,
      joint_torques,
      joint_velocities,
      config.delta_attitude,
      config.delta_rate,
  )._asdict()


@compiled.formula
def paper_terms(
    attitude,
    angular_velocity,
    forward_velocity,
    forward_distance,
    joint_torques,
    joint_velocities,
    delta_attitude,
    delta_rate,
) -> RewardTerms:
  """`reward_terms`, in one compiled call."""
  return RewardTerms(
      balance=balance_reward(attitude, angular_velocity),
      rotation=rotation_penalty(
          attitude, angular_velocity, delta_attitude, delta_rate
      ),
      forward=forward_reward(forward_velocity, forward_distance),
      energy=energy_penalty(joint_torques, joint_velocities),
  )


@compiled.formula
def total_reward(terms: RewardTerms, weights: RewardTerms) -> np.ndarray:
  """r = sum_k weights_k * r_k: the reward the agent receives.

  Added in `TERM_NAMES` order, which fixes its rounding.
  """
  return (
      0.0
      + weights.balance * terms.balance
      + weights.rotation * terms.rotation
      + weights.forward * terms.forward
      + weights.energy * terms.energy
  )


class Termination(enum.IntEnum):
  """Why an episode ended; NONE while it runs. Ordered by precedence, but
  DIVERGED, which overrides every other."""

  NONE = 0
  SELF_COLLISION = 1
  ROLL = 2
  PITCH = 3
  YAW = 4
  LOW_BODY = 5
  DISTANCE = 6
  TIME_LIMIT = 7
  # The simulation cannot go on: MuJoCo found its state invalid (a bad qacc,
  # say, which it answers by resetting the state), or the state is beyond
  # any walking robot (`beyond_physical_bounds`).
  DIVERGED = 8

  @property
  def is_failure(self) -> bool:
    """Failures end with discount 0; reaching the distance or time does not."""
    return self not in (
        Termination.NONE,
        Termination.DISTANCE,
        Termination.TIME_LIMIT,
    )


@dataclasses.dataclass(frozen=True)
class TerminationLimits:
  """The allowed ranges of Section 3.3.

  Attributes:
    max_roll: |phi_x| above this ends the episode, rad.
    max_pitch: |phi_y| above this ends the episode, rad.
    max_yaw: |phi_z| (heading off world +y) above this ends the episode, rad.
    min_height: torso height above the ground under it below this ends it, m.
    max_distance: horizontal distance from the start above this ends it, m.
  """

  max_roll: float = 0.35
  max_pitch: float = 0.35
  max_yaw: float = np.pi / 4
  min_height: float = 0.07
  max_distance: float = 6.0

  def __post_init__(self):
    for field in dataclasses.fields(self):
      value = getattr(self, field.name)
      if not value > 0:
        raise ValueError(
            f'Termination limit {field.name} must be positive, ' f'got {value}.'
        )


# Speeds no walking robot reaches, m/s and rad/s: 13 (body) and 14 (joints)
# times the largest that the soak's adversarial actions drive it to (1.52
# m/s and 36.6 rad/s in 1183 episodes, `python -m agents.soak`). Absurd
# servo gains fling the robot at km/s without a MuJoCo warning.
MAX_BODY_SPEED = 20.0
MAX_JOINT_SPEED = 500.0


@compiled.formula
def beyond_physical_bounds(
    world_velocity: np.ndarray, joint_velocities: np.ndarray
) -> np.ndarray:
  """Whether a state is no walking robot's, (...,): the torso faster than
  MAX_BODY_SPEED, a joint faster than MAX_JOINT_SPEED, or either not finite."""
  speed = np.sqrt(
      world_velocity[..., 0] ** 2
      + world_velocity[..., 1] ** 2
      + world_velocity[..., 2] ** 2
  )
  fastest_joint = _max_last(np.abs(joint_velocities))
  return ~((speed <= MAX_BODY_SPEED) & (fastest_joint <= MAX_JOINT_SPEED))


@compiled.formula
def self_collision(self_contacts: np.ndarray) -> np.ndarray:
  """Whether two of the robot's own geoms touch, (...,).

  Args:
    self_contacts: (...,) the walker's `self_contact` sensor: how many
      contacts join two robot geoms (MuJoCo leaves out parent-child pairs).
  """
  return self_contacts > 0


@compiled.formula
def travelled_distance(xy: np.ndarray, start: np.ndarray) -> np.ndarray:
  """Horizontal distance (...,) of positions (..., 2) from the start (2,)."""
  offset = xy - start
  return np.sqrt(offset[..., 0] ** 2 + offset[..., 1] ** 2)


def height_above_ground(
    limits: TerminationLimits,
    torso_height: np.ndarray,
    highest_ground: float,
    ground_height: Callable[[], np.ndarray],
) -> np.ndarray:
  """The torso heights (...,) above the ground that `termination` needs.

  Exact (`torso_height - ground_height()`) when some torso is within
  `limits.min_height` of the highest ground; otherwise the lower bound
  `torso_height - highest_ground`, with which the termination is the same,
  and the terrain lookup is skipped (most steps of a walk).
  """
  torso_height = np.asarray(torso_height)
  above_highest = torso_height - highest_ground
  if (above_highest < limits.min_height).any():
    return torso_height - ground_height()
  return above_highest


def termination(
    limits: TerminationLimits,
    attitude: np.ndarray,
    height_above_ground: np.ndarray,
    travelled_distance: np.ndarray,
    self_collision: np.ndarray,
) -> np.ndarray:
  """The `Termination` code (...,) of Section 3.3's four conditions.

  Args:
    limits: the allowed ranges.
    attitude: (..., 3) body Euler angles.
    height_above_ground: (...,) torso height above the terrain beneath it.
    travelled_distance: (...,) horizontal distance from the start.
    self_collision: (...,) whether two of the robot's own geoms touch.
  """
  return first_condition(
      np.asarray(attitude),
      np.asarray(height_above_ground),
      np.asarray(travelled_distance),
      np.asarray(self_collision),
      limits.max_roll,
      limits.max_pitch,
      limits.max_yaw,
      limits.min_height,
      limits.max_distance,
  )


# The codes as plain ints: compiled formulas read them as constants.
_NONE, _SELF_COLLISION, _ROLL, _PITCH, _YAW, _LOW_BODY, _DISTANCE = (
    int(Termination[name])
    for name in (
        'NONE',
        'SELF_COLLISION',
        'ROLL',
        'PITCH',
        'YAW',
        'LOW_BODY',
        'DISTANCE',
    )
)


@compiled.formula
def first_condition(
    attitude,
    height_above_ground,
    travelled_distance,
    self_collision,
    max_roll,
    max_pitch,
    max_yaw,
    min_height,
    max_distance,
):
  """The code of the first of `termination`'s conditions that holds."""
  # From the last condition to the first, each overriding those after it.
  code = np.where(travelled_distance > max_distance, _DISTANCE, _NONE)
  code = np.where(height_above_ground < min_height, _LOW_BODY, code)
  code = np.where(np.abs(attitude[..., 2]) > max_yaw, _YAW, code)
  code = np.where(np.abs(attitude[..., 1]) > max_pitch, _PITCH, code)
  code = np.where(np.abs(attitude[..., 0]) > max_roll, _ROLL, code)
  return np.where(self_collision, _SELF_COLLISION, code)
