"""What happens to an action before it reaches the robot.

The environments check each action (`checked_action`). Learners may also
low-pass their actions (`ActionFilter`): Eq. 5's parameters and joint
targets should change at the stride's pace (0.4 s), not at 100 Hz. A policy
of noisy torque and velocity sensors, or a learner that explores with
independent noise each step, otherwise makes the servos chatter and the
energy term swamp the reward (docs/decisions/action-filter.md). ARS's
controllers filter their actions, and the Gymnasium environments offer the
same filter (`action_time_constant`).
"""

import numpy as np

# s, of `ActionFilter`: an eighth of a tripod stride.
ACTION_TIME_CONSTANT = 0.05
# A normalised joint action of +-1 moves each joint this far from the
# standing pose, rad (`normalized_joint_targets`;
# docs/decisions/joint-space-actions.md has the measurement behind it).
JOINT_ACTION_SCALE = 0.25

_ERR_SHAPE = 'Expected {what} of shape {expected}, got {got}.'
_ERR_FINITE = '{what} must be finite, got {action}.'
_ERR_NOT_REAL = '{what} must be real numbers, got dtype {dtype}.'


def checked_action(
    action, shape: tuple[int, ...], what: str = 'an action'
) -> np.ndarray:
  """`action` as floats; ValueError unless it has `shape` and is finite,
  TypeError unless it is real numbers (a complex action would lose its
  imaginary part without a word)."""
  action = np.asarray(action)
  if action.dtype.kind not in 'biuf':
    raise TypeError(
        _ERR_NOT_REAL.format(
            what=what[0].upper() + what[1:], dtype=action.dtype
        )
    )
  action = action.astype(float, copy=False)
  if action.shape != tuple(shape):
    raise ValueError(
        _ERR_SHAPE.format(what=what, expected=tuple(shape), got=action.shape)
    )
  if not np.isfinite(action).all():
    raise ValueError(
        _ERR_FINITE.format(what=what[0].upper() + what[1:], action=action)
    )
  return action


def normalized_joint_targets(
    action: np.ndarray, standing: np.ndarray
) -> np.ndarray:
  """Joint targets of normalised actions in [-1, 1]^18: the standing pose
  at 0, `JOINT_ACTION_SCALE` from it at +-1 (clipped)."""
  return standing + JOINT_ACTION_SCALE * np.minimum(
      np.maximum(action, -1.0), 1.0
  )


class ActionFilter:
  """First-order low-pass of actions: y += min(1, dt / tau) (a - y).

  A batch of filters is one filter of an (n, a) initial value; a call with
  `rows` advances only those episodes, element by element as alone.
  """

  def __init__(self, time_constant: float, dt: float, initial: np.ndarray):
    self._blend = min(1.0, dt / time_constant) if time_constant > 0 else 1.0
    self._value = np.array(initial, dtype=float)

  @property
  def value(self) -> np.ndarray:
    """The filtered actions last returned (or the initial value)."""
    return self._value.copy()

  def reset(
      self, initial: np.ndarray, rows: np.ndarray | slice = slice(None)
  ) -> None:
    """Starts `rows` again from `initial`."""
    self._value[rows] = initial

  def __call__(
      self, action: np.ndarray, rows: np.ndarray | slice = slice(None)
  ) -> np.ndarray:
    value = self._value[rows]
    self._value[rows] = value = value + self._blend * (action - value)
    return value
