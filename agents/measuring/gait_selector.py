"""A gait selector driven by the robot's own senses: a slower gait, with more
feet on the ground, when the body tilts; a faster one after a calm spell.

It reads only what the blind robot senses (the attitude observation) and
changes the gait through `set_gait` (`wrappers.CPGAction`, or
`batched.BatchedWalk` for many episodes), which moves the legs to the new
pattern without a jump (`rhythm`). Its thresholds are chosen from the
robot, not fitted to any terrain: Section 3.3 ends an episode at 0.35 rad of
roll or pitch, so a third of that is trouble; the steady tripod's tilt on
the paper's terrain averages 0.016 rad, so under 0.05 rad is calm.
"""

import dataclasses
from typing import Sequence

import numpy as np

from hexapod_suite import cpg


@dataclasses.dataclass(frozen=True)
class SelectorConfig:
  """When to change gait.

  Attributes:
    gaits: fastest first; trouble moves one along, calm one back.
    trouble_tilt: |roll| or |pitch| above this is trouble, rad.
    calm_tilt: both below this is calm, rad.
    calm_s: calm this long moves to the faster gait, s.
    dwell_s: no change within this long of the last one, s (a transition
      places every leg within 5 s, most within 4).
  """

  gaits: tuple[str, ...] = ('tripod', 'tetrapod', 'wave')
  trouble_tilt: float = 0.12
  calm_tilt: float = 0.05
  calm_s: float = 5.0
  dwell_s: float = 2.0

  def __post_init__(self):
    for name in self.gaits:
      cpg.gait(name)
    if not 0 < self.calm_tilt < self.trouble_tilt:
      raise ValueError(
          'SelectorConfig needs 0 < calm_tilt < trouble_tilt, '
          f'got {self.calm_tilt} and {self.trouble_tilt}.'
      )


class GaitSelector:
  """The selector's state for n episodes, updated once per control step."""

  def __init__(
      self, n: int, dt: float, config: SelectorConfig = SelectorConfig()
  ):
    self._config, self._dt = config, dt
    self.level = np.zeros(n, int)  # Index into config.gaits.
    self._since_change = np.full(n, np.inf)
    self._calm_for = np.zeros(n)
    self.changes = np.zeros(n, int)

  def gait_names(self, ids: np.ndarray) -> list[str]:
    return [self._config.gaits[level] for level in self.level[ids]]

  def update(
      self, ids: np.ndarray, attitude: np.ndarray
  ) -> list[tuple[str, np.ndarray]]:
    """Reads episodes `ids`' attitude (len(ids), 3) after a step; returns
    the (gait name, episode ids) to switch now."""
    config = self._config
    tilt = np.abs(attitude[:, :2]).max(axis=1)
    self._since_change[ids] += self._dt
    self._calm_for[ids] = np.where(
        tilt < config.calm_tilt, self._calm_for[ids] + self._dt, 0.0
    )
    free = self._since_change[ids] >= config.dwell_s
    level = self.level[ids]
    slower = (
        free & (tilt > config.trouble_tilt) & (level < len(config.gaits) - 1)
    )
    faster = (
        free & ~slower & (self._calm_for[ids] >= config.calm_s) & (level > 0)
    )
    new_level = level + slower - faster
    changed = ids[new_level != level]
    self.level[ids] = new_level
    self._since_change[changed] = 0.0
    self._calm_for[changed] = 0.0
    self.changes[changed] += 1
    return [
        (name, changed[self.level[changed] == k])
        for k, name in enumerate(config.gaits)
        if np.any(self.level[changed] == k)
    ]

  def reset(self, ids: Sequence[int]) -> None:
    ids = np.asarray(ids, int)
    self.level[ids] = 0
    self._since_change[ids] = np.inf
    self._calm_for[ids] = 0.0
    self.changes[ids] = 0
