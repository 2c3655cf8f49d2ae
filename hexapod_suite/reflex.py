"""A reflex that finds a lost, passive or locked leg from the robot's own
senses.

It reads what the paper's observation holds and the servos' own angles and
targets, each control step:

- a **passive** leg's servos are unpowered and report no torque: all three
  of its |tau| stay below `PASSIVE_TORQUE` for `PASSIVE_STEPS` steps. An
  intact leg's largest |tau| never fell below 0.004 N m in a step of any
  gait on the ladder;
- a **lost** leg never touches the ground: its foot has no contact for
  `LOST_STANCE_STEPS` steps in which its oscillator is in stance (y >= 0),
  counted since its last contact (a second leg: `SECOND_LOST_STANCE_STEPS`).
  One tripod stance is 40 steps, so a lost leg is found within about 0.8 s.
  An intact foot can go as long without ground over a step's edge or a
  hole: on the ladder's harder half the reflex fires on intact robots too
  (docs/damage.md). Gating it on the
  knee's mean torque (a stump carries no shank) halved the pure CPG's false
  alarms on design terrains but hid every lost leg from `rl_cpg`, whose
  actions keep the stump's servos working; it is not used;
- a **locked** leg stands still: over the last `STILL_STEPS` steps none of
  its three angles moved `STILL_RATIO` of what its servo targets moved,
  while they moved at least `STILL_COMMAND`. On the ladder an intact leg's
  angles moved at least 0.24 of its targets in any such window, a locked
  leg's at most 0.011 (docs/damage.md). A single locked joint is not looked
  for.

When it finds a leg it moves the CPG to the five-leg gait without that leg
(`gait_after`, `cpg.FIVE_LEG_GAITS`), through a transition, as `set_gait`
does; when it has found a second, to the four-leg gait without both
(`cpg.FOUR_LEG_GAITS`); a third leaves the gait as it is. A locked leg
still stands where it locked, and its foot drags: the other five feet
reach `LOCKED_LIFT` lower (`body_lift`), which lifts the torso and that
foot off the ground. Both engines call `update` with their own arrays,
(..., 6) per leg, so that they fire at the same step.
"""

from typing import NamedTuple, Optional, Sequence

import numpy as np

from hexapod_suite import cpg
from hexapod_suite import kinematics
from hexapod_suite import terrain

# The observation entries it reads.
CONTACTS = 'walker/foot_contacts'
TORQUES = 'walker/joint_torques'
PASSIVE_TORQUE = 0.005  # N m.
PASSIVE_STEPS = 10  # 0.1 s.
LOST_STANCE_STEPS = 36  # Stance steps without contact: 0.36 s of stance.
# Once a leg is found, a second is lost only after three times as many: on
# a damaged robot the torso tilts towards the damaged corner and the
# diagonal foot hangs, for up to 90 stance steps on the paper's ground
# (validation terrains, every leg lost, passive or locked, 30 s).
SECOND_LOST_STANCE_STEPS = 3 * LOST_STANCE_STEPS
STILL_STEPS = 40  # 0.4 s: a tripod's stance, a third of a wave's.
STILL_RATIO = 0.1
STILL_COMMAND = 0.05  # rad.
# How much lower the other feet reach once a locked leg is found, m: the
# rugged ground's height variation, the compensation of a full action. Pure
# five-leg gaits walked 1.7 times as far with it (validation terrains,
# heading held; docs/damage.md).
LOCKED_LIFT = terrain.DEFAULT_MAX_HEIGHT
LIFT_STEPS = 100  # The lift is reached over 1 s, a five-leg gait's cycle.


class ReflexState(NamedTuple):
  """Per episode and leg, (..., 6): the steps each sign has lasted, whether
  the reflex has found the leg, and whether it found it standing still;
  per episode the last `STILL_STEPS` servo angles and targets
  (..., STILL_STEPS, 18) and how many steps they hold."""

  quiet_steps: np.ndarray
  stance_without_contact: np.ndarray
  found: np.ndarray
  found_still: np.ndarray
  angles: np.ndarray
  targets: np.ndarray
  recorded: np.ndarray


def initial_state(batch_shape: tuple[int, ...] = ()) -> ReflexState:
  shape = batch_shape + (len(kinematics.LEG_NAMES),)
  window = batch_shape + (STILL_STEPS, 3 * len(kinematics.LEG_NAMES))
  return ReflexState(
      np.zeros(shape, int),
      np.zeros(shape, int),
      np.zeros(shape, bool),
      np.zeros(shape, bool),
      np.zeros(window),
      np.zeros(window),
      np.zeros(batch_shape, int),
  )


