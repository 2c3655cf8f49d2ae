"""What one control step yields, from what it reads off the simulation.

After MuJoCo has advanced, both engines read the same arrays: the sensor
vector, the servo angles and targets, and the torso's position. `step_result`
turns them into the observation, the reward terms of Section 3.2, the reward
and the termination code of Section 3.3 with the time limit. The Composer task
(`tasks.Walk`) calls it for one robot, the batched engine
(`batched.BatchedWalk`) for rows of many; the task is defined here once.
"""

import dataclasses
import functools
from typing import Callable, NamedTuple

import numpy as np

from hexapod_suite import compiled
from hexapod_suite import observations
from hexapod_suite import rewards
from hexapod_suite import walker as walker_module

# The paper's observation o_t as the walker's observables name it.
OBSERVATION_KEYS = tuple(
    f'walker/{name}'
    for name in (
        'angular_velocity',
        'attitude',
        'foot_contacts',
        'joint_torques',
        'joint_velocities',
        'linear_velocity',
    )
)
_NONE = int(rewards.Termination.NONE)
_DIVERGED = int(rewards.Termination.DIVERGED)
_TIME_LIMIT = int(rewards.Termination.TIME_LIMIT)


@dataclasses.dataclass(frozen=True)
class StepRules:
  """What a task fixes about its steps, read once from its compiled model.

  Attributes:
    layout: where the walker's readings sit in MuJoCo's arrays.
    servo: (gain, bias, force range) of the servos
      (`observations.servo_torques`).
    reward_config: weights of the reward terms.
    limits: the termination limits.
    step_limit: control steps after which an episode ends by its time limit.
  """

  layout: walker_module.DataLayout
  servo: tuple[np.ndarray, np.ndarray, np.ndarray]
  reward_config: rewards.RewardConfig
  limits: rewards.TerminationLimits
  step_limit: int

  @functools.cached_property
  def constants(self) -> '_Constants':
    """What the compiled step takes of these rules."""
    gain, bias, force_range = self.servo
    config, limits = self.reward_config, self.limits
    return _Constants(
        gain=gain,
        bias=bias,
        force_range=force_range,
        weights=config.term_weights,
        delta_attitude=config.delta_attitude,
        delta_rate=config.delta_rate,
        max_roll=limits.max_roll,
        max_pitch=limits.max_pitch,
        max_yaw=limits.max_yaw,
        min_height=limits.min_height,
        max_distance=limits.max_distance,
        step_limit=self.step_limit,
    )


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


def step_result(
    rules: StepRules,
    sensordata: np.ndarray,
    servo_angles: np.ndarray,
    targets: np.ndarray,
    torso_position: np.ndarray,
    start: np.ndarray,
    steps: int | np.ndarray,
    highest_ground: float,
    ground_height: Callable[[], np.ndarray],
    invalidated: np.ndarray,
) -> StepResult:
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
    return _one_layout(sensordata[..., columns])

  limits = rules.limits
  step_counts = np.asarray(steps)
  angular_velocity = read(layout.gyro)
  joint_velocities = read(layout.joint_velocities)
  arrays = _step_arrays(
      _Readings(
          angular_velocity=angular_velocity,
          quaternion=read(layout.quaternion),
          world_velocity=read(layout.world_velocity),
          foot_touch=read(layout.foot_touch),
          joint_velocities=joint_velocities,
          self_contacts=read(layout.self_contact),
          targets=_one_layout(targets),
          servo_angles=_one_layout(servo_angles),
          torso_position=_one_layout(torso_position),
          start=_one_layout(start),
          highest_ground=highest_ground,
          invalidated=np.asarray(invalidated),
          steps=step_counts,
      ),
      rules.constants,
  )
  code = arrays.code
  if arrays.near_ground:
    # The ground under a torso decides: look it up.
    code = final_code(
        rewards.termination(
            limits,
            arrays.attitude,
            rewards.height_above_ground(
                limits, torso_position[..., 2], highest_ground, ground_height
            ),
            arrays.travelled,
            arrays.collision,
        ),
        arrays.diverged,
        step_counts,
        rules.step_limit,
    )
  observation = dict(
      zip(
          OBSERVATION_KEYS,
          (
              angular_velocity,
              arrays.attitude,
              arrays.contacts,
              arrays.torques,
              joint_velocities,
              read(layout.velocimeter),
          ),
      )
  )
  return StepResult(observation, arrays.terms._asdict(), arrays.reward, code)


