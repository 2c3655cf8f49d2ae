"""Leg damage as a task condition: a leg lost, passive, locked, weak or short.

    suite.load('hexapod', 'rough_walk', task_kwargs={
        'damage': {'leg': 'right_middle', 'kind': 'passive', 'at': 7.0}})

A damage names a leg of the ring (`kinematics.LEG_NAMES`) or 'random' (a
leg drawn per episode from the episode's `random_state`, after its terrain
and start, so that an episode reset from a seed walks the ground the intact
robot walks from that seed), a kind
and the time it strikes, `at` s into the episode (0: from the reset). The
kinds are resibots' four (`leg_removal`, `passive_joint`, `blocked_joint`,
`leg_shortening`) and a weak servo:

- `lost`: every body the hip moves (coxa, femur, tibia, foot) keeps no
  contact and 1e-3 of its mass and inertia, and is drawn transparent. The
  model keeps its joints, servos and sensors, so that one compiled model
  (and one batch) serves every episode and the observation keeps its shape;
  removing the bodies would change both. The servos still drive the
  near-massless links, as a stump's motors would;
- `passive`: the servos are unpowered (kp = kv = 0); the leg hangs and
  drags, held only by its joints' damping;
- `locked`: the joint is held at its angle at the moment of damage (its
  range shrunk to that angle, its limit stiffened: MuJoCo's limit
  constraint holds it against the servo, which still pushes);
- `weak`: the servo's force limit x `k`;
- `short`: the tibia shortened by `fraction` (the capsule, the foot's
  place, the tibia's mass and its inertia scaled).

`locked`, `passive` and `weak` take an optional `joint` ('hip', 'knee',
'ankle'); without it the whole leg. A `RandomDamage` ({'kinds': [...],
'probability': p, 'at': [low, high]}) draws a kind, a leg and a time per
episode, or spares it, for training under damage. The robot is not told:
the observation stays the paper's, read from the damaged robot's sensors.

The edits are of model fields (`FIELDS`), so that either engine applies
them to its own copy: the Composer task to its `physics.model`, the batched
engine to each simulation's row of the batch's expanded fields.
"""

import dataclasses
import math
from typing import Mapping, MutableMapping, Optional, Sequence, cast

import mujoco
import numpy as np

from hexapod_suite import arguments
from hexapod_suite import kinematics

KINDS = ('lost', 'passive', 'locked', 'weak', 'short')
RANDOM_LEG = 'random'
# What a lost leg keeps of its bodies' mass and inertia: enough that the
# links (on 5e-3 kg m^2 of joint armature) stay well conditioned.
LOST_MASS_FRACTION = 1e-3
# A locked joint's limit: MuJoCo's stiffest safe constraint (a time
# constant of two 5 ms physics steps), which holds a knee against its
# servo's 4 N m within ~0.003 rad; the default 0.02 s let it give 0.012.
LOCKED_SOLREF = (0.01, 1.0)
# The model fields damage edits; `mj_setConst` follows edits of the masses.
FIELDS = (
    'actuator_gainprm',
    'actuator_biasprm',
    'actuator_forcerange',
    'jnt_range',
    'jnt_solref',
    'geom_contype',
    'geom_conaffinity',
    'geom_rgba',
    'geom_size',
    'geom_pos',
    'body_pos',
    'body_ipos',
    'body_mass',
    'body_inertia',
)
_JOINT_KINDS = ('passive', 'locked', 'weak')
_KEYS = {
    'lost': ('leg', 'kind', 'at'),
    'passive': ('leg', 'kind', 'at', 'joint'),
    'locked': ('leg', 'kind', 'at', 'joint'),
    'weak': ('leg', 'kind', 'at', 'joint', 'k'),
    'short': ('leg', 'kind', 'at', 'fraction'),
}
_LEGS = kinematics.LEG_NAMES + (RANDOM_LEG,)
_ERR_LEG = 'damage: unknown leg {leg!r}; valid: {valid}.'
_ERR_KIND = 'damage: unknown kind {kind!r}; valid: {valid}.'
_ERR_JOINT = 'damage: unknown joint {joint!r} of a {kind} leg; valid: {valid}.'
_ERR_KEYS = 'damage: a {kind} leg takes no {names}; it takes {valid}.'
_ERR_MISSING = 'damage: a {kind} leg needs {name!r}.'
_ERR_TYPE = (
    'damage must be None, a dict such as {{"leg": "left_front", "kind": '
    '"lost", "at": 7.0}}, a LegDamage, or a list of them; got {value!r}.'
)
_ERR_RANDOM = 'damage: {count} legs drawn at random, but only {free} are free.'
_RANDOM_KEYS = ('kinds', 'probability', 'at', 'k', 'fraction')
_ERR_RANDOM_KEYS = 'damage: a random damage takes no {names}; it takes {valid}.'


