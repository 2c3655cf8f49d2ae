"""Dynamics randomisation: a robot and a ground that are not the model's.

`randomization` is a task keyword, off by default, so that the paper's
environment is unchanged: {'friction': [0.3, 1.25], 'payload': [0, 1],
...}. Each range is drawn uniformly per episode from the episode's
`random_state`, after the terrain, the start and the damage (an episode
walks the ground the unrandomised one of its seed walks):

- `friction`: the contacts' sliding friction, the ground's and the
  walker's geoms' (MuJoCo takes the larger of a pair: the ground's alone
  would change nothing on feet of 1);
- `payload`: kg added to the torso, at its centre of mass;
- `com_shift`: m, the torso's centre of mass moved by U[-s, s] along x and
  along y, s drawn from the range;
- `servo_gain`: x every servo's kp and kv;
- `force_limit`: x every servo's force range;
- `latency`: s between a joint target and its servo, in whole control
  steps;
- `push`: m/s, a horizontal velocity added to the torso every
  `push_every` s, its speed drawn per push, its heading uniform;
- `observation_noise`: x legged_gym's per-sensor noise scales
  (`NOISE_SCALES`), Gaussian, every step (the strength, not a range).

The model's edits and every push are drawn at reset (`Dynamics`), so that
the batched engine walks an episode from what its reset drew, as it does a
damage. The noise comes from a generator of the episode's own, seeded at
reset.
"""

import collections
import dataclasses
from typing import Mapping, Optional

import dm_env
import numpy as np

from hexapod_suite import arguments
from hexapod_suite import environment_wrapper

# legged_gym's noise scales (`legged_robot_config.py`, noise_level 1) for
# the sensors this robot has; attitude takes gravity's. Foot contacts are
# switches and keep no noise. Torques: legged_gym observes none; 0.05 N m is
# ~1% of a servo's 4 N m.
NOISE_SCALES = {
    'walker/angular_velocity': 0.2,
    'walker/attitude': 0.05,
    'walker/joint_torques': 0.05,
    'walker/joint_velocities': 1.5,
    'walker/linear_velocity': 0.1,
}
RANGES = (
    'friction',
    'payload',
    'com_shift',
    'servo_gain',
    'force_limit',
    'latency',
    'push',
)
DEFAULT_PUSH_EVERY = (
    5.0  # s; legged_gym pushes every 15 s, episodes here are 10-50.
)
# The model's fields an episode's dynamics edits.
FIELDS = (
    'geom_friction',
    'body_mass',
    'body_ipos',
    'actuator_gainprm',
    'actuator_biasprm',
    'actuator_forcerange',
)
_ERR_KEYS = 'randomization: unknown options {names}; valid: {valid}.'
_ERR_RANGE = (
    'randomization {name}: expected [low, high] with {bound}; got {value!r}.'
)
_BOUNDS = {
    'friction': ('0 < low', lambda low: low > 0),
    'payload': ('0 <= low', lambda low: low >= 0),
    'com_shift': ('0 <= low', lambda low: low >= 0),
    'servo_gain': ('0 < low', lambda low: low > 0),
    'force_limit': ('0 < low', lambda low: low > 0),
    'latency': ('0 <= low', lambda low: low >= 0),
    'push': ('0 <= low', lambda low: low >= 0),
}


@dataclasses.dataclass(frozen=True)
class Randomization:
  """The options of a task's randomisation: ranges (low, high), or None
  where that quantity keeps the model's value."""

  friction: Optional[tuple[float, float]] = None
  payload: Optional[tuple[float, float]] = None
  com_shift: Optional[tuple[float, float]] = None
  servo_gain: Optional[tuple[float, float]] = None
  force_limit: Optional[tuple[float, float]] = None
  latency: Optional[tuple[float, float]] = None
  push: Optional[tuple[float, float]] = None
  push_every: float = DEFAULT_PUSH_EVERY
  observation_noise: float = 0.0

  def __post_init__(self):
    for name in RANGES:
      value = getattr(self, name)
      if value is not None:
        object.__setattr__(self, name, _checked_range(name, value))
    object.__setattr__(
        self,
        'push_every',
        arguments.checked_real(
            self.push_every,
            'randomization push_every',
            'a time > 0 s',
            lambda t: t > 0,
        ),
    )
    object.__setattr__(
        self,
        'observation_noise',
        arguments.checked_real(
            self.observation_noise,
            'randomization observation_noise',
            '>= 0',
            lambda k: k >= 0,
        ),
    )

  @property
  def edits_model(self) -> bool:
    return any(
        getattr(self, name) is not None
        for name in (
            'friction',
            'payload',
            'com_shift',
            'servo_gain',
            'force_limit',
        )
    )


def _checked_range(name: str, value) -> tuple[float, float]:
  bound, holds = _BOUNDS[name]
  if not isinstance(value, (list, tuple)) or len(value) != 2:
    raise ValueError(_ERR_RANGE.format(name=name, bound=bound, value=value))
  low, high = (
      arguments.checked_real(
          v, f'randomization {name}', 'a number', lambda v: True
      )
      for v in value
  )
  if not holds(low) or high < low:
    raise ValueError(
        _ERR_RANGE.format(name=name, bound=f'{bound} <= high', value=value)
    )
  return (low, high)


def parse(randomization) -> Optional[Randomization]:
  """`randomization` as a `Randomization`: None (off), a dict of its
  fields, or one; ValueError naming an unknown option or a bad range."""
  if randomization is None or isinstance(randomization, Randomization):
    return randomization
  if not isinstance(randomization, Mapping):
    raise TypeError(
        f'randomization must be a dict of options; got {randomization!r}.'
    )
  valid = [field.name for field in dataclasses.fields(Randomization)]
  unknown = sorted(set(randomization) - set(valid))
  if unknown:
    raise ValueError(_ERR_KEYS.format(names=unknown, valid=valid))
  return Randomization(**randomization)


