"""The walking tasks: walk along world +y on rugged or flat ground.

One task class, `Walk`, computes the paper's observation, reward and
termination from the functions in `observations` and `rewards`; `rough_walk`
and `flat_walk` differ only in the arena.
"""

from typing import Optional, Sequence

from dm_control import composer
from dm_control import mjcf
from dm_control.composer.observation import observable
import numpy as np

from hexapod_suite import actions
from hexapod_suite import arguments
from hexapod_suite import damage as damage_module
from hexapod_suite import randomization as randomization_module
from hexapod_suite import rewards
from hexapod_suite import terrain
from hexapod_suite import transition
from hexapod_suite import walker as walker_module

# MuJoCo step (s). The servos (30 N m/rad on 5e-3 kg m^2 of armature) ring at
# ~9 Hz, and contacts stiffen over solref's 20 ms: 5 ms resolves both, and a
# walking gait covers the same distance within 0.6% as at 1 ms
# (docs/decisions/timestep.md).
PHYSICS_TIMESTEP = 0.005
# Control step (s): 2 physics steps; 5000 of them, the paper's horizon, is 50 s.
CONTROL_TIMESTEP = 0.01
EPISODE_STEPS = 5000
DEFAULT_TIME_LIMIT = EPISODE_STEPS * CONTROL_TIMESTEP
# Tolerance (in steps) when turning a time limit into a step count, so that
# 0.05 s / 0.01 s, which is 5.000000000000001 in floating point, is 5 steps.
_STEP_COUNT_TOLERANCE = 1e-6
_START_CLEARANCE = 1e-3  # m between the highest foot and the ground at reset.
# Ground probes under each foot: rings at these fractions of the foot radius,
# this many points a ring.
_PROBE_RINGS = (0.0, 0.25, 0.5, 0.7, 0.85, 1.0)
_PROBES_PER_RING = 12
_MAX_PLACEMENT_LIFTS = 5
# The longest episode, s: an hour, 72 of the paper's. The batched engine
# integrates the CPG's rhythm of a whole episode up front (`rhythm`: about
# 100 us and 160 bytes a step, 36 s and 58 MB at this limit, then cached on
# disk); unbounded, inf was an OverflowError and 1e9 s would fill the memory.
MAX_TIME_LIMIT = 3600.0
# Every model field an episode may edit (its damage, its dynamics): restored
# at every reset, and copied by the batched engine into an episode's model.
EPISODE_FIELDS = tuple(
    dict.fromkeys(damage_module.FIELDS + randomization_module.FIELDS)
)

_ERR_PLACEMENT = (
    'Could not place the walker on the terrain without '
    'penetration: after {lifts} lifts a part of it is still '
    '{depth:.3g} m inside the ground (the ground around the '
    'start is too steep for it to stand on).'
)
_TIME_LIMIT_BOUND = (
    f'positive, at most {MAX_TIME_LIMIT:g} s '
    '(tasks.MAX_TIME_LIMIT), and at least one control step'
)


class PlacementError(composer.EpisodeInitializationError, ValueError):
  """The walker cannot stand on this episode's terrain at the start.

  Composer draws the episode again (`max_reset_attempts`, an
  `EpisodeInitializationError`); after the last attempt it is a ValueError:
  the terrain the walker was given is no ground to start on.
  """