@dataclasses.dataclass(frozen=True)
class LegDamage:
  """One leg's damage; see the module's docstring for the kinds.

  Attributes:
    leg: a ring name, or 'random' for a leg drawn per episode.
    kind: one of `KINDS`.
    at: s into the episode at which it strikes (0: from the reset).
    joint: 'hip', 'knee' or 'ankle' (locked, passive, weak), or None for
      the leg's three.
    k: a weak servo's share of its force limit, in (0, 1].
    fraction: the share of the tibia a short leg loses, in (0, 1).
  """

  leg: str
  kind: str
  at: float = 0.0
  joint: Optional[str] = None
  k: Optional[float] = None
  fraction: Optional[float] = None

  def __post_init__(self):
    if self.leg not in _LEGS:
      raise ValueError(_ERR_LEG.format(leg=self.leg, valid=list(_LEGS)))
    if self.kind not in KINDS:
      raise ValueError(_ERR_KIND.format(kind=self.kind, valid=list(KINDS)))
    if self.joint is not None and (
        self.kind not in _JOINT_KINDS
        or self.joint not in kinematics.JOINT_NAMES
    ):
      raise ValueError(
          _ERR_JOINT.format(
              joint=self.joint,
              kind=self.kind,
              valid=list(kinematics.JOINT_NAMES)
              if self.kind in _JOINT_KINDS
              else 'none',
          )
      )
    given = {
        name for name in ('k', 'fraction') if getattr(self, name) is not None
    }
    needed = {'weak': {'k'}, 'short': {'fraction'}}.get(self.kind, set())
    if given - needed:
      raise ValueError(
          _ERR_KEYS.format(
              kind=self.kind,
              names=sorted(given - needed),
              valid=list(_KEYS[self.kind]),
          )
      )
    for name in sorted(needed - given):
      raise ValueError(_ERR_MISSING.format(kind=self.kind, name=name))
    object.__setattr__(
        self,
        'at',
        arguments.checked_real(
            self.at, 'damage at', 'a time >= 0 s', lambda t: t >= 0
        ),
    )
    if self.k is not None:
      object.__setattr__(
          self,
          'k',
          arguments.checked_real(
              self.k, 'damage k', 'in (0, 1]', lambda k: 0 < k <= 1
          ),
      )
    if self.fraction is not None:
      object.__setattr__(
          self,
          'fraction',
          arguments.checked_real(
              self.fraction,
              'damage fraction',
              'in (0, 1)',
              lambda f: 0 < f < 1,
          ),
      )

  @property
  def joints(self) -> tuple[int, ...]:
    """The leg's joints it strikes, as indices of `kinematics.JOINT_NAMES`."""
    if self.joint is None:
      return tuple(range(len(kinematics.JOINT_NAMES)))
    return (kinematics.JOINT_NAMES.index(self.joint),)


@dataclasses.dataclass(frozen=True)
class RandomDamage:
  """A damage drawn per episode: with `probability`, one of `kinds` on a
  leg no other entry takes, striking at a time drawn uniformly from `at`.

  As a dict: {'kinds': ['lost', 'passive'], 'probability': 0.5, 'at':
  [0.0, 20.0]}; `k` and `fraction` as for `LegDamage`, needed where
  `kinds` holds 'weak' or 'short'. Every episode draws the same four
  numbers (the coin, the leg, the kind, the time), struck or not, so that
  the draws of one episode do not depend on the last one's outcome.
  """

  kinds: tuple[str, ...]
  probability: float = 1.0
  at: tuple[float, float] = (0.0, 0.0)
  k: Optional[float] = None
  fraction: Optional[float] = None

  def __post_init__(self):
    kinds = (self.kinds,) if isinstance(self.kinds, str) else self.kinds
    if not isinstance(kinds, (list, tuple)) or not kinds:
      raise ValueError(f'damage kinds must be a list of kinds; got {kinds!r}.')
    object.__setattr__(self, 'kinds', tuple(kinds))
    for kind in self.kinds:
      # The kind's own checks, with a leg and its parameter.
      LegDamage(
          kinematics.LEG_NAMES[0],
          kind,
          k=self.k if kind == 'weak' else None,
          fraction=self.fraction if kind == 'short' else None,
      )
    object.__setattr__(
        self,
        'probability',
        arguments.checked_real(
            self.probability,
            'damage probability',
            'in [0, 1]',
            lambda p: 0 <= p <= 1,
        ),
    )
    times = self.at if isinstance(self.at, (list, tuple)) else (self.at,) * 2
    if len(times) != 2:
      raise ValueError(f'damage at must be [low, high] s; got {self.at!r}.')
    low, high = (
        arguments.checked_real(
            t, 'damage at', 'a time >= 0 s', lambda t: t >= 0
        )
        for t in times
    )
    if high < low:
      raise ValueError(f'damage at must be [low, high] s; got {self.at!r}.')
    object.__setattr__(self, 'at', (low, high))

  def draw(
      self, random_state: np.random.RandomState, free: list[str]
  ) -> Optional[LegDamage]:
    """This episode's damage, its leg taken from `free`; None when the
    coin spares it."""
    coin = random_state.uniform()
    index = random_state.randint(len(free))
    kind = self.kinds[random_state.randint(len(self.kinds))]
    at = random_state.uniform(*self.at)
    if coin >= self.probability:
      return None
    return LegDamage(
        free.pop(index),
        kind,
        at=at,
        k=self.k if kind == 'weak' else None,
        fraction=self.fraction if kind == 'short' else None,
    )


