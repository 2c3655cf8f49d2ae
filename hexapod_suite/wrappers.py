"""The CPG gait generator as a dm_env action wrapper (Sections 2.2 and 3.1).

The wrapped environment takes the paper's 7-D action a = (vartheta, b_1..b_6)
in [-1, 1]^7: the oscillator network makes the rhythm, the action modulates
the mapping of Eq. 5, and inverse kinematics turns foot targets into the 18
joint targets of the inner environment. The zero action is the pure CPG gait.
"""

import collections
from typing import NamedTuple, Optional, Sequence

import dm_env
from dm_env import specs
import numpy as np

from hexapod_suite import actions
from hexapod_suite import compiled
from hexapod_suite import cpg
from hexapod_suite import environment_wrapper
from hexapod_suite import gait_schedules
from hexapod_suite import kinematics
from hexapod_suite import reflex
from hexapod_suite import rhythm
from hexapod_suite import terrain

PHASE_OBSERVATION = 'cpg/phases'
# The legs the damage reflex has found, 1 each (`reflex_observation`).
LEGS_FOUND_OBSERVATION = 'reflex/legs_found'
ACTION_SIZE = 7
_NO_LIFT = np.zeros(cpg.NUM_LEGS)


class MappingParameters(NamedTuple):
  """Eq. 5's constants and the scale of the action (a named tuple: compiled
  formulas take it).

  The defaults are the paper's flat-ground example (k0 = 0.02, k1 = 0.04,
  k2 = 0), which fits this robot's leg workspace as it is (sqrt(mu) = 1).

  Attributes:
    stride: k0, m: the foot travels +-k0 along the stride, 2 k0 a step.
    lift: k1, m: the swing lifts the foot this high.
    stance_depth: k2, m.
    stride_direction: phi, rad from the torso's +y axis.
    max_compensation: b_i at action +-1, m: the terrain's default height
      variation, so one leg can reach from a trough to a peak.
    turning_gain: at vartheta = +-1 one side's strides grow by this fraction
      and the other's shrink by it; vartheta > 0 lengthens the right side's
      strides and turns the robot left (counter-clockwise).
  """

  stride: float = 0.02
  lift: float = terrain.NOMINAL_FOOT_LIFT
  stance_depth: float = 0.0
  stride_direction: float = 0.0
  max_compensation: float = terrain.DEFAULT_MAX_HEIGHT
  turning_gain: float = 0.5


@compiled.formula
def joint_targets(
    action: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    nominal_feet: np.ndarray,
    geometry: kinematics.LegGeometry,
    mapping: MappingParameters,
    stride_scale: np.ndarray,
    body_lift: np.ndarray,
) -> np.ndarray:
  """RL-CPG actions (..., 7) at oscillator outputs (..., 6) to joint targets
  (..., 18): Eq. 5 with the action's stride difference and heights, then IK.
  Actions are clipped to the action spec's [-1, 1] first.

  `stride_scale` (..., 1) multiplies the stride (the gait's,
  `rhythm.Rhythm.stride_scales`), and `body_lift` (..., 6), m, is added to
  each foot's compensation (the damage reflex's, `reflex.body_lift`); 1 and
  0 leave the paper's mapping as it is, bit for bit.
  """
  action = np.minimum(np.maximum(action, -1.0), 1.0)
  turn, heights = action[..., :1], action[..., 1:]
  side = np.sign(nominal_feet[:, 0])  # +1 right, -1 left.
  feet = kinematics.map_to_feet(
      x,
      y,
      nominal_feet,
      stride=mapping.stride
      * stride_scale
      * (1 + mapping.turning_gain * turn * side),
      lift=mapping.lift,
      stance_depth=mapping.stance_depth,
      compensation=mapping.max_compensation * heights + body_lift,
      stride_direction=mapping.stride_direction,
  )
  angles = kinematics.inverse_kinematics(geometry, feet)
  return angles.reshape(angles.shape[:-2] + (-1,))


