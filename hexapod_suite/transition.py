"""What one control step yields, from what it reads off the simulation.

After MuJoCo has advanced, both engines read the same arrays: the sensor
vector, the servo angles and targets, and the torso's position. `step_result`
turns them into the observation, the reward terms of Section 3.2, the reward
and the termination code of Section 3.3 with the time limit. The Composer task
(`tasks.Walk`) calls it for one robot, the batched engine
(`batched.BatchedWalk`) for rows of many; the task is defined here once.
"""

import dataclasses
from typing import Callable, NamedTuple

import numpy as np

from hexapod_suite import compiled
from hexapod_suite import observations
from hexapod_suite import rewards
from hexapod_suite import walker as walker_module

# The paper's observation o_t as the walker's observables name it.
OBSERVATION_KEYS = tuple(f'walker/{name}' for name in (
    'angular_velocity', 'attitude', 'foot_contacts', 'joint_torques',
    'joint_velocities', 'linear_velocity'))
_NONE = int(rewards.Termination.NONE)
_DIVERGED = int(rewards.Termination.DIVERGED)
_TIME_LIMIT = int(rewards.Termination.TIME_LIMIT)


@dataclasses.dataclass(frozen=True)
class StepRules:
  """What a task fixes about its steps, read once from its compiled model.

  Attributes:
    layout: where the walker's readings sit in MuJoCo's arrays.
    servo: (gain, bias, force range) of the servos (`observations.servo_torques`).
    reward_config: weights of the reward terms.
    limits: the termination limits.
    step_limit: control steps after which an episode ends by its time limit.
  """
  layout: walker_module.DataLayout
  servo: tuple[np.ndarray, np.ndarray, np.ndarray]
  reward_config: rewards.RewardConfig
  limits: rewards.TerminationLimits
  step_limit: int

  @property
  def weights(self) -> tuple[float, ...]:
    """The reward weights in `rewards.TERM_NAMES` order."""
    return self._weights

  def __post_init__(self):
    object.__setattr__(self, '_weights', tuple(
        self.reward_config.weights[name] for name in rewards.TERM_NAMES))


class StepResult(NamedTuple):
  """A step's outcome, with the readings' leading shape `...`.

  Attributes:
    observation: o_t, keyed by `OBSERVATION_KEYS`.
    terms: the unweighted reward terms, keyed by `rewards.TERM_NAMES`.
    reward: their weighted sum.
    termination: the `rewards.Termination` code, `TIME_LIMIT` once the
      step count reaches the limit with no failure. A diverged step has
      reward and terms 0.
  """
  observation: dict[str, np.ndarray]
  terms: dict[str, np.ndarray]
  reward: np.ndarray
  termination: np.ndarray


def step_result(rules: StepRules, sensordata: np.ndarray,
                servo_angles: np.ndarray, targets: np.ndarray,
                torso_position: np.ndarray, start: np.ndarray,
                steps: int | np.ndarray, highest_ground: float,
                ground_height: Callable[[], np.ndarray],
                invalidated: np.ndarray) -> StepResult:
  """The result of a step, from the state MuJoCo reached.

  Args:
    rules: the task's `StepRules`.
    sensordata: (..., nsensor) MuJoCo's sensor vector.
    servo_angles: (..., 18) the angles of the joints the servos drive.
    targets: (..., 18) the servo targets of the step.
    torso_position: (..., 3) the torso's world position, m.
    start: (..., 2) the torso's horizontal position at the episode's start.
    steps: (...,) control steps taken, this one included.
    highest_ground: no ground under any torso is higher, m.
    ground_height: the ground height (...,) under each torso, looked up only
      when a torso comes near `highest_ground`.
    invalidated: (...,) whether MuJoCo found the state invalid during the
      step (each engine sees it its own way): the step diverged, as it does
      when the state is `rewards.beyond_physical_bounds`.
  """
  layout = rules.layout

  def read(columns):
    return sensordata[..., columns]

  config, limits = rules.reward_config, rules.limits
  angular_velocity = read(layout.gyro)
  joint_velocities = read(layout.joint_velocities)
  (attitude, torques, contacts, terms, reward, travelled, collision, code,
   above_highest, diverged) = _step_arrays(
       angular_velocity, read(layout.quaternion),
       read(layout.world_velocity), read(layout.foot_touch),
       joint_velocities, read(layout.self_contact), targets,
       servo_angles, *rules.servo, torso_position, start,
       rules.weights, config.delta_attitude, config.delta_rate, limits.max_roll,
       limits.max_pitch, limits.max_yaw, limits.min_height,
       limits.max_distance, highest_ground, np.asarray(invalidated))
  if np.any(above_highest < limits.min_height):
    # The ground under a torso decides: look it up.
    code = rewards.termination(
        limits, attitude, rewards.height_above_ground(
            limits, torso_position[..., 2], highest_ground, ground_height),
        travelled, collision)
  code = np.where(diverged, _DIVERGED, code)
  code = np.where((code == _NONE) & (np.asarray(steps) >= rules.step_limit),
                  _TIME_LIMIT, code)
  observation = dict(zip(OBSERVATION_KEYS, (
      angular_velocity, attitude, contacts, torques, joint_velocities,
      read(layout.velocimeter))))
  return StepResult(observation, dict(zip(rewards.TERM_NAMES, terms)),
                    reward, code)


@compiled.formula
def _step_arrays(angular_velocity, quaternion, world_velocity, foot_touch,
                 joint_velocities, self_contacts, targets, servo_angles, gain,
                 bias, force_range, torso_position, start, weights,
                 delta_attitude, delta_rate, max_roll, max_pitch, max_yaw,
                 min_height, max_distance, highest_ground, invalidated):
  """`step_result`'s formulas in one compiled call.

  After MuJoCo has stepped a batch, its own code fills the caches: each
  compiled call costs a cold dispatch (a batch of 16 spent 94 us in eight
  of them against 29 us warm), one call costs one. The termination uses the
  torso's height above the highest ground: where that lower bound is below
  the limit, the true height decides (`rewards.height_above_ground`).
  """
  attitude = observations.attitude_from_quaternion(quaternion)
  torques = observations.servo_torques(targets, servo_angles,
                                       joint_velocities, gain, bias,
                                       force_range)
  terms = rewards.paper_terms(
      attitude, angular_velocity, world_velocity[..., 1],
      torso_position[..., 1] - start[..., 1], torques, joint_velocities,
      delta_attitude, delta_rate)
  travelled = rewards.travelled_distance(torso_position[..., :2], start)
  collision = rewards.self_collision(self_contacts[..., 0])
  above_highest = torso_position[..., 2] - highest_ground
  code = rewards.first_condition(attitude, above_highest, travelled,
                                 collision, max_roll, max_pitch, max_yaw,
                                 min_height, max_distance)
  diverged = invalidated | rewards.beyond_physical_bounds(world_velocity,
                                                          joint_velocities)
  terms = (np.where(diverged, 0.0, terms[0]), np.where(diverged, 0.0, terms[1]),
           np.where(diverged, 0.0, terms[2]), np.where(diverged, 0.0, terms[3]))
  return (attitude, torques, observations.foot_contacts(foot_touch), terms,
          rewards.weighted_sum(terms, weights), travelled, collision, code,
          above_highest, diverged)
