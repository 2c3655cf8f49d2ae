"""The suite's tasks as a Gymnasium vector environment on the batched engine.

    envs = gymnasium.make_vec('hexapod_suite.gym_envs:RoughWalk-v0',
                              num_envs=16,
                              vectorization_mode='vector_entry_point',
                              num_threads=1)

`HexapodVectorEnv` steps its sub-environments as one `batched.BatchedWalk`:
one call into MuJoCo per step for all of them, with the GIL released, and
the observation, reward and termination computed for all at once. Row i is
`gym_envs.HexapodEnv` reset with seed s + i (and, after each of its episodes,
reset again from its own random stream), stepped with the same actions, bit
for bit (tests/test_gym_vector.py).

Gymnasium 1.x conventions: batched spaces; `terminated` for the failures of
Section 3.3 (and a simulation MuJoCo refused to advance), `truncated` for the
time and distance limits; `metadata['autoreset_mode']` is the mode asked
for, NEXT_STEP (Gymnasium's default: the step after an episode's last one
resets that sub-environment, ignores its action and returns reward 0) or
SAME_STEP (the last step resets it at once and returns its first
observation, with `info['final_obs']` and `info['final_info']`).

`reset(options={'reset_mask': m})` restarts the rows where m, num_envs
bools, is True; as in Gymnasium's SyncVectorEnv anything else is refused
(here a ValueError naming reset_mask), but an all-False mask changes nothing
instead of being an error, and the caller's dict keeps its mask. The first
reset must start every row: SyncVectorEnv's would leave the others without
an episode, to fail at their first step.
"""

from typing import Any, Mapping, Optional, Sequence, TypeGuard

import gymnasium
from gymnasium.vector import utils as vector_utils
from gymnasium.vector.vector_env import AutoresetMode
import numpy as np

from hexapod_suite import actions
from hexapod_suite import batched
from hexapod_suite import gym_envs
from hexapod_suite import rewards

_NONE = int(rewards.Termination.NONE)
_MODES = (AutoresetMode.NEXT_STEP, AutoresetMode.SAME_STEP)
_ERR_MODE = 'autoreset_mode must be one of {valid}, got {mode!r}.'
_ERR_SEEDS = (
    'reset(seed=...) takes an int, None, or a list of one seed per '
    'environment ({n}: ints or None); got {seed!r}.'
)
# numpy's RandomState takes seeds in [0, 2**32 - 1].
_MAX_SEED = 2**32 - 1
_ERR_SEED_RANGE = (
    'reset(seed={seed!r}) must be in [0, {top}]: environment i '
    'takes seed + i, and numpy seeds are in [0, 2**32 - 1].'
)
_ERR_SEED_ENTRY = (
    'reset(seed=...) gives environment {i} seed {seed!r}; '
    'seeds are in [0, 2**32 - 1].'
)
_ERR_NUM_ENVS = 'num_envs must be a positive int; got {num_envs!r}.'
_ERR_MASK = (
    "options['reset_mask'] must be {n} bools (a numpy bool array or "
    'a list of bools, one per environment); got {mask!r}.'
)
_ERR_OPTIONS = 'reset(options=...) takes a dict or None; got {options!r}.'
_ERR_FIRST_MASK = (
    "options['reset_mask'] of the first reset must be all "
    'True: the other environments have no episode yet; got '
    '{mask!r}.'
)


def _is_int(value) -> TypeGuard[int | np.integer]:
  return isinstance(value, (int, np.integer)) and not isinstance(
      value, (bool, np.bool_)
  )


def _termination_names(codes: np.ndarray) -> np.ndarray:
  names = np.full(len(codes), None, dtype=object)
  for i, code in enumerate(codes):
    if code != _NONE:
      names[i] = rewards.Termination(int(code)).name.lower()
  return names


