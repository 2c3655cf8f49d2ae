"""Stable-Baselines3 on the suite's batched Gymnasium vector environment.

SB3 2.x has no adapter from a Gymnasium 1.x `VectorEnv` to its own `VecEnv`;
`SB3VecEnv` is one, for `hexapod_suite.gym_vector.HexapodVectorEnv` in
autoreset mode SameStep. On an episode's end the returned observation is the
next episode's first one, the last one is `infos[i]['terminal_observation']`,
and `infos[i]['TimeLimit.truncated']` tells PPO to bootstrap the time and
distance limits (not the falls). Needs the [examples] extra.
"""

import gymnasium
from gymnasium.vector.vector_env import AutoresetMode
import numpy as np
from stable_baselines3.common.vec_env import VecEnv

from hexapod_suite import gym_envs  # Registers the environments.

ENV_ID = 'hexapod_suite.gym_envs:RoughWalk-v0'
_IDS = {
    task: 'hexapod_suite.gym_envs:' + name
    for name, task in gym_envs.ENVIRONMENTS.items()
}


def make_vector_env(
    num_envs: int, autoreset_mode: str, task: str = 'rough_walk', **kwargs
):
  """The suite's batched Gymnasium vector environment of `task`, on one
  thread; `kwargs` go to `HexapodVectorEnv` (action space, action filter,
  the task's keyword arguments)."""
  return gymnasium.make_vec(
      _IDS[task],
      num_envs=num_envs,
      vectorization_mode='vector_entry_point',
      num_threads=1,
      autoreset_mode=autoreset_mode,
      **kwargs,
  )


class SB3VecEnv(VecEnv):
  """A Gymnasium 1.x `VectorEnv` in SameStep autoreset mode as an SB3 VecEnv.

  The sub-environments of a batched vector environment are rows of one
  simulation batch, not objects, so `get_attr`/`env_method` reach the vector
  environment itself (the same value for every index) and `set_attr` only
  takes all of them at once.

  Besides SB3's keys, the info of a row whose episode ended carries
  'distance' (the forward distance the episode walked, m, from the
  environment's final info), 'fell' (terminated) and 'termination' (the
  environment's reason).
  """

  def __init__(self, vector_env: gymnasium.vector.VectorEnv):
    mode = vector_env.metadata.get('autoreset_mode')
    if mode != AutoresetMode.SAME_STEP:
      raise ValueError(f'SB3VecEnv needs autoreset_mode=SameStep, got {mode}.')
    self.vector_env = vector_env
    self._actions = None
    super().__init__(
        vector_env.num_envs,
        vector_env.single_observation_space,
        vector_env.single_action_space,
    )

  def reset(self):
    seeds = None if all(s is None for s in self._seeds) else list(self._seeds)
    options = [o for o in self._options if o]
    if options and any(o != options[0] for o in options):
      raise ValueError('The vector environment takes one options dict.')
    observations, info = self.vector_env.reset(
        seed=seeds, options=options[0] if options else None
    )
    self.reset_infos = [dict(_row(info, i)) for i in range(self.num_envs)]
    self._reset_seeds()
    self._reset_options()
    return observations

  def step_async(self, actions: np.ndarray) -> None:
    self._actions = np.asarray(actions, np.float32)

  def step_wait(self):
    observations, rewards, terminated, truncated, info = self.vector_env.step(
        self._actions
    )
    dones = terminated | truncated
    infos = [{} for _ in range(self.num_envs)]
    for i in np.flatnonzero(dones):
      infos[i] = _row(info.get('final_info', {}), i)
      infos[i]['terminal_observation'] = info['final_obs'][i]
      infos[i]['TimeLimit.truncated'] = bool(truncated[i] and not terminated[i])
      infos[i]['fell'] = bool(terminated[i])
      infos[i]['distance'] = float(infos[i]['forward_distance'])
    return observations, rewards.astype(np.float32), dones, infos

  def close(self) -> None:
    self.vector_env.close()

  def _indices(self, indices):
    if indices is None:
      return range(self.num_envs)
    if isinstance(indices, int):
      return [indices]
    return indices

  def get_attr(self, attr_name, indices=None):
    value = getattr(self.vector_env.unwrapped, attr_name)
    return [value for _ in self._indices(indices)]

  def set_attr(self, attr_name, value, indices=None) -> None:
    if sorted(self._indices(indices)) != list(range(self.num_envs)):
      raise ValueError(
          'A batched vector environment sets attributes of all '
          'its sub-environments at once.'
      )
    setattr(self.vector_env.unwrapped, attr_name, value)

  def env_method(
      self, method_name, *method_args, indices=None, **method_kwargs
  ):
    result = getattr(self.vector_env.unwrapped, method_name)(
        *method_args, **method_kwargs
    )
    return [result for _ in self._indices(indices)]

  def env_is_wrapped(self, wrapper_class, indices=None):
    del wrapper_class  # Rows of a batch are wrapped by nothing.
    return [False for _ in self._indices(indices)]

  def get_images(self):
    raise NotImplementedError('The vector environment does not render.')


def _row(info: dict, i: int) -> dict:
  """Row i of a Gymnasium vector info dict (entries whose mask is set)."""
  row = {}
  for key, value in info.items():
    if key.startswith('_'):
      continue
    mask = info.get('_' + key)
    if mask is not None and not mask[i]:
      continue
    row[key] = _row(value, i) if isinstance(value, dict) else value[i]
  return row
