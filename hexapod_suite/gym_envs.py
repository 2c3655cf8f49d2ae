"""The suite's tasks as Gymnasium environments (the optional `[gym]` extra).

    env = gymnasium.make('hexapod_suite.gym_envs:RoughWalk-v0', gait='wave')
    envs = gymnasium.make_vec('hexapod_suite.gym_envs:RoughWalk-v0',
                              num_envs=16,
                              vectorization_mode='vector_entry_point',
                              num_threads=1)

A thin adapter over `suite.load`: observations are the task's entries
flattened in sorted key order into one float32 Box (what Stable-Baselines3
and most Gymnasium code expect), the action is the task's own (7-D RL-CPG by
default, or `action_space='joints'`). A failure (Section 3.3) is `terminated`;
the time or distance limit is `truncated`. Keyword arguments of `make` are
the task's (`suite.load`'s task_kwargs), plus `render_mode='rgb_array'` and
two options for learners that explore with independent noise each step
(`LearnerActions`). `make_vec` with `vectorization_mode='vector_entry_point'`
gives `gym_vector.HexapodVectorEnv` on the batched engine, whose row i is
this environment reset with seed s + i.
"""

from typing import Any, Optional

import gymnasium
from gymnasium import spaces
import numpy as np

from hexapod_suite import actions
from hexapod_suite import arguments
from hexapod_suite import suite

ENVIRONMENTS = {
    'RoughWalk-v0': 'rough_walk',
    'FlatWalk-v0': 'flat_walk',
    'TerrainWalk-v0': 'terrain_walk',
}
RENDER_SIZE = (240, 320)  # Height, width of rgb_array frames.
_ERR_NEEDS_RESET = (
    'The episode has ended (or not begun): call reset() ' 'before step().'
)
_ERR_NORMALIZED = (
    "normalized_actions applies to action_space='joints' (the "
    'CPG action is in [-1, 1] already).'
)
_ERR_NORMALIZED_TYPE = 'normalized_actions must be a bool, got {value!r}.'
_TIME_CONSTANT_BOUND = 'non-negative, s (0: no filter)'


def box(spec, dtype) -> spaces.Box:
  """A dm_env array spec as a Box."""
  low = np.broadcast_to(getattr(spec, 'minimum', -np.inf), spec.shape)
  high = np.broadcast_to(getattr(spec, 'maximum', np.inf), spec.shape)
  return spaces.Box(low.astype(dtype), high.astype(dtype), spec.shape, dtype)


def observation_keys(observation_spec) -> tuple[str, ...]:
  """The observation entries in the order they are flattened."""
  return tuple(sorted(observation_spec))


def observation_space(observation_spec) -> spaces.Box:
  """One float32 Box of every entry of `observation_spec`."""
  size = sum(int(np.prod(value.shape)) for value in observation_spec.values())
  return spaces.Box(-np.inf, np.inf, (size,), np.float32)


def flatten(
    observation, keys: tuple[str, ...], batch_dims: int = 0
) -> np.ndarray:
  """The entries `keys` of `observation` end to end, as float32; the first
  `batch_dims` axes of every entry are a batch."""
  values = [np.asarray(observation[key]) for key in keys]
  return np.concatenate(
      [value.reshape(value.shape[:batch_dims] + (-1,)) for value in values],
      axis=-1,
  ).astype(np.float32)


class LearnerActions:
  """What a learner's action becomes before the environment takes it.

  Two options, both off by default (the environment then takes the paper's
  actions as they are):
    normalized_actions: joint space only; the action is in [-1, 1]^18 and
      `actions.normalized_joint_targets` maps it around the standing pose
      (0 stands; ARS's policies use the same map).
    action_time_constant: s; > 0 low-passes the actions, clipped to the
      environment's range (`actions.ActionFilter`, ARS's own filter at
      `actions.ACTION_TIME_CONSTANT`), starting each episode from the action
      that holds the gait (0, or the standing pose). Without it, independent
      noise each step at 100 Hz makes the servos chatter and the energy term
      swamp the others (docs/gymnasium.md, "Options for other learners").
  For n environments at once each call names the rows it concerns.
  """

  def __init__(
      self,
      action_spec,
      standing: np.ndarray,
      joint_space: bool,
      normalized_actions: bool,
      action_time_constant: float,
      control_timestep: float,
      n: int = 1,
  ):
    if not isinstance(normalized_actions, (bool, np.bool_)):
      raise TypeError(_ERR_NORMALIZED_TYPE.format(value=normalized_actions))
    # NaN or inf would silently be no filter, or one that never moves.
    action_time_constant = arguments.checked_real(
        action_time_constant,
        'action_time_constant',
        _TIME_CONSTANT_BOUND,
        lambda value: value >= 0,
    )
    if normalized_actions and not joint_space:
      raise ValueError(_ERR_NORMALIZED)
    self._standing = standing
    self._normalized = normalized_actions
    self._rest = standing if joint_space else np.zeros(action_spec.shape)
    self._filter = (
        actions.ActionFilter(
            action_time_constant, control_timestep, np.tile(self._rest, (n, 1))
        )
        if action_time_constant > 0
        else None
    )
    if normalized_actions:
      ones = np.ones(action_spec.shape)
      self.space: spaces.Box = spaces.Box(
          -ones.astype(np.float32), ones.astype(np.float32), dtype=np.float32
      )
    else:
      self.space = box(action_spec, np.float32)
    # The environment's own action range (the environment clips to it).
    self._range = (
        np.broadcast_to(action_spec.minimum, action_spec.shape),
        np.broadcast_to(action_spec.maximum, action_spec.shape),
    )

  def reset(self, rows=slice(None)) -> None:
    """Starts the filter of `rows` again from the gait's action."""
    if self._filter is not None:
      self._filter.reset(self._rest, rows)

  def __call__(self, action: np.ndarray, rows=slice(None)) -> np.ndarray:
    """The environment's actions for rows of learner actions (checked)."""
    if self._normalized:
      action = actions.normalized_joint_targets(action, self._standing)
    elif self._filter is not None:
      # Clipped as the environment would clip it, before the filter: a
      # finite 1.7e308 after -1.7e308 overflowed it, and every later
      # action of the episode was NaN.
      action = np.minimum(np.maximum(action, self._range[0]), self._range[1])
    if self._filter is not None:
      action = self._filter(action, rows)
    return action


