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

from hexapod_suite import observations
from hexapod_suite import rewards
from hexapod_suite import walker as walker_module

# The paper's observation o_t as the walker's observables name it.
OBSERVATION_KEYS = tuple(f'walker/{name}' for name in (
    'angular_velocity', 'attitude', 'foot_contacts', 'joint_torques',
    'joint_velocities', 'linear_velocity'))
_NONE = int(rewards.Termination.NONE)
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


class StepResult(NamedTuple):
  """A step's outcome, with the readings' leading shape `...`.

  Attributes:
    observation: o_t, keyed by `OBSERVATION_KEYS`.
    terms: the unweighted reward terms, keyed by `rewards.TERM_NAMES`.
    reward: their weighted sum.
    termination: the `rewards.Termination` code, `TIME_LIMIT` once the
      step count reaches the limit with no failure.
  """
  observation: dict[str, np.ndarray]
  terms: dict[str, np.ndarray]
  reward: np.ndarray
  termination: np.ndarray


def step_result(rules: StepRules, sensordata: np.ndarray,
                servo_angles: np.ndarray, targets: np.ndarray,
                torso_position: np.ndarray, start: np.ndarray,
                steps: int | np.ndarray, highest_ground: float,
                ground_height: Callable[[], np.ndarray]) -> StepResult:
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
  """
  layout = rules.layout

  def read(columns):
    return sensordata[..., columns]

  angular_velocity = read(layout.gyro)
  joint_velocities = read(layout.joint_velocities)
  torques = observations.servo_torques(targets, servo_angles,
                                       joint_velocities, *rules.servo)
  attitude = observations.attitude_from_quaternion(read(layout.quaternion))
  terms = rewards.reward_terms(
      rules.reward_config, attitude=attitude,
      angular_velocity=angular_velocity,
      forward_velocity=read(layout.world_velocity)[..., 1],
      forward_distance=torso_position[..., 1] - start[..., 1],
      joint_torques=torques, joint_velocities=joint_velocities)
  code = rewards.termination(
      rules.limits, attitude=attitude,
      height_above_ground=rewards.height_above_ground(
          rules.limits, torso_position[..., 2], highest_ground,
          ground_height),
      travelled_distance=rewards.travelled_distance(torso_position[..., :2],
                                                    start),
      self_collision=rewards.self_collision(read(layout.self_contact)[..., 0]))
  code = np.where((code == _NONE) & (np.asarray(steps) >= rules.step_limit),
                  _TIME_LIMIT, code)
  observation = dict(zip(OBSERVATION_KEYS, (
      angular_velocity, attitude,
      observations.foot_contacts(read(layout.foot_touch)), torques,
      joint_velocities, read(layout.velocimeter))))
  return StepResult(observation, terms,
                    rewards.total_reward(rules.reward_config, terms), code)