def _one_layout(array) -> np.ndarray:
  """`array`, contiguous and writable: numba compiles a formula once per
  layout and flag, and a batch's rows come as views (all its episodes),
  as copies (some) or as a contiguous view (one)."""
  array = np.ascontiguousarray(array)
  return array if array.flags.writeable else array.copy()


class _Readings(NamedTuple):
  """What `step_result` reads off the simulation (see its arguments)."""

  angular_velocity: np.ndarray
  quaternion: np.ndarray
  world_velocity: np.ndarray
  foot_touch: np.ndarray
  joint_velocities: np.ndarray
  self_contacts: np.ndarray
  targets: np.ndarray
  servo_angles: np.ndarray
  torso_position: np.ndarray
  start: np.ndarray
  highest_ground: float
  invalidated: np.ndarray
  steps: np.ndarray


class _Constants(NamedTuple):
  """A task's `StepRules` as compiled code takes them: the servos'
  parameters, the reward's weights and deltas, the termination limits."""

  gain: np.ndarray
  bias: np.ndarray
  force_range: np.ndarray
  weights: rewards.RewardTerms
  delta_attitude: float
  delta_rate: float
  max_roll: float
  max_pitch: float
  max_yaw: float
  min_height: float
  max_distance: float
  step_limit: int


class _Arrays(NamedTuple):
  """What `_step_arrays` computes; `code` (`final_code`) from the torso's
  height above the highest ground, which is exact unless some torso is
  `near_ground`."""

  attitude: np.ndarray
  torques: np.ndarray
  contacts: np.ndarray
  terms: rewards.RewardTerms
  reward: np.ndarray
  travelled: np.ndarray
  collision: np.ndarray
  code: np.ndarray
  near_ground: np.bool_ | bool
  diverged: np.ndarray


@compiled.formula
def _step_arrays(readings: _Readings, constants: _Constants) -> _Arrays:
  """`step_result`'s formulas in one compiled call.

  After MuJoCo has stepped a batch, its own code fills the caches: each
  compiled call costs a cold dispatch (a batch of 16 spent 94 us in eight
  of them against 29 us warm), one call costs one. The termination uses the
  torso's height above the highest ground: where that lower bound is below
  the limit, the true height decides (`rewards.height_above_ground`).
  """
  r, c = readings, constants
  attitude = observations.attitude_from_quaternion(r.quaternion)
  torques = observations.servo_torques(
      r.targets,
      r.servo_angles,
      r.joint_velocities,
      c.gain,
      c.bias,
      c.force_range,
  )
  terms = rewards.paper_terms(
      attitude,
      r.angular_velocity,
      r.world_velocity[..., 1],
      r.torso_position[..., 1] - r.start[..., 1],
      torques,
      r.joint_velocities,
      c.delta_attitude,
      c.delta_rate,
  )
  travelled = rewards.travelled_distance(r.torso_position[..., :2], r.start)
  collision = rewards.self_collision(r.self_contacts[..., 0])
  above_highest = r.torso_position[..., 2] - r.highest_ground
  code = rewards.first_condition(
      attitude,
      above_highest,
      travelled,
      collision,
      c.max_roll,
      c.max_pitch,
      c.max_yaw,
      c.min_height,
      c.max_distance,
  )
  diverged = r.invalidated | rewards.beyond_physical_bounds(
      r.world_velocity, r.joint_velocities
  )
  terms = rewards.RewardTerms(
      balance=np.where(diverged, 0.0, terms.balance),
      rotation=np.where(diverged, 0.0, terms.rotation),
      forward=np.where(diverged, 0.0, terms.forward),
      energy=np.where(diverged, 0.0, terms.energy),
  )
  return _Arrays(
      attitude=attitude,
      torques=torques,
      contacts=observations.foot_contacts(r.foot_touch),
      terms=terms,
      reward=rewards.total_reward(terms, c.weights),
      travelled=travelled,
      collision=collision,
      code=final_code(code, diverged, r.steps, c.step_limit),
      near_ground=np.any(above_highest < c.min_height),
      diverged=diverged,
  )


@compiled.formula
def final_code(
    code: np.ndarray,
    diverged: np.ndarray,
    steps: np.ndarray,
    step_limit: int,
) -> np.ndarray:
  """A step's termination code from its first condition's: `DIVERGED`
  where it diverged, `TIME_LIMIT` where no condition holds and `steps`
  reached the limit."""
  code = np.where(diverged, _DIVERGED, code)
  return np.where((code == _NONE) & (steps >= step_limit), _TIME_LIMIT, code)
