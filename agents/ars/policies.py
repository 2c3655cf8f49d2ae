"""Linear policies: what ARS trains, saves, ships and loads.

A policy maps the flattened observation o (the keys in `observation_keys`,
concatenated) to an action:

    a = action_offset + action_scale * clip(W (o - mean) / std, -1, 1)

so that zero weights give the pure CPG gait (RL-CPG) or the standing pose
(joint space), then low-passes it over the episode (`actions.ActionFilter`). Saved as `.npz` of plain arrays and strings, never pickles.
"""

import dataclasses
import json
import os
import zipfile
from typing import Mapping, Optional

import dm_env
import numpy as np

from hexapod_suite import actions
from hexapod_suite import atomic_files
from hexapod_suite import compiled
from hexapod_suite import suite
from hexapod_suite import tasks

# Trained policies that ship with the package, by name.
_SHIPPED_DIR = os.path.join(os.path.dirname(os.path.dirname(__file__)),
                            'trained')
SHIPPED = {'rl_cpg': 'rl_cpg.npz', 'rl': 'rl.npz',
           'rl_cpg_curriculum': 'rl_cpg_curriculum.npz',
           'rl_curriculum': 'rl_curriculum.npz',
           'rl_cpg_tetrapod': 'rl_cpg_tetrapod.npz',
           'rl_cpg_wave': 'rl_cpg_wave.npz'}
_FORMAT_VERSION = 1

_ERR_UNKNOWN = ('No policy {name!r}: neither a file nor one of the shipped '
                'policies {shipped}.')
_ERR_CORRUPT = 'Cannot read the policy file {path!r}: {error}'
_ERR_OBSERVATION = ('The policy expects observation keys {expected} of total '
                    'size {size}; the environment gives {got}.')


@dataclasses.dataclass
class LinearPolicy:
  """Weights, normaliser and everything needed to rebuild the environment.

  Attributes:
    weights: (action_size, observation_size).
    obs_mean, obs_std: (observation_size,) normaliser statistics.
    observation_keys: the observation entries, in concatenation order.
    action_offset, action_scale: (action_size,) the affine output map.
    task, action_space, gait: the environment the policy was trained on.
    task_kwargs: the task's other keyword arguments, (name, value) pairs
      (`terrain_walk`'s terrain family and difficulty).
    metadata: free-form facts (iterations, seed, returns), JSON-serialisable.
  """
  weights: np.ndarray
  obs_mean: np.ndarray
  obs_std: np.ndarray
  observation_keys: tuple[str, ...]
  action_offset: np.ndarray
  action_scale: np.ndarray
  task: str
  action_space: str
  gait: str
  metadata: Mapping[str, object] = dataclasses.field(default_factory=dict)
  task_kwargs: tuple[tuple[str, object], ...] = ()
  action_time_constant: float = actions.ACTION_TIME_CONSTANT
  control_timestep: float = tasks.CONTROL_TIMESTEP
  _filter: Optional[actions.ActionFilter] = dataclasses.field(
      default=None, repr=False, compare=False)

  @property
  def observation_size(self) -> int:
    return self.weights.shape[1]

  @property
  def action_size(self) -> int:
    return self.weights.shape[0]

  def act(self, observation: np.ndarray,
          weights: Optional[np.ndarray] = None) -> np.ndarray:
    """The action for a flat observation, with these or other weights.

    Batched alike: observations (..., o) and weights (..., a, o) give
    actions (..., a), each row the very numbers it would get alone
    (`linear_action`).
    """
    return linear_action(np.asarray(observation, float),
                         self.weights if weights is None else weights,
                         self.obs_mean, self.obs_std, self.action_offset,
                         self.action_scale)

  def flatten(self, observation: Mapping[str, np.ndarray],
              batch_dims: int = 0) -> np.ndarray:
    """The observation keys' values end to end, (..., o); the first
    `batch_dims` axes of every value are a batch of observations."""
    values = [np.asarray(observation[key]) for key in self.observation_keys]
    return np.concatenate([value.reshape(value.shape[:batch_dims] + (-1,))
                           for value in values], axis=-1)

  def action_filter(self, episodes: Optional[int] = None
                    ) -> actions.ActionFilter:
    """A fresh low-pass for one episode's actions (or for `episodes` at
    once, (episodes, a)), starting at zero weights'."""
    initial = (self.action_offset if episodes is None
               else np.tile(self.action_offset, (episodes, 1)))
    return actions.ActionFilter(self.action_time_constant,
                                self.control_timestep, initial)

  def __call__(self, time_step: dm_env.TimeStep) -> np.ndarray:
    """policy(time_step) -> action, as `dm_control.viewer.launch` expects."""
    if self._filter is None or time_step.first():
      self._filter = self.action_filter()
    return self._filter(self.act(self.flatten(time_step.observation)))

  def reset(self) -> None:
    """Starts the action low-pass afresh (also done on a FIRST time step)."""
    self._filter = None


  def make_environment(self, random=None, **task_kwargs) -> dm_env.Environment:
    """The environment this policy acts in, on terrain seed `random`."""
    env = suite.load(suite.DOMAIN, self.task, task_kwargs={
        'random': random, 'action_space': self.action_space,
        'gait': self.gait, **dict(self.task_kwargs), **task_kwargs})
    self.check_environment(env)
    return env

  def check_environment(self, env: dm_env.Environment) -> None:
    """ValueError unless `env`'s observation and action fit this policy."""
    spec = env.observation_spec()
    sizes = {key: int(np.prod(value.shape)) for key, value in spec.items()}
    if (not set(self.observation_keys) <= set(sizes)
        or sum(sizes[k] for k in self.observation_keys)
        != self.observation_size):
      raise ValueError(_ERR_OBSERVATION.format(
          expected=list(self.observation_keys), size=self.observation_size,
          got=sizes))
    if env.action_spec().shape != (self.action_size,):
      raise ValueError(f'The policy makes actions of size {self.action_size}; '
                       f'the environment takes {env.action_spec().shape}.')

  def save(self, path: str) -> None:
    """Writes the policy atomically (a crash leaves the old file or none)."""
    write_npz_atomically(
        path, format_version=_FORMAT_VERSION, weights=self.weights,
        obs_mean=self.obs_mean, obs_std=self.obs_std,
        observation_keys=np.array(self.observation_keys),
        action_offset=self.action_offset, action_scale=self.action_scale,
        task=self.task, action_space=self.action_space, gait=self.gait,
        task_kwargs=json.dumps(dict(self.task_kwargs)),
        metadata=json.dumps(dict(self.metadata)),
        action_time_constant=self.action_time_constant,
        control_timestep=self.control_timestep)