@dataclasses.dataclass(frozen=True)
class Dynamics:
  """What one episode drew: the model's values, the latency in control
  steps, each push (the control step it comes before, its (vx, vy) m/s)
  and the seed of its observation noise."""

  friction: Optional[float] = None
  payload: Optional[float] = None
  com_shift: Optional[tuple[float, float]] = None
  servo_gain: Optional[float] = None
  force_limit: Optional[float] = None
  latency_steps: int = 0
  pushes: tuple[tuple[int, float, float], ...] = ()
  noise_seed: int = 0


def draw(
    options: Randomization,
    random_state: np.random.RandomState,
    control_timestep: float,
    step_limit: int,
) -> Dynamics:
  """An episode's `Dynamics`: each option that is on drawn, in the order
  of `RANGES`, then the noise's seed (where it is on)."""

  def uniform(name):
    value = getattr(options, name)
    return None if value is None else float(random_state.uniform(*value))

  friction = uniform('friction')
  payload = uniform('payload')
  shift = uniform('com_shift')
  com_shift = None
  if shift is not None:
    x, y = random_state.uniform(-shift, shift, 2)
    com_shift = (float(x), float(y))
  servo_gain = uniform('servo_gain')
  force_limit = uniform('force_limit')
  latency = uniform('latency')
  latency_steps = (
      0 if latency is None else int(round(latency / control_timestep))
  )
  pushes: tuple[tuple[int, float, float], ...] = ()
  if options.push is not None:
    every = max(1, int(round(options.push_every / control_timestep)))
    steps = np.arange(every, step_limit, every)
    speeds = random_state.uniform(*options.push, size=len(steps))
    headings = random_state.uniform(0, 2 * np.pi, size=len(steps))
    pushes = tuple(
        (int(s), float(v * np.cos(a)), float(v * np.sin(a)))
        for s, v, a in zip(steps, speeds, headings)
    )
  noise_seed = (
      int(random_state.randint(2**31)) if options.observation_noise else 0
  )
  return Dynamics(
      friction,
      payload,
      com_shift,
      servo_gain,
      force_limit,
      latency_steps,
      pushes,
      noise_seed,
  )


@dataclasses.dataclass(frozen=True)
class ModelParts:
  """Where the randomised quantities live in the compiled model."""

  torso: int
  contact_geoms: np.ndarray  # The ground's and the walker's geoms.
  actuators: np.ndarray
  root_velocity: slice  # The torso's free joint's linear dofs in qvel.


def apply(
    dynamics: Dynamics, parts: ModelParts, fields: Mapping[str, np.ndarray]
) -> bool:
  """Edits the model's `fields` (`FIELDS`, views of an intact model) to
  `dynamics`; whether a mass moved (the model's constants then need
  `damage.set_constants`)."""
  if dynamics.friction is not None:
    fields['geom_friction'][parts.contact_geoms, 0] = dynamics.friction
  if dynamics.payload is not None:
    fields['body_mass'][parts.torso] += dynamics.payload
  if dynamics.com_shift is not None:
    fields['body_ipos'][parts.torso, :2] += dynamics.com_shift
  actuators = parts.actuators
  if dynamics.servo_gain is not None:
    # A position servo: gain (kp), bias (0, -kp, -kv).
    fields['actuator_gainprm'][actuators, 0] *= dynamics.servo_gain
    fields['actuator_biasprm'][actuators, 1:3] *= dynamics.servo_gain
  if dynamics.force_limit is not None:
    fields['actuator_forcerange'][actuators] *= dynamics.force_limit
  return dynamics.payload is not None or dynamics.com_shift is not None


def push_at(dynamics: Dynamics, step: int) -> Optional[tuple[float, float]]:
  """The horizontal velocity (m/s) added before control step `step`, if
  a push comes then."""
  for at, vx, vy in dynamics.pushes:
    if at == step:
      return (vx, vy)
  return None


def noisy(
    observation: Mapping[str, np.ndarray],
    strength: float,
    random_state: np.random.RandomState,
) -> dict[str, np.ndarray]:
  """`observation` ((..., size) per key) with Gaussian noise of `strength`
  × `NOISE_SCALES`, drawn key by key in `NOISE_SCALES`' order."""
  noisy_observation = dict(observation)
  for key, scale in NOISE_SCALES.items():
    value = np.asarray(observation[key])
    noisy_observation[key] = (
        value + strength * scale * random_state.standard_normal(value.shape)
    )
  return noisy_observation


class NoisyObservation(environment_wrapper.Wrapper):
  """A task's environment whose observations carry the sensors' noise.

  The noise comes from the task's generator (`Walk.noise_random_state`),
  which every reset seeds from the episode's draw, so that an episode's
  noise is the same in every engine. It wraps the Composer environment,
  under the CPG wrapper: the damage reflex senses what the policy senses.
  """

  def __init__(self, env: dm_env.Environment, strength: float):
    super().__init__(env)
    self._strength = strength

  def _noisy(self, time_step: dm_env.TimeStep) -> dm_env.TimeStep:
    observation = collections.OrderedDict(time_step.observation)
    observation.update(
        noisy(observation, self._strength, self._env.task.noise_random_state)
    )
    return time_step._replace(observation=observation)

  def reset(self) -> dm_env.TimeStep:
    return self._noisy(self._env.reset())

  def step(self, action) -> dm_env.TimeStep:
    return self._noisy(self._env.step(action))