class HexapodEnv(gymnasium.Env):
  """One task of the suite behind Gymnasium's API."""

  metadata = {'render_modes': ['rgb_array'], 'render_fps': 100}

  def __init__(
      self,
      task: str = 'rough_walk',
      render_mode: Optional[str] = None,
      camera: str = 'walker/tracking',
      normalized_actions: bool = False,
      action_time_constant: float = 0.0,
      **task_kwargs,
  ):
    if render_mode is not None and not (
        isinstance(render_mode, str) and render_mode == 'rgb_array'
    ):
      raise ValueError(
          f"render_mode must be None or 'rgb_array', got " f'{render_mode!r}.'
      )
    self.render_mode = render_mode
    self._camera = camera
    self._task, self._task_kwargs = task, task_kwargs
    self._env = suite.load(suite.DOMAIN, task, task_kwargs=task_kwargs)
    self._needs_reset = True
    spec = self._env.observation_spec()
    self._keys = observation_keys(spec)
    self.observation_space = observation_space(spec)
    action_spec = self._env.action_spec()
    self._actions = LearnerActions(
        action_spec,
        self._env.task.walker.standing_joint_angles,
        task_kwargs.get('action_space', 'cpg') == 'joints',
        normalized_actions,
        action_time_constant,
        self._env.control_timestep(),
    )
    self.action_space = self._actions.space
    self.metadata = dict(
        self.metadata, render_fps=round(1 / self._env.control_timestep())
    )

  @property
  def dm_env(self):
    """The dm_env environment underneath."""
    return self._env

  @property
  def observation_keys(self) -> tuple[str, ...]:
    """The task's observation entries, in the order they are flattened."""
    return self._keys

  def reset(
      self,
      *,
      seed: Optional[int] = None,
      options: Optional[dict[str, Any]] = None,
  ):
    """A new episode; `seed` fixes its terrain and start, as `random` does."""
    del options  # Unused.
    seed = suite.check_seed(seed, 'seed', states=False)
    super().reset(seed=None if seed is None else int(seed))
    if self._env is None:  # Closed: Gymnasium's checkers reset after close().
      self._env = suite.load(
          suite.DOMAIN, self._task, task_kwargs=self._task_kwargs
      )
    if seed is not None:
      self._env.random_state.seed(seed)
    time_step = self._env.reset()
    self._needs_reset = False
    self._actions.reset()
    return flatten(time_step.observation, self._keys), {}

  def step(self, action):
    if self._needs_reset:
      # The dm_env underneath would start a new episode silently.
      raise RuntimeError(_ERR_NEEDS_RESET)
    action = actions.checked_action(action, self.action_space.shape)
    time_step = self._env.step(self._actions(action[None])[0])
    self._needs_reset = time_step.last()
    task = self._env.task
    terminated = bool(time_step.last() and task.termination.is_failure)
    truncated = bool(time_step.last() and not terminated)
    physics = self._env.physics
    torso = physics.data.xpos[task.walker.layout(physics).torso]
    info = {
        'reward_terms': task.reward_terms,
        'termination': task.termination_reason,
        'forward_distance': float(torso[1] - task.start_position[1]),
    }
    return (
        flatten(time_step.observation, self._keys),
        float(time_step.reward),
        terminated,
        truncated,
        info,
    )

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
    gymnasium.register(
        id=_name,
        entry_point=HexapodEnv,
        vector_entry_point='hexapod_suite.gym_vector:HexapodVectorEnv',
        kwargs={'task': _task},
    )