class Walk(composer.Task):
  """Walk forward (world +y) without falling, as in Sections 3.1-3.3."""

  def __init__(
      self,
      walker: walker_module.Hexapod,
      arena: terrain.Flat | terrain.Heightfield,
      reward_config: rewards.RewardConfig = rewards.RewardConfig(),
      limits: rewards.TerminationLimits = rewards.TerminationLimits(),
      time_limit: float = DEFAULT_TIME_LIMIT,
      physics_timestep: float = PHYSICS_TIMESTEP,
      control_timestep: float = CONTROL_TIMESTEP,
      damage: Sequence[
          damage_module.LegDamage | damage_module.RandomDamage
      ] = (),
      damage_observation: bool = False,
      randomization: Optional[randomization_module.Randomization] = None,
  ):
    """Builds the task.

    Args:
      walker: the hexapod.
      arena: the ground it walks on.
      reward_config: weights of the four reward terms.
      limits: the termination limits.
      time_limit: episode length in seconds; reaching it is not a failure.
      physics_timestep: MuJoCo step, s.
      control_timestep: agent step, s; a multiple of `physics_timestep`.
      damage: the legs damaged in every episode (`damage.parse`'s).
      damage_observation: tell the robot: observe `damage` (6 legs x
        `damage.KINDS`, 1 where a damage has struck).
      randomization: the dynamics drawn per episode (`randomization`), or
        None: the model's.
    """
    time_limit = check_time_limit(time_limit, control_timestep)
    self._walker = walker
    self._arena = arena
    self._walker.create_root_joints(self._arena.attach(self._walker))
    self._reward_config = reward_config
    self._limits = limits
    self._time_limit = float(time_limit)
    for obs in self._walker.observables.paper_observation:
      obs.enabled = True
    self.set_timesteps(
        physics_timestep=physics_timestep, control_timestep=control_timestep
    )
    # Counted in steps, not read off the accumulated physics time, so that a
    # limit of N control steps gives exactly N steps.
    self._step_limit = step_count(self._time_limit, self.control_timestep)
    self._steps = 0
    self._start = np.zeros(2)
    self._reward_terms: dict[str, float] = {}
    self._reward = 0.0
    self._termination = rewards.Termination.NONE
    self._damage = tuple(damage)
    # This episode's damages (random legs drawn), the step each strikes
    # before, and whether it has.
    self._episode_damage: tuple[damage_module.LegDamage, ...] = ()
    self._strike_steps: list[int] = []
    self._struck: list[bool] = []
    self._randomization = randomization
    self._dynamics = randomization_module.Dynamics()
    self._edits_model = bool(self._damage) or bool(
        randomization and randomization.edits_model
    )
    # The joint targets still on their way to the servos (`latency`).
    self._in_flight: list[np.ndarray] = []
    self.noise_random_state = np.random.RandomState(0)
    self._task_observables = {}
    if damage_observation:
      told = observable.Generic(
          lambda physics: damage_module.observation(
              self._episode_damage, self._struck
          ).ravel()
      )
      told.enabled = True
      self._task_observables['damage'] = told

  @property
  def task_observables(self):
    return self._task_observables

  @property
  def damage(self) -> tuple[damage_module.LegDamage, ...]:
    """The damages of the episode (its random legs drawn), struck or not."""
    return self._episode_damage

  @property
  def damage_conditions(
      self,
  ) -> tuple[damage_module.LegDamage | damage_module.RandomDamage, ...]:
    """The damages every episode is given (random ones not drawn)."""
    return self._damage

  @property
  def randomization(self) -> Optional[randomization_module.Randomization]:
    return self._randomization

  @property
  def edits_model(self) -> bool:
    """Whether an episode edits the model (`EPISODE_FIELDS`): a damage,
    or dynamics drawn into it."""
    return self._edits_model

  @property
  def model_parts(self) -> randomization_module.ModelParts:
    """Where the randomised quantities live (a randomised task only)."""
    return self._model_parts

  @property
  def in_flight(self) -> tuple[np.ndarray, ...]:
    """The joint targets sent and not yet at the servos, oldest first."""
    return tuple(self._in_flight)

  @property
  def dynamics(self) -> randomization_module.Dynamics:
    """What the episode's randomisation drew (the model's without one)."""
    return self._dynamics

  @property
  def struck(self) -> tuple[bool, ...]:
    """Whether each of `damage` has struck yet."""
    return tuple(self._struck)

  @property
  def leg_parts(self) -> dict[str, damage_module.LegParts]:
    """Each leg's place in the compiled model (a task with damage only)."""
    return self._leg_parts

  @property
  def root_entity(self):
    return self._arena

  @property
  def walker(self) -> walker_module.Hexapod:
    return self._walker

  @property
  def arena(self):
    return self._arena

  @property
  def time_limit(self) -> float:
    return self._time_limit

  @property
  def step_limit(self) -> int:
    """Control steps in an episode that no termination cuts short."""
    return self._step_limit

  @property
  def reward_config(self) -> rewards.RewardConfig:
    return self._reward_config

  @property
  def limits(self) -> rewards.TerminationLimits:
    return self._limits

  @property
  def reward_terms(self) -> dict[str, float]:
    """The unweighted reward terms of the last step, keyed by term name."""
    return dict(self._reward_terms)

  @property
  def termination(self) -> rewards.Termination:
    """Why the episode ended, or `Termination.NONE` while it runs."""
    return self._termination

  @property
  def termination_reason(self) -> Optional[str]:
    """The name of `termination` ('yaw', 'time_limit', ...), or None."""
    if self._termination == rewards.Termination.NONE:
      return None
    return self._termination.name.lower()

  @property
  def start_position(self) -> np.ndarray:
    """Horizontal torso position (2,) at the start of the episode, m."""
    return self._start.copy()

  def after_compile(self, physics, random_state):
    del random_state  # Unused.
    self._walker_geom_mask = np.zeros(physics.model.ngeom, bool)
    geoms = self._walker.mjcf_model.find_all('geom')
    self._walker_geom_mask[physics.bind(geoms).element_id] = True
    self._rules = self.step_rules(physics)
    if self._damage:
      self._leg_parts = damage_module.leg_parts(self._walker, physics)
    if self._randomization:
      self._model_parts = self.randomization_parts(physics)
    if self._edits_model:
      self._intact = {
          name: np.array(getattr(physics.model, name))
          for name in EPISODE_FIELDS
      }
      self._edited_masses = False

  def randomization_parts(self, physics) -> randomization_module.ModelParts:
    """Where the randomised quantities live in `physics`'s model."""
    geoms = self._walker.mjcf_model.find_all('geom') + list(
        self._arena.ground_geoms
    )
    torso = physics.bind(self._walker.root_body)
    # The free joint is the attachment frame's, above the torso.
    root = physics.bind(mjcf.get_frame_freejoint(self._walker.mjcf_model))
    return randomization_module.ModelParts(
        torso=int(torso.element_id),
        contact_geoms=np.sort(physics.bind(geoms).element_id),
        actuators=np.asarray(
            physics.bind(self._walker.actuators).element_id, int
        ),
        root_velocity=slice(int(root.dofadr), int(root.dofadr) + 3),
    )

  def step_rules(self, physics) -> transition.StepRules:
    """What turns a step's readings into its result in `physics`."""
    return transition.StepRules(
        layout=self._walker.layout(physics),
        servo=self._walker.servo_parameters(physics),
        reward_config=self._reward_config,
        limits=self._limits,
        step_limit=self._step_limit,
    )

  def initialize_episode(self, physics, random_state):
    self._arena.new_terrain(physics, random_state)
    self._walker.reinitialize_pose(physics, random_state)
    if self._edits_model:
      self._restore_intact_model(physics)
    if self._damage:
      # Drawn after the terrain and the start: a damaged episode walks the
      # ground the intact one of its seed walks.
      self._episode_damage = damage_module.draw(self._damage, random_state)
      self._strike_steps = [
          damage_module.strike_step(entry, self.control_timestep)
          for entry in self._episode_damage
      ]
      self._struck = [False] * len(self._episode_damage)
    if self._randomization:
      # Then the dynamics: the robot as built, before a damage strikes it.
      self._dynamics = randomization_module.draw(
          self._randomization,
          random_state,
          self.control_timestep,
          self._step_limit,
      )
      self._randomize(physics)
    if self._damage:
      self._strike(physics, 0)
    lift = _foot_lift_clearing_ground(
        self._arena,
        self._walker.standing_feet[:, :2],
        self._walker.leg_geometry.foot_radius,
    )
    self._walker.shift_pose(physics, position=(0, 0, lift + _START_CLEARANCE))
    self._lift_out_of_the_ground(physics)
    physics.bind(self._walker.actuators).ctrl = (
        self._walker.standing_joint_angles
    )
    self._start = np.array(physics.bind(self._walker.root_body).xpos[:2])
    self._reward_terms = {name: 0.0 for name in rewards.TERM_NAMES}
    self._reward = 0.0
    self._termination = rewards.Termination.NONE
    self._steps = 0
    self._warnings = _warning_counts(physics)
    self._in_flight = [
        np.array(self._walker.standing_joint_angles)
    ] * self._dynamics.latency_steps
    self.noise_random_state.seed(self._dynamics.noise_seed)

  def _lift_out_of_the_ground(self, physics):
    """Raises the walker until MuJoCo's collider finds no penetration.

    The probe estimate can miss a spike of the terrain between its probes;
    the collider cannot.
    """
    for _ in range(_MAX_PLACEMENT_LIFTS):
      physics.forward()
      contact = physics.data.contact
      walker_touches = (
          self._walker_geom_mask[contact.geom[:, 0]]
          | self._walker_geom_mask[contact.geom[:, 1]]
      )
      depth = -contact.dist[walker_touches].min(initial=0.0)
      if depth <= 0:
        return
      self._walker.shift_pose(
          physics, position=(0, 0, depth + _START_CLEARANCE)
      )
    raise PlacementError(
        _ERR_PLACEMENT.format(lifts=_MAX_PLACEMENT_LIFTS, depth=depth)
    )

  def _restore_intact_model(self, physics):
    for name, values in self._intact.items():
      getattr(physics.model, name)[:] = values
    if self._edited_masses:
      damage_module.set_constants(physics.model.ptr)
      self._edited_masses = False
    self._rules = self.step_rules(physics)

  def _randomize(self, physics) -> None:
    """Gives the (intact) model the episode's dynamics."""
    fields = {name: getattr(physics.model, name) for name in EPISODE_FIELDS}
    if randomization_module.apply(self._dynamics, self._model_parts, fields):
      damage_module.set_constants(physics.model.ptr)
      self._edited_masses = True
    self._rules = self.step_rules(physics)

  def _strike(self, physics, step: int) -> None:
    """Applies the damages due before the physics of control step `step`."""
    due = [
        i
        for i, done in enumerate(self._struck)
        if not done and self._strike_steps[i] <= step
    ]
    if not due:  # Most steps before a mid-walk strike.
      return
    fields = {name: getattr(physics.model, name) for name in EPISODE_FIELDS}
    masses = False
    for i in due:
      entry = self._episode_damage[i]
      masses |= damage_module.apply(
          entry, self._leg_parts[entry.leg], fields, physics.data.qpos
      )
      self._struck[i] = True
    if masses:
      damage_module.set_constants(physics.model.ptr)
      self._edited_masses = True
    # The servo constants the torques are read with.
    self._rules = self.step_rules(physics)
    # The step would go on from the positions' stage of the last one
    # (dm_control's mj_step2 then mj_step1), computed on the intact model.
    physics.forward()

  def before_step(self, physics, action, random_state):
    spec = self._walker.action_spec
    action = actions.checked_action(action, spec.shape)
    if self._damage and not all(self._struck):
      self._strike(physics, self._steps)
    if self._dynamics.pushes:
      self._push(physics)
    # MuJoCo's warning counts, to tell a step that made the state invalid.
    self._warnings = _warning_counts(physics)
    action = np.minimum(np.maximum(action, spec.minimum), spec.maximum)
    if self._in_flight:  # The target sent `latency` steps ago arrives.
      self._in_flight.append(action)
      action = self._in_flight.pop(0)
    self._walker.apply_action(physics, action, random_state)

  def _push(self, physics) -> None:
    """Adds the push due before this step's physics to the torso."""
    velocity = randomization_module.push_at(self._dynamics, self._steps)
    if velocity is None:
      return
    physics.data.qvel[self._model_parts.root_velocity][:2] += velocity
    # As after a strike: the step goes on from the new velocity's stages.
    physics.forward()

  def after_step(self, physics, random_state):
    del random_state  # Unused.
    data, layout = physics.data, self._rules.layout
    position = data.xpos[layout.torso]
    self._steps += 1
    result = transition.step_result(
        self._rules,
        data.sensordata,
        data.qpos[layout.servo_angles],
        data.ctrl[layout.actuators],
        position,
        self._start,
        self._steps,
        self._arena.highest_ground,
        lambda: self._arena.ground_height(position[:2]),
        invalidated=_warning_counts(physics) != self._warnings,
    )
    self._reward_terms = {
        name: float(value) for name, value in result.terms.items()
    }
    self._reward = float(result.reward)
    self._termination = rewards.Termination(int(result.termination))

  def get_reward(self, physics):
    del physics  # Unused.
    return self._reward

  def get_discount(self, physics):
    del physics  # Unused.
    return 0.0 if self._termination.is_failure else 1.0

  def should_terminate_episode(self, physics):
    del physics  # Unused.
    return self._termination != rewards.Termination.NONE