@compiled.formula
def linear_action(observation: np.ndarray, weights: np.ndarray,
                  mean: np.ndarray, std: np.ndarray, offset: np.ndarray,
                  scale: np.ndarray) -> np.ndarray:
  """a = offset + scale * clip(W (o - mean) / std, -1, 1), (..., a).

  Observations (..., o) and weights (..., a, o): W's products are summed
  observation by observation, in order, so that a row of a batch gets the very
  numbers it would get alone.
  """
  normalised = (observation - mean) / std
  product = np.zeros(weights.shape[:-1])
  for k in range(weights.shape[-1]):
    product = product + weights[..., k] * normalised[..., k:k + 1]
  return offset + scale * np.minimum(np.maximum(product, -1.0), 1.0)


# What np.load raises on a file that is not a complete .npz of plain arrays.
NPZ_READ_ERRORS = (OSError, KeyError, ValueError, EOFError, TypeError,
                   AttributeError, zipfile.BadZipFile)


def write_npz_atomically(path: str, **arrays) -> None:
  """np.savez to `path`, whole or not at all (`atomic_files.atomic_path`)."""
  with atomic_files.atomic_path(path) as temporary:
    with open(temporary, 'wb') as f:
      np.savez(f, **arrays)


def task_kwargs_tuple(task_kwargs: Mapping[str, object]
                      ) -> tuple[tuple[str, object], ...]:
  """Task keyword arguments as sorted (name, value) pairs: hashable, so
  they can key a worker's cached environments."""
  return tuple(sorted(dict(task_kwargs).items()))


def new_policy(env: dm_env.Environment, task: str, action_space: str,
               gait: str, task_kwargs: Mapping[str, object] = ()
               ) -> LinearPolicy:
  """Zero weights and an identity normaliser for `env`'s spaces."""
  spec = env.observation_spec()
  keys = tuple(sorted(spec))
  size = sum(int(np.prod(spec[key].shape)) for key in keys)
  action_size = env.action_spec().shape[0]
  if action_space == 'joints':
    offset = env.task.walker.standing_joint_angles
    scale = np.full(action_size, actions.JOINT_ACTION_SCALE)
  else:
    offset, scale = np.zeros(action_size), np.ones(action_size)
  return LinearPolicy(
      weights=np.zeros((action_size, size)), obs_mean=np.zeros(size),
      obs_std=np.ones(size), observation_keys=keys, action_offset=offset,
      action_scale=scale, task=task, action_space=action_space, gait=gait,
      task_kwargs=task_kwargs_tuple(task_kwargs))


def read(path: str) -> LinearPolicy:
  """Reads a policy file; ValueError if it is not one."""
  try:
    with np.load(path, allow_pickle=False) as data:
      if int(data['format_version']) != _FORMAT_VERSION:
        raise ValueError(f"format version {int(data['format_version'])}")
      policy = LinearPolicy(
          weights=data['weights'], obs_mean=data['obs_mean'],
          obs_std=data['obs_std'],
          observation_keys=tuple(str(k) for k in data['observation_keys']),
          action_offset=data['action_offset'],
          action_scale=data['action_scale'], task=str(data['task']),
          action_space=str(data['action_space']), gait=str(data['gait']),
          metadata=json.loads(str(data['metadata'])),
          task_kwargs=task_kwargs_tuple(json.loads(
              str(data['task_kwargs'])) if 'task_kwargs' in data else {}),
          action_time_constant=float(data['action_time_constant']),
          control_timestep=float(data['control_timestep']))
    valid = (
        policy.weights.ndim == 2
        and policy.obs_mean.shape == policy.obs_std.shape
        == (policy.weights.shape[1],)
        and policy.action_offset.shape == policy.action_scale.shape
        == (policy.weights.shape[0],))
    if not valid:
      raise ValueError('inconsistent array shapes')
    arrays = (policy.weights, policy.obs_mean, policy.obs_std,
              policy.action_offset, policy.action_scale)
    if not all(np.all(np.isfinite(a)) for a in arrays):
      raise ValueError('non-finite numbers')
    if not np.all(policy.obs_std > 0):
      raise ValueError('a non-positive normaliser std')
  except NPZ_READ_ERRORS as error:
    raise ValueError(_ERR_CORRUPT.format(path=path, error=error)) from error
  return policy


def load(path_or_name: str) -> LinearPolicy:
  """A policy from a file, or a shipped one: 'rl_cpg' or 'rl'."""
  if path_or_name in SHIPPED:
    return read(os.path.join(_SHIPPED_DIR, SHIPPED[path_or_name]))
  if os.path.exists(path_or_name):
    return read(path_or_name)
  raise ValueError(_ERR_UNKNOWN.format(name=path_or_name,
                                       shipped=sorted(SHIPPED)))
