"""The central pattern generator: six coupled Hopf oscillators (Section 2.2).

Numpy with a leading batch shape `...`: the state of one network is two
arrays of shape (..., 6), legs in ring order (`kinematics.LEG_NAMES`), so many
networks step at once.

The oscillator turns counter-clockwise in the (x, y) plane. Following Righetti
& Ijspeert (2008), it runs at the stance frequency while y > 0 and at the swing
frequency while y < 0 (the paper's Eq. 2 prints e^(-ay) in both terms: a
typo). During the y < 0 half x rises from -sqrt(mu) to +sqrt(mu), carrying the
foot forward: that half is the swing, and `kinematics.map_to_feet` lifts the
foot in it.
"""

import contextlib
import dataclasses
from typing import Iterator

import numpy as np

from hexapod_suite import compiled

NUM_LEGS = 6


@dataclasses.dataclass(frozen=True)
class Gait:
  """A rhythm: how long each foot is down, and when each leg swings.

  Attributes:
    name: 'tripod', 'tetrapod' or 'wave'.
    duty_factor: epsilon of Table 1, the fraction of the cycle in stance.
    swing_onsets: (6,) when each leg starts its swing, as a fraction of the
      cycle after leg 0's, legs in ring order.
    stride_scale: the stride of Eq. 5 (k0) as a multiple of the mapping's;
      a gait reached by a transition moves to it over one of its cycles
      (`rhythm.Rhythm.stride_scales`).
  """

  name: str
  duty_factor: float
  swing_onsets: tuple[float, ...]
  stride_scale: float = 1.0

  @property
  def phases(self) -> np.ndarray:
    """(6,) the legs' phases, 2 pi per cycle, leg 0 at 0: the theta_ji of
    Eq. 4 are their differences."""
    return -2 * np.pi * np.asarray(self.swing_onsets)

  @property
  def starting_angles(self) -> np.ndarray:
    """(6,) oscillator angles that show these swing onsets from the start.

    Leg 0 sits at angle 0, where a swing ends. An oscillator turns through
    the swing half (pi) in the fraction 1 - eps of the cycle and through the
    stance half in eps, so a leg whose swing starts the fraction `onset`
    later is that far back along its cycle: for eps = 1/2 these are the
    phases; for the tetrapod and wave, starting at the phases would put a
    swing up to 0.14 of a cycle off its table for the whole episode (the
    weak coupling takes minutes to pull it back).
    """
    onset = np.asarray(self.swing_onsets) % 1.0
    swing = 1 - self.duty_factor
    return np.where(
        onset <= swing,
        -np.pi * onset / swing,
        -np.pi - np.pi * (onset - swing) / self.duty_factor,
    )


# Ring order: right front, left front, left middle, left rear, right rear,
# right middle. The paper's Figure 3 is not in its text; these are the
# standard tables. Tripod: alternate legs swing together. Tetrapod: diagonal
# pairs {right rear, left front}, {right middle, left rear}, {right front,
# left middle} in turn. Wave: one leg at a time, rear to front, right side
# first.
GAITS = {
    'tripod': Gait('tripod', 1 / 2, (0, 1 / 2, 0, 1 / 2, 0, 1 / 2)),
    'tetrapod': Gait('tetrapod', 2 / 3, (2 / 3, 0, 2 / 3, 1 / 3, 0, 1 / 3)),
    'wave': Gait('wave', 5 / 6, (2 / 6, 5 / 6, 4 / 6, 3 / 6, 0, 1 / 6)),
}

