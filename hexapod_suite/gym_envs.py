"""The suite's tasks as Gymnasium environments (the optional `[gym]` extra).

    env = gymnasium.make('hexapod_suite.gym_envs:RoughWalk-v0', gait='wave')

A thin adapter over `suite.load`: observations are the task's entries
flattened in sorted key order into one float32 Box (what Stable-Baselines3
and most Gymnasium code expect), the action is the task's own (7-D RL-CPG by
default, or `action_space='joints'`). A failure (Section 3.3) is `terminated`;
the time or distance limit is `truncated`. Keyword arguments of `make` are
the task's (`suite.load`'s task_kwargs), plus `render_mode='rgb_array'`.
"""

from typing import Any, Optional

import gymnasium
from gymnasium import spaces
import numpy as np

from hexapod_suite import suite

ENVIRONMENTS = {'RoughWalk-v0': 'rough_walk', 'FlatWalk-v0': 'flat_walk',
                'TerrainWalk-v0': 'terrain_walk'}
RENDER_SIZE = (240, 320)  # Height, width of rgb_array frames.
_ERR_NEEDS_RESET = ('The episode has ended (or not begun): call reset() '
                    'before step().')


def _box(spec, dtype) -> spaces.Box:
  low = np.broadcast_to(getattr(spec, 'minimum', -np.inf), spec.shape)
  high = np.broadcast_to(getattr(spec, 'maximum', np.inf), spec.shape)
  return spaces.Box(low.astype(dtype), high.astype(dtype), spec.shape, dtype)


class HexapodEnv(gymnasium.Env):
  """One task of the suite behind Gymnasium's API."""

  metadata = {'render_modes': ['rgb_array'], 'render_fps': 100}

  def __init__(self, task: str = 'rough_walk',
               render_mode: Optional[str] = None, camera: str = 'walker/tracking',
               **task_kwargs):
    if render_mode not in (None, 'rgb_array'):
      raise ValueError(f"render_mode must be None or 'rgb_array', got "
                       f'{render_mode!r}.')
    self.render_mode = render_mode
    self._camera = camera
    self._task, self._task_kwargs = task, task_kwargs
    self._env = suite.load(suite.DOMAIN, task, task_kwargs=task_kwargs)
    self._needs_reset = True
    spec = self._env.observation_spec()
    self._keys = tuple(sorted(spec))
    size = sum(int(np.prod(spec[key].shape)) for key in self._keys)
    self.observation_space = spaces.Box(-np.inf, np.inf, (size,), np.float32)
    self.action_space = _box(self._env.action_spec(), np.float32)
    self.metadata = dict(self.metadata,
                         render_fps=round(1 / self._env.control_timestep()))

  @property
  def dm_env(self):
    """The dm_env environment underneath."""
    return self._env

  @property
  def observation_keys(self) -> tuple[str, ...]:
    """The task's observation entries, in the order they are flattened."""
    return self._keys

  def _flatten(self, observation) -> np.ndarray:
    return np.concatenate([np.ravel(observation[key]) for key in self._keys]
                          ).astype(np.float32)

  def reset(self, *, seed: Optional[int] = None,
            options: Optional[dict[str, Any]] = None):
    """A new episode; `seed` fixes its terrain and start, as `random` does."""
    del options  # Unused.
    super().reset(seed=seed)
    if self._env is None:  # Closed: Gymnasium's checkers reset after close().
      self._env = suite.load(suite.DOMAIN, self._task,
                             task_kwargs=self._task_kwargs)
    if seed is not None:
      self._env.random_state.seed(seed)
    time_step = self._env.reset()
    self._needs_reset = False
    return self._flatten(time_step.observation), {}

  def step(self, action):
    if self._needs_reset:
      # The dm_env underneath would start a new episode silently.
      raise RuntimeError(_ERR_NEEDS_RESET)
    time_step = self._env.step(np.asarray(action, dtype=float))
    self._needs_reset = time_step.last()
    task = self._env.task
    terminated = bool(time_step.last() and task.termination.is_failure)
    truncated = bool(time_step.last() and not terminated)
    info = {'reward_terms': task.reward_terms,
            'termination': task.termination_reason}
    return (self._flatten(time_step.observation), float(time_step.reward),
            terminated, truncated, info)

  def render(self):
    if self.render_mode != 'rgb_array':
      return None
    height, width = RENDER_SIZE
    return self._env.physics.render(height, width, camera_id=self._camera)

  def close(self):
    """Frees the simulation; a later reset() builds it again."""
    if self._env is not None:  # Gymnasium allows closing twice.
      self._env.close()
      self._env = None
    self._needs_reset = True


for _name, _task in ENVIRONMENTS.items():
  if _name not in gymnasium.registry:
    gymnasium.register(id=_name, entry_point=HexapodEnv,
                       kwargs={'task': _task})