def _warning_counts(physics) -> bytes:
  """MuJoCo's warning counts as bytes: they only grow, so a step that
  warned changed them, and bytes compare in a fraction of a numpy
  comparison's time."""
  return physics.data.warning.number.tobytes()


def step_count(time_limit: float, control_timestep: float) -> int:
  """Control steps in an episode of `time_limit` s: the time rounded up to
  a whole step, within `_STEP_COUNT_TOLERANCE`."""
  return int(np.ceil(time_limit / control_timestep - _STEP_COUNT_TOLERANCE))


def check_time_limit(
    time_limit, control_timestep: float = CONTROL_TIMESTEP
) -> float:
  """`time_limit` as a float; ValueError (TypeError for a non-number)
  unless it is positive, at most `MAX_TIME_LIMIT` s and at least one
  control step long once rounded (`step_count`)."""
  return arguments.checked_real(
      time_limit,
      'time_limit',
      _TIME_LIMIT_BOUND,
      lambda value: (
          0 < value <= MAX_TIME_LIMIT
          and step_count(value, control_timestep) >= 1
      ),
  )


def _foot_lift_clearing_ground(
    arena, feet_xy: np.ndarray, foot_radius: float
) -> float:
  """Lowest lift (m) of foot spheres with bottoms at z = 0 that clears the
  ground.

  At horizontal offset rho from its centre a sphere's lower surface is
  r - sqrt(r^2 - rho^2) above its bottom; probing rings of offsets finds the
  lift at which the highest foot just touches.
  """
  angles = 2 * np.pi * np.arange(_PROBES_PER_RING) / _PROBES_PER_RING
  rho = foot_radius * np.asarray(_PROBE_RINGS)[:, None]
  offsets = np.stack([rho * np.cos(angles), rho * np.sin(angles)], axis=-1)
  probes = feet_xy[:, None, None, :] + offsets[None]
  surface_gap = np.sqrt(foot_radius**2 - rho**2) - foot_radius
  return float(np.max(arena.ground_height(probes) + surface_gap))