# Gaits for five legs, one for each leg lost (or passive, or locked): five
# phases at duty factor 3/5. The five legs swing in a cyclic order, a fifth
# of a cycle apart, each for two fifths, so that two legs next in the order
# swing together and the three others, standing, surround the torso. A
# swing lasts as long as in every gait, so stance lasts 1.5 swings (the
# tetrapod's, 2): the walk is faster than any three-phase table at 2/3 (the
# first ones shipped: 0.75-0.95 m against 1.09-1.37 m in 20 s with the leg
# lost). Each is the best of the 16 tables that pass that static test,
# walked by the pure CPG on validation terrains
# (docs/decisions/five-leg-gaits.md, `python -m agents.five_leg_search`).
# The lost leg's own onset, 0, only enters the ring coupling. Onsets in
# ring order: RF, LF, LM, LR, RR, RM.
_FIVE_LEG_DUTY = 3 / 5
# Their strides are 1.5 times the tripod's, so that the body keeps the
# tripod's speed (a stride per stance, and a stance lasts 1.5 swings, the
# tripod's 1): with the tripod's stride the pure CPG walked 62% of the
# tripod's distance on five legs, with this one 86-92% with a leg lost and
# its heading held (docs/damage.md).
_FIVE_LEG_STRIDE_SCALE = 1.5
_FIVE_LEG_ONSETS = {
    'right_front': (0, 0, 3 / 5, 1 / 5, 4 / 5, 2 / 5),
    'left_front': (0, 0, 2 / 5, 4 / 5, 1 / 5, 3 / 5),
    'left_middle': (0, 2 / 5, 0, 4 / 5, 1 / 5, 3 / 5),
    'left_rear': (0, 2 / 5, 4 / 5, 0, 1 / 5, 3 / 5),
    'right_rear': (0, 3 / 5, 1 / 5, 4 / 5, 0, 2 / 5),
    'right_middle': (0, 2 / 5, 4 / 5, 1 / 5, 3 / 5, 0),
}
FIVE_LEG_GAITS = {
    leg: Gait(f'without_{leg}', _FIVE_LEG_DUTY, onsets, _FIVE_LEG_STRIDE_SCALE)
    for leg, onsets in _FIVE_LEG_ONSETS.items()
}
# Gaits for four legs, one for each pair lost: crawls, four phases at duty
# factor 3/4, the only table with three feet always down. The legs swing
# one at a time, a quarter of a cycle apart, and a stance lasts three
# swings, so the stride is three times the tripod's: the tripod's speed.
# Only the pairs of opposite legs leave orders whose stance feet always
# surround the torso; for the others each is the order that walked
# farthest anyway. Each is the best of its six orders, walked by the pure
# CPG with both legs lost and its heading held on validation terrains
# (docs/decisions/five-leg-gaits.md, `python -m agents.five_leg_search
# --four_legs`). The lost legs' onsets, 0, only enter the ring coupling.
# Onsets in quarters, ring order: RF, LF, LM, LR, RR, RM.
_FOUR_LEG_DUTY = 3 / 4
_FOUR_LEG_STRIDE_SCALE = 3.0
_FOUR_LEG_QUARTERS = {
    ('right_front', 'left_front'): (0, 0, 0, 2, 1, 3),
    ('right_front', 'left_middle'): (0, 0, 0, 3, 1, 2),
    ('right_front', 'left_rear'): (0, 0, 3, 0, 1, 2),
    ('right_front', 'right_rear'): (0, 0, 2, 3, 0, 1),
    ('right_front', 'right_middle'): (0, 0, 1, 2, 3, 0),
    ('left_front', 'left_middle'): (0, 0, 0, 3, 1, 2),
    ('left_front', 'left_rear'): (0, 0, 1, 0, 3, 2),
    ('left_front', 'right_rear'): (0, 0, 2, 1, 0, 3),
    ('left_front', 'right_middle'): (0, 0, 2, 1, 3, 0),
    ('left_middle', 'left_rear'): (0, 3, 0, 0, 2, 1),
    ('left_middle', 'right_rear'): (0, 2, 0, 1, 0, 3),
    ('left_middle', 'right_middle'): (0, 2, 0, 1, 3, 0),
    ('left_rear', 'right_rear'): (0, 1, 2, 0, 0, 3),
    ('left_rear', 'right_middle'): (0, 2, 1, 0, 3, 0),
    ('right_rear', 'right_middle'): (0, 1, 2, 3, 0, 0),
}
FOUR_LEG_GAITS = {
    pair: Gait(
        f'without_{pair[0]}_and_{pair[1]}',
        _FOUR_LEG_DUTY,
        tuple(q / 4 for q in quarters),
        _FOUR_LEG_STRIDE_SCALE,
    )
    for pair, quarters in _FOUR_LEG_QUARTERS.items()
}
# Every gait by name: the six-legged ones and those for five and four legs.
_ALL_GAITS = {
    **GAITS,
    **{five.name: five for five in FIVE_LEG_GAITS.values()},
    **{four.name: four for four in FOUR_LEG_GAITS.values()},
}

_ERR_GAIT = 'Unknown gait {name!r}; valid gaits: {valid}.'
_ERR_TAKEN = 'A gait called {name!r} is registered already.'