def parse(damage) -> tuple[LegDamage | RandomDamage, ...]:
  """`damage` as `LegDamage`s: None, a dict of `LegDamage`'s fields, a
  `LegDamage`, or a list or tuple of those; ValueError naming what is
  wrong, TypeError for anything else."""
  if damage is None:
    return ()
  if isinstance(damage, (Mapping, LegDamage, RandomDamage)):
    damage = [damage]
  if not isinstance(damage, (list, tuple)):
    raise TypeError(_ERR_TYPE.format(value=damage))
  parsed: list[LegDamage | RandomDamage] = []
  for entry in damage:
    if isinstance(entry, (LegDamage, RandomDamage)):
      parsed.append(entry)
      continue
    if not isinstance(entry, Mapping):
      raise TypeError(_ERR_TYPE.format(value=entry))
    if 'kinds' in entry:
      unknown = sorted(set(entry) - set(_RANDOM_KEYS))
      if unknown:
        raise ValueError(
            _ERR_RANDOM_KEYS.format(names=unknown, valid=list(_RANDOM_KEYS))
        )
      parsed.append(RandomDamage(**entry))
      continue
    for name in ('leg', 'kind'):
      if name not in entry:
        raise ValueError(f'damage: every entry needs {name!r}; got {entry!r}.')
    kind = entry['kind']
    if kind not in KINDS:
      raise ValueError(_ERR_KIND.format(kind=kind, valid=list(KINDS)))
    unknown = sorted(set(entry) - set(_KEYS[kind]))
    if unknown:
      raise ValueError(
          _ERR_KEYS.format(kind=kind, names=unknown, valid=list(_KEYS[kind]))
      )
    parsed.append(LegDamage(**entry))
  random_legs = sum(_random_leg(d) for d in parsed)
  free = len(kinematics.LEG_NAMES) - len(_named_legs(parsed))
  if random_legs > free:
    raise ValueError(_ERR_RANDOM.format(count=random_legs, free=free))
  return tuple(parsed)


def _random_leg(entry: LegDamage | RandomDamage) -> bool:
  return isinstance(entry, RandomDamage) or entry.leg == RANDOM_LEG


def _named_legs(damages: Sequence[LegDamage | RandomDamage]) -> set[str]:
  return {
      d.leg for d in damages if isinstance(d, LegDamage) and d.leg != RANDOM_LEG
  }


def draw(
    damages: Sequence[LegDamage | RandomDamage],
    random_state: np.random.RandomState,
) -> tuple[LegDamage, ...]:
  """The episode's damages: each 'random' leg drawn from the legs no other
  entry names, a different one for each; each `RandomDamage` drawn (or
  spared); named ones as they are. Draws nothing from `random_state` where
  no leg is random."""
  named = _named_legs(damages)
  free = [leg for leg in kinematics.LEG_NAMES if leg not in named]
  episode = []
  for entry in damages:
    if isinstance(entry, RandomDamage):
      drawn = entry.draw(random_state, free)
      if drawn is not None:
        episode.append(drawn)
      continue
    if entry.leg == RANDOM_LEG:
      leg = free.pop(random_state.randint(len(free)))
      entry = dataclasses.replace(entry, leg=leg)
    episode.append(entry)
  return tuple(episode)


def strike_step(entry: LegDamage, control_timestep: float) -> int:
  """The control step before whose physics `entry` strikes: the first at or
  after its time (0: from the reset)."""
  return int(math.ceil(entry.at / control_timestep - 1e-9))