def update(
    state: ReflexState,
    contacts: np.ndarray,
    torques: np.ndarray,
    in_stance: np.ndarray,
    angles: np.ndarray,
    targets: np.ndarray,
) -> tuple[ReflexState, np.ndarray]:
  """One control step: the new state and the legs found at this step.

  Args:
    state: the last step's `ReflexState`.
    contacts: (..., 6) the foot contacts observed after the step, 0 or 1.
    torques: (..., 18) the servo torques observed after it, N m.
    in_stance: (..., 6) whether each oscillator was in stance (y >= 0) at
      the step.
    angles: (..., 18) the servos' joint angles after the step, rad.
    targets: (..., 18) the targets the servos held in the step, rad.
  """
  quiet = np.all(
      np.abs(np.reshape(torques, np.shape(torques)[:-1] + (-1, 3)))
      < PASSIVE_TORQUE,
      axis=-1,
  )
  quiet_steps = np.where(quiet, state.quiet_steps + 1, 0)
  touching = np.asarray(contacts) > 0.5
  missing = np.where(
      touching,
      0,
      state.stance_without_contact + np.asarray(in_stance, int),
  )
  history = _recorded(state, angles, targets)
  still = _standing_still(*history)
  lost_after = np.where(
      state.found.any(axis=-1, keepdims=True),
      SECOND_LOST_STANCE_STEPS,
      LOST_STANCE_STEPS,
  )
  found_now = ~state.found & (
      (quiet_steps >= PASSIVE_STEPS) | (missing >= lost_after) | still
  )
  return (
      ReflexState(
          quiet_steps,
          missing,
          state.found | found_now,
          state.found_still | (found_now & still),
          *history,
      ),
      found_now,
  )


def _recorded(
    state: ReflexState, angles: np.ndarray, targets: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
  """The windows with this step's angles and targets in the oldest slot."""
  slot = (state.recorded % STILL_STEPS)[..., None, None]
  newest = np.arange(STILL_STEPS)[:, None] == slot
  return (
      np.where(newest, np.asarray(angles)[..., None, :], state.angles),
      np.where(newest, np.asarray(targets)[..., None, :], state.targets),
      state.recorded + 1,
  )


def _standing_still(
    angles: np.ndarray, targets: np.ndarray, recorded: np.ndarray
) -> np.ndarray:
  """(..., 6) whether each leg's angles stood still while its targets moved,
  over a full window."""

  def leg_motion(window):
    moved = window.max(axis=-2) - window.min(axis=-2)
    return np.reshape(moved, moved.shape[:-1] + (-1, 3)).max(axis=-1)

  commanded = leg_motion(targets)
  return (
      (recorded >= STILL_STEPS)[..., None]
      & (commanded >= STILL_COMMAND)
      & (leg_motion(angles) < STILL_RATIO * commanded)
  )


def body_lift(
    found_still: np.ndarray, first_leg: np.ndarray, since: np.ndarray
) -> np.ndarray:
  """(..., 6) the compensation the reflex adds to each foot, m: where the
  leg found first stood still, -`LOCKED_LIFT` for the other legs, reached
  linearly over `LIFT_STEPS` steps from the step the reflex fired.

  Args:
    found_still: (..., 6) `ReflexState.found_still`.
    first_leg: (...,) the leg found first (ring index; any where none).
    since: (...,) steps since the reflex fired (< 0: not yet).
  """
  since = np.asarray(since)[..., None]
  first = np.asarray(first_leg)[..., None]
  locked_first = np.take_along_axis(found_still, np.maximum(first, 0), -1)
  share = np.minimum(np.maximum(since, 0) / LIFT_STEPS, 1.0)
  lifted = (np.arange(found_still.shape[-1]) != first) & locked_first
  return np.where(lifted & (since >= 0), -LOCKED_LIFT * share, 0.0)


def first_leg(found_now: Sequence[bool] | np.ndarray) -> int:
  """Of the legs `found_now` (6,), the first in ring order."""
  return int(np.flatnonzero(found_now)[0])


def gait_after(found: Sequence[bool] | np.ndarray) -> Optional[str]:
  """The gait to walk once the legs `found` (6,) are all the reflex has
  found: the five-leg gait without one, the four-leg gait without two
  (`cpg.FIVE_LEG_GAITS`, `cpg.FOUR_LEG_GAITS`); None for more, where the
  gait stays."""
  legs = tuple(kinematics.LEG_NAMES[leg] for leg in np.flatnonzero(found))
  if len(legs) == 1:
    return cpg.FIVE_LEG_GAITS[legs[0]].name
  if len(legs) == 2:
    return cpg.FOUR_LEG_GAITS[legs].name
  return None