def gait(name: str) -> Gait:
  """The gait called `name` (of `GAITS`, `FIVE_LEG_GAITS`, `FOUR_LEG_GAITS`
  or `registered`); ValueError naming the valid ones otherwise."""
  if name not in _ALL_GAITS:
    raise ValueError(_ERR_GAIT.format(name=name, valid=sorted(_ALL_GAITS)))
  return _ALL_GAITS[name]


@contextlib.contextmanager
def registered(new: Gait) -> Iterator[Gait]:
  """A gait of your own, known by its name (to `gait=`, `set_gait` and
  the batched engine) within the block: how a search tries candidates."""
  if new.name in _ALL_GAITS:
    raise ValueError(_ERR_TAKEN.format(name=new.name))
  _ALL_GAITS[new.name] = new
  try:
    yield new
  finally:
    del _ALL_GAITS[new.name]


@dataclasses.dataclass(frozen=True)
class HopfParameters:
  """Constants of Eqs. 1-4. The paper gives only a and lambda.

  Attributes:
    mu: squared amplitude; sqrt(mu) = 1 makes k0, k1 of Eq. 5 metres.
    convergence: alpha = beta of Eq. 1, 1/s. Equal rates make the amplitude
      dynamics exactly solvable (see `relax_amplitude`); 10/s pulls a
      perturbed oscillator back to its cycle within a fraction of a stride.
    swing_frequency: omega_sw, rad/s. A swing (half a turn) lasts
      pi / omega_sw = 0.4 s for every gait; stance lasts eps / (1 - eps) times
      as long (Eq. 2), so the tripod cycles at 1.25 Hz.
    sharpness: a of Eq. 2.
    coupling: lambda of Eq. 3.
    offset_x, offset_y: the output offsets of Eq. 3.
    substep: integration step, s; the control step is split into these.
    transition_slowdown: kappa: in a gait transition a leg ahead of the new
      gait's pattern runs at 1 - kappa of its speed until it has fallen back
      into place (`rhythm.transition_step`).
  """

  mu: float = 1.0
  convergence: float = 10.0
  swing_frequency: float = np.pi / 0.4
  sharpness: float = 100.0
  coupling: float = 0.1
  offset_x: float = 0.0
  offset_y: float = 0.0
  substep: float = 0.0025
  transition_slowdown: float = 0.5


def oscillator_frequency(
    y: np.ndarray, duty_factor: float, swing_frequency: float, sharpness: float
) -> np.ndarray:
  """Eq. 2: omega switches from omega_st (y > 0) to omega_sw (y < 0).

  omega_st = (1 - eps) / eps * omega_sw, so stance takes the fraction eps of
  the cycle. The logistic is written with tanh to stay finite for any y.
  """
  stance_frequency = (1 - duty_factor) / duty_factor * swing_frequency
  in_stance = 0.5 * (1 + np.tanh(0.5 * sharpness * np.asarray(y)))
  return in_stance * stance_frequency + (1 - in_stance) * swing_frequency


def coupling_phase_differences(phases: np.ndarray) -> np.ndarray:
  """theta_ji (6, 6) of Eq. 4: how far oscillator j leads oscillator i."""
  return phases[None, :] - phases[:, None]


