"""A reflex that finds a lost or passive leg from the robot's own senses.

It reads what the paper's observation already holds, each control step:

- a **passive** leg's servos are unpowered and report no torque: all three
  of its |tau| stay below `PASSIVE_TORQUE` for `PASSIVE_STEPS` steps. An
  intact leg's largest |tau| never fell below 0.004 N m in a step of any
  gait on the ladder;
- a **lost** leg never touches the ground: its foot has no contact for
  `LOST_STANCE_STEPS` steps in which its oscillator is in stance (y >= 0),
  counted since its last contact. One tripod stance is 40 steps, so a lost
  leg is found within about 0.8 s. An intact foot can go as long without
  ground over a step's edge or a hole: on the ladder's harder half the
  reflex fires on intact robots too (docs/damage.md). Gating it on the
  knee's mean torque (a stump carries no shank) halved the pure CPG's false
  alarms on design terrains but hid every lost leg from `rl_cpg`, whose
  actions keep the stump's servos working; it is not used.

When it finds a leg it moves the CPG to the five-leg gait without that leg
(`gait_after`, `cpg.FIVE_LEG_GAITS`), through a transition, as `set_gait`
does; a second leg found later leaves that gait as it is. Both
engines call `update` with their own arrays, (..., 6) per leg, so that they
fire at the same step.
"""

from typing import NamedTuple, Sequence

import numpy as np

from hexapod_suite import cpg
from hexapod_suite import kinematics

# The observation entries it reads.
CONTACTS = 'walker/foot_contacts'
TORQUES = 'walker/joint_torques'
PASSIVE_TORQUE = 0.005  # N m.
PASSIVE_STEPS = 10  # 0.1 s.
LOST_STANCE_STEPS = 36  # Stance steps without contact: 0.36 s of stance.


class ReflexState(NamedTuple):
  """Per episode and leg, (..., 6): the steps each sign has lasted, and
  whether the reflex has found the leg."""

  quiet_steps: np.ndarray
  stance_without_contact: np.ndarray
  found: np.ndarray


def initial_state(batch_shape: tuple[int, ...] = ()) -> ReflexState:
  shape = batch_shape + (len(kinematics.LEG_NAMES),)
  return ReflexState(
      np.zeros(shape, int), np.zeros(shape, int), np.zeros(shape, bool)
  )


def update(
    state: ReflexState,
    contacts: np.ndarray,
    torques: np.ndarray,
    in_stance: np.ndarray,
) -> tuple[ReflexState, np.ndarray]:
  """One control step: the new state and the legs found at this step.

  Args:
    state: the last step's `ReflexState`.
    contacts: (..., 6) the foot contacts observed after the step, 0 or 1.
    torques: (..., 18) the servo torques observed after it, N m.
    in_stance: (..., 6) whether each oscillator was in stance (y >= 0) at
      the step.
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
  found_now = ~state.found & (
      (quiet_steps >= PASSIVE_STEPS) | (missing >= LOST_STANCE_STEPS)
  )
  return (
      ReflexState(quiet_steps, missing, state.found | found_now),
      found_now,
  )


def first_leg(found_now: Sequence[bool] | np.ndarray) -> int:
  """Of the legs `found_now` (6,), the first in ring order."""
  return int(np.flatnonzero(found_now)[0])


def gait_after(found_now: Sequence[bool] | np.ndarray) -> str:
  """The gait to walk once the legs `found_now` (6,) are the first found:
  the five-leg gait without `first_leg` of them (`cpg.FIVE_LEG_GAITS`)."""
  return cpg.FIVE_LEG_GAITS[kinematics.LEG_NAMES[first_leg(found_now)]].name