@dataclasses.dataclass(frozen=True)
class LegParts:
  """Where one leg sits in a compiled model.

  Attributes:
    actuators: (3,) its servos, hip, knee, ankle.
    joints: (3,) the joints they drive.
    qpos: (3,) those joints' `qpos` addresses.
    bodies: (4,) coxa, femur, tibia, foot.
    geoms: every geom of those bodies.
    tibia_geom: the tibia's capsule.
  """

  actuators: np.ndarray
  joints: np.ndarray
  qpos: np.ndarray
  bodies: np.ndarray
  geoms: np.ndarray
  tibia_geom: int

  @property
  def tibia(self) -> int:
    return int(self.bodies[2])

  @property
  def foot(self) -> int:
    return int(self.bodies[3])


def leg_parts(walker, physics) -> dict[str, LegParts]:
  """Each leg's `LegParts` in `physics`, by ring name."""
  model = walker.mjcf_model
  parts = {}
  for leg in kinematics.LEG_NAMES:
    joints = [model.find('joint', f'{leg}_{j}') for j in kinematics.JOINT_NAMES]
    actuators = [
        next(a for a in walker.actuators if a.joint is joint)
        for joint in joints
    ]
    bodies = [
        model.find('body', f'{leg}_{part}')
        for part in ('coxa', 'femur', 'tibia', 'foot')
    ]
    geoms = [geom for body in bodies for geom in body.get_children('geom')]
    parts[leg] = LegParts(
        actuators=np.array(physics.bind(actuators).element_id),
        joints=np.array(physics.bind(joints).element_id),
        qpos=np.array(physics.bind(joints).qposadr),
        bodies=np.array(physics.bind(bodies).element_id),
        geoms=np.array(physics.bind(geoms).element_id),
        tibia_geom=int(
            physics.bind(model.find('geom', f'{leg}_tibia')).element_id
        ),
    )
  return parts


def apply(
    entry: LegDamage,
    parts: LegParts,
    fields: MutableMapping[str, np.ndarray],
    qpos: np.ndarray,
) -> bool:
  """Edits one simulation's model `fields` (`FIELDS`, arrays written in
  place) for `entry` on its leg's `parts`; `qpos` is the state at the
  moment of damage. Returns whether masses changed (then the model's
  constants must follow: `mj_setConst`)."""
  joints = list(entry.joints)
  actuators = parts.actuators[joints]
  if entry.kind == 'passive':
    fields['actuator_gainprm'][actuators, 0] = 0.0
    fields['actuator_biasprm'][actuators, 1:3] = 0.0
  elif entry.kind == 'weak':
    fields['actuator_forcerange'][actuators] *= cast(float, entry.k)
  elif entry.kind == 'locked':
    angles = qpos[parts.qpos[joints]]
    fields['jnt_range'][parts.joints[joints]] = angles[:, None]
    fields['jnt_solref'][parts.joints[joints]] = LOCKED_SOLREF
  elif entry.kind == 'lost':
    for name in ('geom_contype', 'geom_conaffinity'):
      fields[name][parts.geoms] = 0
    fields['geom_rgba'][parts.geoms, 3] = 0.0
    fields['body_mass'][parts.bodies] *= LOST_MASS_FRACTION
    fields['body_inertia'][parts.bodies] *= LOST_MASS_FRACTION
    return True
  elif entry.kind == 'short':
    kept = 1.0 - cast(float, entry.fraction)  # Checked: a short leg has one.
    fields['geom_size'][parts.tibia_geom, 1] *= kept
    fields['geom_pos'][parts.tibia_geom] *= kept
    fields['body_pos'][parts.foot] *= kept
    fields['body_ipos'][parts.tibia] *= kept
    fields['body_mass'][parts.tibia] *= kept
    # A rod's inertia across it goes as m L^2; along it (m r^2 / 2, ~1% of
    # that) it would go as m, and is scaled alike.
    fields['body_inertia'][parts.tibia] *= kept**3
    return True
  return False


def set_constants(model: mujoco.MjModel) -> None:
  """The model's constants (subtree masses, inverse weights, ...) after its
  masses changed, computed on scratch data, so that the episode's own state
  goes on. On the intact masses they are the compiler's, bit for bit."""
  mujoco.mj_setConst(model, mujoco.MjData(model))


def observation(
    episode: Sequence[LegDamage], struck: Sequence[bool]
) -> np.ndarray:
  """(6, len(KINDS)) 1 where a leg has a kind of damage that has struck:
  the observation of a robot that is told (`damage_observation`)."""
  told = np.zeros((len(kinematics.LEG_NAMES), len(KINDS)))
  for entry, done in zip(episode, struck):
    if done:
      told[kinematics.LEG_NAMES.index(entry.leg), KINDS.index(entry.kind)] = 1
  return told