def ring_coupling(theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
  """cos(theta_ji) and sin(theta_ji) (6, 6), zero except for ring neighbours.

  Eq. 4 couples each oscillator to its two neighbours only. The ring is
  closed (oscillators 1 and 6 are neighbours, as Figure 2 draws it; the
  text's |j - i| <= 1 would drop that link).
  """
  legs = np.arange(NUM_LEGS)
  neighbours = np.zeros((NUM_LEGS, NUM_LEGS), bool)
  neighbours[legs, (legs + 1) % NUM_LEGS] = True
  neighbours[legs, (legs - 1) % NUM_LEGS] = True
  return (
      np.where(neighbours, np.cos(theta), 0.0),
      np.where(neighbours, np.sin(theta), 0.0),
  )


def coupling_term(
    x: np.ndarray, y: np.ndarray, ring: tuple[np.ndarray, np.ndarray]
) -> np.ndarray:
  """Eq. 4 summed over j: sum_j Delta_ji for each oscillator i, (..., 6).

  Delta_ji = y_j cos(theta_ji) - x_j sin(theta_ji): the y of oscillator j
  turned back by the lead it should have over i. `ring` is `ring_coupling`'s.
  """
  cos, sin = ring
  return y @ cos.T - x @ sin.T


def hopf_vector_field(
    x: np.ndarray,
    y: np.ndarray,
    duty_factor: float,
    ring: tuple[np.ndarray, np.ndarray],
    params: HopfParameters,
) -> tuple[np.ndarray, np.ndarray]:
  """Eq. 3 (Eq. 1 plus coupling): (dx/dt, dy/dt) of the offset-free state.

  `step` integrates exactly this field; the function is kept for reference
  and for checking the integrator.
  """
  radial = params.convergence * (params.mu - x**2 - y**2)
  omega = oscillator_frequency(
      y, duty_factor, params.swing_frequency, params.sharpness
  )
  dx = radial * x - omega * y
  dy = radial * y + omega * x + params.coupling * coupling_term(x, y, ring)
  return dx, dy


def relax_amplitude(
    x: np.ndarray, y: np.ndarray, rate: float, mu: float, dt: float | np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
  """The radial part of Eq. 1 solved exactly over dt (a number, or one per
  oscillator, (..., 6)).

  With alpha = beta = rate, r' = rate (mu - r^2) r is a logistic equation in
  r^2: r^2(t) = mu r0^2 / (r0^2 + (mu - r0^2) e^(-2 rate mu t)). Any r0 > 0
  moves monotonically towards sqrt(mu), whatever dt: the integrator cannot
  diverge.
  """
  r0_squared = x**2 + y**2
  decay = np.exp(-2 * rate * mu * dt)
  scale = np.sqrt(mu / (r0_squared + (mu - r0_squared) * decay))  # r / r0.
  return x * scale, y * scale


def step(
    x: np.ndarray,
    y: np.ndarray,
    duty_factor: float,
    ring: tuple[np.ndarray, np.ndarray],
    params: HopfParameters,
    dt: float | np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
  """Advances offset-free states (..., 6) by dt under Eq. 3 (dt may differ
  per oscillator, (..., 6): a gait transition slows some down).

  Each substep splits the field (Strang): half an exact amplitude relaxation,
  an exact rotation at Eq. 2's frequency taken at the midpoint, the coupling
  as an explicit increment of y, and the other half relaxation. Rotation
  preserves the amplitude and the relaxation bounds it, so the state stays
  bounded for any number of steps.
  """
  substeps = max(1, int(np.ceil(np.max(dt) / params.substep - 1e-9)))
  h = dt / substeps
  rate, mu = params.convergence, params.mu
  for _ in range(substeps):
    x, y = relax_amplitude(x, y, rate, mu, h / 2)
    half_turn = (
        0.5
        * h
        * oscillator_frequency(
            y, duty_factor, params.swing_frequency, params.sharpness
        )
    )
    y_mid = y * np.cos(half_turn) + x * np.sin(half_turn)
    angle = h * oscillator_frequency(
        y_mid, duty_factor, params.swing_frequency, params.sharpness
    )
    cos, sin = np.cos(angle), np.sin(angle)
    x, y = x * cos - y * sin, x * sin + y * cos
    y = y + h * params.coupling * coupling_term(x, y, ring)
    x, y = relax_amplitude(x, y, rate, mu, h / 2)
  return x, y


def outputs(
    x: np.ndarray, y: np.ndarray, params: HopfParameters
) -> tuple[np.ndarray, np.ndarray]:
  """The network's output signals (x_i, y_i) of Eq. 3, offsets added."""
  return output_signals(x, y, params.offset_x, params.offset_y)


@compiled.formula
def output_signals(
    x: np.ndarray, y: np.ndarray, offset_x: float, offset_y: float
) -> tuple[np.ndarray, np.ndarray]:
  """`outputs` of offset-free states (..., 6), for compiled callers."""
  return x + offset_x, y + offset_y


def initial_state(
    gait_: Gait, params: HopfParameters, batch_shape: tuple[int, ...] = ()
) -> tuple[np.ndarray, np.ndarray]:
  """States (..., 6) on the limit cycle at the gait's phases.

  With lambda = 0.1 the coupling needs minutes to lock phases from an
  arbitrary start; starting at the gait's `starting_angles` skips that.
  """
  radius = np.sqrt(params.mu)
  angles = np.broadcast_to(gait_.starting_angles, batch_shape + (NUM_LEGS,))
  return radius * np.cos(angles), radius * np.sin(angles)


def phase_observation(x: np.ndarray, y: np.ndarray) -> np.ndarray:
  """(sin, cos) of each oscillator's angle, (..., 12), legs interleaved."""
  angle = np.arctan2(y, x)
  return np.stack([np.sin(angle), np.cos(angle)], axis=-1).reshape(
      np.shape(x)[:-1] + (2 * NUM_LEGS,)
  )