class CPGAction(environment_wrapper.Wrapper):
  """Drives a hexapod environment with the CPG; forwards `.physics`, `.task`."""

  def __init__(
      self,
      env,
      gait: str = 'tripod',
      hopf: cpg.HopfParameters = cpg.HopfParameters(),
      mapping: MappingParameters = MappingParameters(),
      phase_observation: bool = False,
      gait_schedule: Sequence[tuple[float, str]] = (),
      damage_reflex: bool = False,
      reflex_observation: bool = False,
  ):
    """Wraps `env`.

    Args:
      env: a hexapod task environment taking 18 joint targets.
      gait: 'tripod', 'tetrapod' or 'wave': the gait each episode starts in.
      hopf: the oscillator constants.
      mapping: Eq. 5's constants and the action's scale.
      phase_observation: whether to add `cpg/phases`, (sin, cos) per leg.
      gait_schedule: (time s, gait name) pairs: the gait changes to each at
        its time of every episode (`gait_schedules.parse`).
      damage_reflex: find a lost, passive or locked leg from the robot's
        own senses and move to the gait that walks without it (`reflex`).
      reflex_observation: with `damage_reflex`, add `reflex/legs_found`,
        1 for each leg the reflex has found: what the robot's own senses
        found, for a policy that acts on it.
    """
    super().__init__(env)
    self._hopf = hopf
    self._mapping = mapping
    self._phase_observation = phase_observation
    dt = env.control_timestep()
    # The rhythm is open loop: its rows are read, not integrated per step.
    self._episode_rhythm = rhythm.rhythm(
        gait_schedules.parse(gait, gait_schedule, dt), hopf, dt
    )
    self._rhythm = self._episode_rhythm
    walker = env.task.walker
    self._geometry = walker.leg_geometry
    self._nominal_feet = walker.standing_feet
    self._action_spec = specs.BoundedArray(
        shape=(ACTION_SIZE,),
        dtype=float,
        minimum=-1.0,
        maximum=1.0,
        name='turn\t'
        + '\t'.join(f'{leg}_height' for leg in kinematics.LEG_NAMES),
    )
    self._steps = 0
    self._joint_targets = walker.standing_joint_angles
    self._reset_next_step = True
    self._damage_reflex = damage_reflex
    self._reflex_observation = reflex_observation
    self._reflex = reflex.initial_state()
    self._reflex_fired_at: Optional[int] = None
    self._reflex_first_leg: Optional[int] = None

  @property
  def gait(self) -> cpg.Gait:
    """The gait walked now (or being moved to)."""
    return self._rhythm.gait_at(self._steps)

  @property
  def rhythm(self) -> rhythm.Rhythm:
    """The network's rows of this episode (each episode starts on the
    schedule's; `set_gait` changes this one's from now on)."""
    return self._rhythm

  def set_gait(self, name: str) -> None:
    """Moves to gait `name` from the next step on, through a transition
    (`rhythm`); what is left of this episode's schedule is dropped. The
    next episode starts on the schedule again."""
    self._rhythm = self._rhythm.switched(self._steps, cpg.gait(name))

  @property
  def damage_reflex(self) -> bool:
    return self._damage_reflex

  @property
  def reflex_observation(self) -> bool:
    return self._reflex_observation

  @property
  def legs_found(self) -> np.ndarray:
    """(6,) the legs the reflex has found lost, passive or locked this
    episode."""
    return self._reflex.found.copy()

  @property
  def reflex_fired_at(self) -> Optional[int]:
    """The control steps taken when the reflex first found a leg (and
    changed the gait), or None."""
    return self._reflex_fired_at

  @property
  def reflex_first_leg(self) -> Optional[int]:
    """The leg (ring index) the reflex found first, which chose the gait,
    or None."""
    return self._reflex_first_leg

  @property
  def hopf(self) -> cpg.HopfParameters:
    return self._hopf

  @property
  def mapping(self) -> MappingParameters:
    return self._mapping

  @property
  def phase_observation(self) -> bool:
    return self._phase_observation

  @property
  def cpg_outputs(self) -> tuple[np.ndarray, np.ndarray]:
    """The oscillator outputs (x_i, y_i) the next step will map, (6,) each."""
    return cpg.outputs(*self._state(), self._hopf)

  @property
  def joint_targets(self) -> np.ndarray:
    """The 18 joint targets sent on the last step, rad."""
    return self._joint_targets.copy()

  def reset(self) -> dm_env.TimeStep:
    self._steps = 0
    self._rhythm = self._episode_rhythm
    self._reset_next_step = False
    self._reflex = reflex.initial_state()
    self._reflex_fired_at = self._reflex_first_leg = None
    return self._observe(self._env.reset())

  def step(self, action) -> dm_env.TimeStep:
    if self._reset_next_step:
      return self.reset()
    action = actions.checked_action(action, (ACTION_SIZE,), 'a CPG action')
    x, y = self.cpg_outputs
    in_stance = y >= 0
    self._joint_targets = self._joint_targets_at(action, x, y)
    time_step = self._env.step(self._joint_targets)
    self._steps += 1
    self._reset_next_step = time_step.last()
    if self._damage_reflex:
      self._sense(time_step.observation, in_stance)
    return self._observe(time_step)

  def _sense(self, observation, in_stance: np.ndarray) -> None:
    """The reflex's step: on the first leg found and on the second, the
    gait changes (`reflex.gait_after`)."""
    walker, physics = self._env.task.walker, self._env.physics
    self._reflex, found_now = reflex.update(
        self._reflex,
        observation[reflex.CONTACTS],
        observation[reflex.TORQUES],
        in_stance,
        walker.servo_angles(physics),
        walker.servo_targets(physics),
    )
    if not found_now.any():
      return
    if self._reflex_fired_at is None:
      self._reflex_fired_at = self._steps
      self._reflex_first_leg = reflex.first_leg(found_now)
    gait = reflex.gait_after(self._reflex.found)
    if gait is not None:
      self.set_gait(gait)

  def _state(self) -> tuple[np.ndarray, np.ndarray]:
    """The oscillators' offset-free state (x, y) (6,) after `_steps` steps."""
    return self._rhythm.state(self._steps)

  def joint_targets_for(self, action: np.ndarray) -> np.ndarray:
    """The 18 joint targets of a 7-D action at the current CPG state.

    Inverse kinematics keeps every target inside its joint range.
    """
    return self._joint_targets_at(action, *self.cpg_outputs)

  def _joint_targets_at(
      self, action: np.ndarray, x: np.ndarray, y: np.ndarray
  ) -> np.ndarray:
    """`joint_targets_for` with this step's oscillator outputs given."""
    return joint_targets(
        action,
        x,
        y,
        self._nominal_feet,
        self._geometry,
        self._mapping,
        self._rhythm.stride_scales(np.array([self._steps])),
        self._body_lift(),
    )

  def _body_lift(self) -> np.ndarray:
    if self._reflex_fired_at is None:
      return _NO_LIFT
    return reflex.body_lift(
        self._reflex.found_still,
        np.array(self._reflex_first_leg),
        np.array(self._steps - self._reflex_fired_at),
    )

  def _observe(self, time_step: dm_env.TimeStep) -> dm_env.TimeStep:
    if not (self._phase_observation or self._reflex_observation):
      return time_step
    observation = collections.OrderedDict(time_step.observation)
    if self._phase_observation:
      observation[PHASE_OBSERVATION] = cpg.phase_observation(*self._state())
    if self._reflex_observation:
      observation[LEGS_FOUND_OBSERVATION] = self._reflex.found.astype(float)
    return time_step._replace(observation=observation)

  def action_spec(self):
    return self._action_spec

  def observation_spec(self):
    spec = collections.OrderedDict(self._env.observation_spec())
    for name, size, wanted in (
        (PHASE_OBSERVATION, 2 * cpg.NUM_LEGS, self._phase_observation),
        (LEGS_FOUND_OBSERVATION, cpg.NUM_LEGS, self._reflex_observation),
    ):
      if wanted:
        spec[name] = specs.BoundedArray(
            shape=(size,),
            dtype=float,
            minimum=0.0 if name == LEGS_FOUND_OBSERVATION else -1.0,
            maximum=1.0,
            name=name,
        )
    return spec