class HexapodVectorEnv(gymnasium.vector.VectorEnv):
  """num_envs episodes of one task, stepped together."""

  metadata = {'render_modes': [], 'autoreset_mode': AutoresetMode.NEXT_STEP}

  def __init__(
      self,
      num_envs: int,
      task: str = 'rough_walk',
      num_threads: int = 1,
      autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
      normalized_actions: bool = False,
      action_time_constant: float = 0.0,
      render_mode: Optional[str] = None,
      **task_kwargs,
  ):
    """Builds the batch.

    Args:
      num_envs: sub-environments.
      task: the suite's task; `task_kwargs` are its keyword arguments, as for
        `gymnasium.make`.
      num_threads: MuJoCo's threads for the batch's physics (0: every CPU).
        The observation, reward and Python around them run on the calling
        thread, once a step for all rows: more rows amortise them.
      autoreset_mode: NEXT_STEP or SAME_STEP.
      normalized_actions, action_time_constant: `gym_envs.LearnerActions`.
      render_mode: only None.
    """
    if render_mode is not None:
      raise ValueError(
          'The vector environment does not render; render a '
          'gymnasium.make environment of the same seed.'
      )
    mode = AutoresetMode(autoreset_mode)
    if mode not in _MODES:
      raise ValueError(
          _ERR_MODE.format(valid=[m.value for m in _MODES], mode=mode.value)
      )
    if not _is_int(num_envs):
      raise TypeError(_ERR_NUM_ENVS.format(num_envs=num_envs))
    if num_envs < 1:
      raise ValueError(_ERR_NUM_ENVS.format(num_envs=num_envs))
    num_envs = int(num_envs)
    task_kwargs.pop('max_episode_steps', None)  # The task has its limit.
    self.num_envs = num_envs
    self.metadata = dict(self.metadata, autoreset_mode=mode)
    self._mode = mode
    self._engine = batched.BatchedWalk(task, task_kwargs, nthread=num_threads)
    self._keys = gym_envs.observation_keys(self._engine.observation_spec())
    observation_space = gym_envs.observation_space(
        self._engine.observation_spec()
    )
    self.single_observation_space = observation_space
    action_spec = self._engine.action_spec()
    self._actions = gym_envs.LearnerActions(
        action_spec,
        self._engine.standing_joint_angles,
        task_kwargs.get('action_space', 'cpg') == 'joints',
        normalized_actions,
        action_time_constant,
        self._engine.control_timestep,
        n=num_envs,
    )
    self.single_action_space = self._actions.space
    self.observation_space = vector_utils.batch_space(
        self.single_observation_space, num_envs
    )
    self.action_space = vector_utils.batch_space(
        self.single_action_space, num_envs
    )
    self.render_mode = None
    # One per sub-environment from the first reset on.
    self._random_states: Optional[list[np.random.RandomState]] = None
    self._observations = np.zeros(
        (num_envs, *observation_space.shape), np.float32
    )
    self._ended = np.zeros(num_envs, bool)  # Awaiting a NEXT_STEP reset.

  @property
  def engine(self) -> batched.BatchedWalk:
    """The batched engine underneath (its numpy API)."""
    return self._engine

  def reset(
      self,
      *,
      seed: Optional[int | Sequence[Optional[int]]] = None,
      options: Optional[dict[str, Any]] = None,
  ):
    """Starts every sub-environment, or those of `options['reset_mask']`
    (num_envs bools: a numpy bool array or a list of bools; all False
    changes nothing). The first reset starts them all, so its mask, if
    any, is all True.

    seed: s seeds sub-environment i with s + i; a list gives each its own
    (None: that one's own stream); None continues every sub-environment's
    own stream (fresh ones at the first reset), as `gymnasium.make`'s
    environments do.
    """
    mask = self._reset_mask(options)
    seeds = self._seeds(seed)
    if not mask.any():
      return self._observations.copy(), {}
    super().reset(seed=int(seed) if _is_int(seed) else None)
    ids = np.flatnonzero(mask)
    if self._random_states is None:
      self._random_states = [np.random.RandomState(s) for s in seeds]
      observation = self._engine.reset(self._random_states)
    else:
      for i in ids:
        if seeds[i] is not None:
          self._random_states[i] = np.random.RandomState(seeds[i])
      observation = self._engine.reset(
          [self._random_states[i] for i in ids], ids=None if mask.all() else ids
      )
    self._observations[ids] = gym_envs.flatten(observation, self._keys, 1)
    self._ended[ids] = False
    self._actions.reset(ids)
    return self._observations.copy(), {}

  def _reset_mask(self, options: Optional[dict[str, Any]]) -> np.ndarray:
    """(num_envs,) bool: the sub-environments `options` resets."""
    if options is not None and not isinstance(options, Mapping):
      raise TypeError(_ERR_OPTIONS.format(options=options))
    if options is None or 'reset_mask' not in options:
      return np.ones(self.num_envs, bool)
    given = options['reset_mask']
    if isinstance(given, np.ndarray):
      is_bools = given.dtype == np.bool_
    else:
      is_bools = isinstance(given, (list, tuple)) and all(
          isinstance(b, (bool, np.bool_)) for b in given
      )
    mask = np.asarray(given) if is_bools else None
    if mask is None or mask.shape != (self.num_envs,):
      raise ValueError(_ERR_MASK.format(n=self.num_envs, mask=given))
    if self._random_states is None and not mask.all():
      raise ValueError(_ERR_FIRST_MASK.format(mask=given))
    return mask

  def _seeds(self, seed) -> list[Optional[int]]:
    """num_envs seeds (None: the sub-environment's own stream) of
    `reset(seed=...)`, Python ints in RandomState's range."""
    n = self.num_envs
    if seed is None:
      return [None] * n
    if _is_int(seed):
      if not 0 <= seed <= _MAX_SEED + 1 - n:
        raise ValueError(
            _ERR_SEED_RANGE.format(seed=seed, top=_MAX_SEED + 1 - n)
        )
      return [int(seed) + i for i in range(n)]
    if not isinstance(seed, (list, tuple, np.ndarray)):
      raise TypeError(_ERR_SEEDS.format(n=n, seed=seed))
    if (isinstance(seed, np.ndarray) and seed.ndim != 1) or len(seed) != n:
      raise ValueError(_ERR_SEEDS.format(n=n, seed=seed))
    seeds = []
    for i, s in enumerate(seed):
      if s is not None and not _is_int(s):
        raise TypeError(_ERR_SEEDS.format(n=n, seed=seed))
      if s is not None and not 0 <= s <= _MAX_SEED:
        raise ValueError(_ERR_SEED_ENTRY.format(i=i, seed=s))
      seeds.append(None if s is None else int(s))
    return seeds

  def step(self, actions_: np.ndarray):
    if self._random_states is None:
      raise RuntimeError('Call reset() before step().')
    action_shape = self.action_space.shape
    assert action_shape is not None  # A batch of `gym_envs` Boxes.
    actions_ = actions.checked_action(actions_, action_shape)
    engine, n = self._engine, self.num_envs
    rewards_ = np.zeros(n)
    terminated = np.zeros(n, bool)
    truncated = np.zeros(n, bool)
    stepped = engine.running
    rows = batched.rows_index(stepped, n)  # A slice while every env runs.
    infos = {}
    if len(stepped):
      result = engine.step(self._actions(actions_[rows], rows))
      self._observations[rows] = gym_envs.flatten(
          result.observation, self._keys, 1
      )
      rewards_[rows] = result.reward
      ended = result.termination != _NONE
      if ended.any():
        failed = engine.failed[rows]
        terminated[rows] = ended & failed
        truncated[rows] = ended & ~failed
      infos = self._step_info(stepped, result, ended)
    just_ended = np.flatnonzero(terminated | truncated)
    if self._mode == AutoresetMode.NEXT_STEP:
      restart = np.flatnonzero(self._ended)
      self._ended[:] = False
      self._ended[just_ended] = True
    else:
      restart = just_ended
      if len(restart):
        infos['final_obs'] = np.full(n, None, dtype=object)
        for i in restart:
          infos['final_obs'][i] = self._observations[i].copy()
        infos['final_info'] = dict(infos)
        infos['final_info'].pop('final_obs')
        infos['_final_obs'] = infos['_final_info'] = np.isin(
            np.arange(n), restart
        )
    if len(restart):
      self._restart(restart)
    return (self._observations.copy(), rewards_, terminated, truncated, infos)

  def _step_info(self, stepped, result, ended) -> dict:
    n = self.num_envs
    terms = result.terms
    mask = np.ones(n, bool)
    if len(stepped) < n:
      mask[:] = False
      mask[stepped] = True
      terms = {}
      for name, values in result.terms.items():
        terms[name] = np.zeros(n)
        terms[name][stepped] = values
    termination = np.full(n, None, dtype=object)
    if ended.any():
      termination[stepped[ended]] = _termination_names(
          result.termination[ended]
      )
    distance = self._engine.forward_distances
    return {
        'reward_terms': terms,
        '_reward_terms': mask,
        'termination': termination,
        '_termination': mask,
        'forward_distance': distance,
        '_forward_distance': mask,
    }

  def _restart(self, ids: np.ndarray) -> None:
    """Resets sub-environments `ids` from their own random streams."""
    assert self._random_states is not None  # `step` checked.
    observation = self._engine.reset(
        [self._random_states[i] for i in ids], ids=ids
    )
    self._observations[ids] = gym_envs.flatten(observation, self._keys, 1)
    self._actions.reset(ids)

  def close_extras(self, **kwargs):
    self._engine.close()
