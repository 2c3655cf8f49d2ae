"""Linear policies: what ARS trains, saves, ships and loads.

A policy maps the flattened observation o (the keys in `observation_keys`,
concatenated) to an action:

    a = action_offset + action_scale * clip(W (o - mean) / std, -1, 1)

so that zero weights give the pure CPG gait (RL-CPG) or the standing pose
(joint space), then low-passes it over the episode (`actions.ActionFilter`).
A policy switched on damage (`switched_on_damage`) has a second W, mean and
std, which act from the step the damage reflex has found a leg on.
Saved as `.npz` of plain arrays and strings, never pickles; read back field
by field (`NpzFields`), each checked before use, since a wrong number in a
policy file acts without an error (a zero control step freezes the filter
at the pure CPG).
"""

import contextlib
import dataclasses
import json
import math
import os
from typing import Iterator, Mapping, Optional, Sequence
import zipfile

import dm_env
import numpy as np

from hexapod_suite import actions
from hexapod_suite import atomic_files
from hexapod_suite import compiled
from hexapod_suite import cpg
from hexapod_suite import suite
from hexapod_suite import tasks
from hexapod_suite import wrappers

# The trained policies that ship with the package: every .npz of
# agents/trained, named by its stem, so that shipping a policy is adding its
# file (which says its task, action space and gait). rl_cpg is the default
# command's seed 0; rl_cpg_v1 the first default's (all 8 directions in every
# update), Table 2's first policy.
_SHIPPED_DIR = os.path.join(
    os.path.dirname(os.path.dirname(__file__)), 'trained'
)
SHIPPED = {
    name: os.path.join(_SHIPPED_DIR, name + extension)
    for name, extension in sorted(
        map(os.path.splitext, os.listdir(_SHIPPED_DIR))
    )
    if extension == '.npz'
}
_FORMAT_VERSION = 1
# The task keywords that belong to a policy's controller, not to its ground:
# it keeps them wherever it is walked (`own_task_kwargs`).
OWN_TASK_KWARGS = ('damage_reflex', 'reflex_observation')

_ERR_UNKNOWN = (
    'No policy {name!r}: neither a file nor one of the shipped '
    'policies {shipped}.'
)
_ERR_CORRUPT = 'Cannot read the policy file {path!r}: {error}'
_ERR_CONTROL_TIMESTEP = (
    '{value!r} s, but every task of the suite steps at ' '{expected!r} s'
)
_ERR_OBSERVATION = (
    'The policy expects observation keys {expected} of total '
    'size {size}; the environment gives {got}.'
)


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
    damaged_weights, damaged_obs_mean, damaged_obs_std: None, or the W and
      normaliser that act once the reflex has found a leg (the last key is
      then `wrappers.LEGS_FOUND_OBSERVATION`; `switched_on_damage`).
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
      default=None, repr=False, compare=False
  )
  damaged_weights: Optional[np.ndarray] = None
  damaged_obs_mean: Optional[np.ndarray] = None
  damaged_obs_std: Optional[np.ndarray] = None

  @property
  def observation_size(self) -> int:
    return self.weights.shape[1]

  @property
  def action_size(self) -> int:
    return self.weights.shape[0]

  def act(
      self, observation: np.ndarray, weights: Optional[np.ndarray] = None
  ) -> np.ndarray:
    """The action for a flat observation, with these or other weights.

    Batched alike: observations (..., o) and weights (..., a, o) give
    actions (..., a), each row the very numbers it would get alone
    (`linear_action`). Switched on damage, `weights` are those before the
    reflex finds a leg, and rows where it has get the damaged branch's.
    """
    observation = np.asarray(observation, float)
    weights = self.weights if weights is None else np.asarray(weights)
    action = linear_action(
        observation,
        weights,
        self.obs_mean,
        self.obs_std,
        self.action_offset,
        self.action_scale,
    )
    if self.damaged_weights is None:
      return action
    found = observation[..., -cpg.NUM_LEGS :].any(axis=-1, keepdims=True)
    if not found.any():
      return action
    return np.where(
        found,
        linear_action(
            observation,
            # As many rows as `weights`: one compiled signature serves.
            np.ascontiguousarray(
                np.broadcast_to(self.damaged_weights, weights.shape)
            ),
            self.damaged_obs_mean,
            self.damaged_obs_std,
            self.action_offset,
            self.action_scale,
        ),
        action,
    )

  def flatten(
      self, observation: Mapping[str, np.ndarray], batch_dims: int = 0
  ) -> np.ndarray:
    """The observation keys' values end to end, (..., o); the first
    `batch_dims` axes of every value are a batch of observations."""
    values = [np.asarray(observation[key]) for key in self.observation_keys]
    return np.concatenate(
        [value.reshape(value.shape[:batch_dims] + (-1,)) for value in values],
        axis=-1,
    )

  def action_filter(
      self, episodes: Optional[int] = None
  ) -> actions.ActionFilter:
    """A fresh low-pass for one episode's actions (or for `episodes` at
    once, (episodes, a)), starting at zero weights'."""
    initial = (
        self.action_offset
        if episodes is None
        else np.tile(self.action_offset, (episodes, 1))
    )
    return actions.ActionFilter(
        self.action_time_constant, self.control_timestep, initial
    )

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
    env = suite.load(
        suite.DOMAIN,
        self.task,
        task_kwargs={
            'random': random,
            'action_space': self.action_space,
            'gait': self.gait,
            **dict(self.task_kwargs),
            **task_kwargs,
        },
    )
    self.check_environment(env)
    return env

  def check_environment(self, env: dm_env.Environment) -> None:
    """ValueError unless `env`'s observation and action fit this policy."""
    spec = env.observation_spec()
    sizes = {key: int(np.prod(value.shape)) for key, value in spec.items()}
    if (
        not set(self.observation_keys) <= set(sizes)
        or sum(sizes[k] for k in self.observation_keys) != self.observation_size
    ):
      raise ValueError(
          _ERR_OBSERVATION.format(
              expected=list(self.observation_keys),
              size=self.observation_size,
              got=sizes,
          )
      )
    if env.action_spec().shape != (self.action_size,):
      raise ValueError(
          f'The policy makes actions of size {self.action_size}; '
          f'the environment takes {env.action_spec().shape}.'
      )

  def save(self, path: str) -> None:
    """Writes the policy atomically (a crash leaves the old file or none)."""
    write_npz_atomically(
        path,
        format_version=_FORMAT_VERSION,
        weights=self.weights,
        obs_mean=self.obs_mean,
        obs_std=self.obs_std,
        observation_keys=np.array(self.observation_keys),
        action_offset=self.action_offset,
        action_scale=self.action_scale,
        task=self.task,
        action_space=self.action_space,
        gait=self.gait,
        task_kwargs=json.dumps(dict(self.task_kwargs)),
        metadata=json.dumps(dict(self.metadata)),
        action_time_constant=self.action_time_constant,
        control_timestep=self.control_timestep,
        **(
            {}
            if self.damaged_weights is None
            else {
                'damaged_weights': self.damaged_weights,
                'damaged_obs_mean': self.damaged_obs_mean,
                'damaged_obs_std': self.damaged_obs_std,
            }
        ),
    )


def switched_on_damage(
    intact: LinearPolicy, damaged: LinearPolicy
) -> LinearPolicy:
  """`intact` until the damage reflex finds a leg, `damaged` from then on.

  Until a leg is found the actions are `intact`'s, bit for bit: both
  branches observe the legs found too, through weights of zero. Both must
  act on the same observation keys and action map; the policy walks with
  `damaged`'s environment keywords, and the reflex observation for its
  switch.
  """
  for field in (
      'observation_keys',
      'action_offset',
      'action_scale',
      'task',
      'action_space',
      'gait',
      'action_time_constant',
      'control_timestep',
  ):
    if not np.array_equal(getattr(intact, field), getattr(damaged, field)):
      raise ValueError(
          f'The two policies differ in {field}: {getattr(intact, field)!r} '
          f'and {getattr(damaged, field)!r}.'
      )
  own = dict(damaged.task_kwargs)
  if not own.get('damage_reflex') or own.get('reflex_observation'):
    raise ValueError(
        'The damaged branch must walk with damage_reflex and without '
        'reflex_observation, which the switch adds.'
    )
  switch = np.zeros((intact.action_size, cpg.NUM_LEGS))

  def padded(weights):
    return np.concatenate([weights, switch], axis=-1)

  def mean(policy):
    return np.concatenate([policy.obs_mean, np.zeros(cpg.NUM_LEGS)])

  def std(policy):
    return np.concatenate([policy.obs_std, np.ones(cpg.NUM_LEGS)])

  return dataclasses.replace(
      intact,
      weights=padded(intact.weights),
      obs_mean=mean(intact),
      obs_std=std(intact),
      observation_keys=intact.observation_keys
      + (wrappers.LEGS_FOUND_OBSERVATION,),
      task_kwargs=task_kwargs_tuple(dict(own, reflex_observation=True)),
      metadata={'intact': intact.metadata, 'damaged': damaged.metadata},
      damaged_weights=padded(damaged.weights),
      damaged_obs_mean=mean(damaged),
      damaged_obs_std=std(damaged),
      _filter=None,
  )


@compiled.formula
def linear_action(
    observation: np.ndarray,
    weights: np.ndarray,
    mean: np.ndarray,
    std: np.ndarray,
    offset: np.ndarray,
    scale: np.ndarray,
) -> np.ndarray:
  """a = offset + scale * clip(W (o - mean) / std, -1, 1), (..., a).

  Observations (..., o) and weights (..., a, o): W's products are summed
  observation by observation, in order, so that a row of a batch gets the very
  numbers it would get alone.
  """
  normalised = (observation - mean) / std
  product = np.zeros(weights.shape[:-1])
  for k in range(weights.shape[-1]):
    product = product + weights[..., k] * normalised[..., k : k + 1]
  return offset + scale * np.minimum(np.maximum(product, -1.0), 1.0)


# What np.load raises on a file that is not a complete .npz of plain arrays
# (MemoryError: a header declaring more than this machine holds).
NPZ_READ_ERRORS = (
    OSError,
    KeyError,
    ValueError,
    EOFError,
    TypeError,
    AttributeError,
    zipfile.BadZipFile,
    MemoryError,
)
# Bytes one field of a policy or checkpoint may hold: far above what the
# suite writes (a checkpoint's history grows ~2.5 kB an iteration), far
# below what a forged header could make a reader allocate.
_MAX_FIELD_BYTES = 1 << 30

_ERR_FIELD = 'field {field!r}: {problem}'
_ERR_VERSION = '{version}, but this package reads version {expected}'
_ERR_NOT_NPZ = 'not an .npz archive of named arrays'


class FieldError(ValueError):
  """A field of an .npz file is missing or not what it must be."""

  def __init__(self, field: str, problem: str):
    super().__init__(_ERR_FIELD.format(field=field, problem=problem))


class NpzFields:
  """The fields of an open .npz file, each read only once its header (dtype,
  shape, size) checks out, so that a forged header allocates nothing; every
  failure is a FieldError naming the field."""

  def __init__(self, data: np.lib.npyio.NpzFile):
    self._data = data

  def __contains__(self, field: str) -> bool:
    return field in self._data.files

  def _header(self, field: str) -> tuple[tuple[int, ...], np.dtype]:
    if field not in self:
      raise FieldError(field, 'missing')
    archive = self._data.zip
    member = f'{field}.npy' if f'{field}.npy' in archive.namelist() else field
    try:
      with archive.open(member) as f:
        version = np.lib.format.read_magic(f)
        if version == (1, 0):
          shape, _, dtype = np.lib.format.read_array_header_1_0(f)
        elif version == (2, 0):
          shape, _, dtype = np.lib.format.read_array_header_2_0(f)
        else:
          raise ValueError(f'.npy format version {version}')
    except ValueError as error:
      raise FieldError(field, f'not an array ({error})') from error
    size = math.prod(shape) * dtype.itemsize
    if size > min(archive.getinfo(member).file_size, _MAX_FIELD_BYTES):
      raise FieldError(
          field,
          f'its header declares {shape} of {dtype} '
          f'({size} bytes), more than the file holds',
      )
    return shape, dtype

  def _array(
      self, field: str, kinds: str, what: str, shape: Sequence[Optional[int]]
  ) -> np.ndarray:
    """The field's array, of a dtype of `kinds` and `shape` (None: any
    non-zero length), checked before it is read."""
    found, dtype = self._header(field)
    if dtype.kind not in kinds or (dtype.kind == 'f' and dtype.itemsize > 8):
      raise FieldError(field, f'dtype {dtype}, not {what}')
    if len(found) != len(shape) or any(
        n != (m if m is not None else max(n, 1)) for n, m in zip(found, shape)
    ):
      expected = ', '.join('n' if m is None else str(m) for m in shape)
      raise FieldError(
          field,
          f'shape {found}, expected '
          f"({expected}{',' if len(shape) == 1 else ''})",
      )
    return self._data[field]

  def reals(
      self,
      field: str,
      shape: Sequence[Optional[int]],
      above: Optional[float] = None,
      at_least: Optional[float] = None,
  ) -> np.ndarray:
    """Finite real numbers of `shape`, as float64 (the file's own array
    where it is float64), each > `above` and >= `at_least` if given."""
    values = np.asarray(
        self._array(field, 'f', 'real floating point', shape), dtype=np.float64
    )
    if not np.all(np.isfinite(values)):
      raise FieldError(field, 'non-finite numbers')
    if above is not None and not np.all(values > above):
      raise FieldError(
          field,
          'non-positive numbers'
          if above == 0
          else f'numbers not above {above}',
      )
    if at_least is not None and not np.all(values >= at_least):
      raise FieldError(
          field,
          'negative numbers' if at_least == 0 else f'numbers below {at_least}',
      )
    return values

  def real(
      self,
      field: str,
      above: Optional[float] = None,
      at_least: Optional[float] = None,
  ) -> float:
    """A finite real number (a 0-d array)."""
    return float(self.reals(field, (), above, at_least))

  def integers(
      self,
      field: str,
      shape: Sequence[Optional[int]],
      low: Optional[int] = None,
      high: Optional[int] = None,
  ) -> np.ndarray:
    """Integers of `shape` in [low, high] (where given), as int64."""
    values = self._array(field, 'iu', 'integer', shape)
    if low is not None and not np.all(values >= low):
      raise FieldError(field, f'numbers below {low}')
    high = np.iinfo(np.int64).max if high is None else high
    if not np.all(values <= high):
      raise FieldError(field, f'numbers above {high}')
    return values.astype(np.int64)

  def integer(
      self, field: str, low: Optional[int] = None, high: Optional[int] = None
  ) -> int:
    """An integer (a 0-d array)."""
    return int(self.integers(field, (), low, high))

  def texts(self, field: str) -> tuple[str, ...]:
    """Distinct non-empty strings (a 1-D array of them)."""
    values = tuple(str(v) for v in self._array(field, 'U', 'strings', (None,)))
    if not all(values) or len(set(values)) != len(values):
      raise FieldError(field, f'empty or repeated names in {list(values)}')
    return values

  def text(self, field: str, valid: Optional[Sequence[str]] = None) -> str:
    """A string (a 0-d array), one of `valid` where given."""
    value = str(self._array(field, 'U', 'a string', ()))
    if valid is not None and value not in valid:
      raise FieldError(field, f'{value!r}, not one of {list(valid)}')
    return value

  def json(self, field: str, kind: type) -> object:
    """A JSON text holding a `kind` (dict or list)."""
    try:
      value = json.loads(self.text(field))
    except (ValueError, RecursionError) as error:
      if isinstance(error, FieldError):
        raise
      raise FieldError(field, f'not JSON ({error})') from error
    if not isinstance(value, kind):
      raise FieldError(
          field, f'a JSON {type(value).__name__}, not a ' f'{kind.__name__}'
      )
    return value


@contextlib.contextmanager
def open_npz(path: str) -> Iterator[NpzFields]:
  """The fields of the .npz at `path`; raises `NPZ_READ_ERRORS` where it
  is not one (FieldError, a ValueError, where a field is bad)."""
  data = np.load(path, allow_pickle=False)
  if not isinstance(data, np.lib.npyio.NpzFile):
    raise ValueError(_ERR_NOT_NPZ)
  with data:
    yield NpzFields(data)


def write_npz_atomically(path: str, **arrays) -> None:
  """np.savez to `path`, whole or not at all (`atomic_files.atomic_path`)."""
  with atomic_files.atomic_path(path) as temporary:
    with open(temporary, 'wb') as f:
      np.savez(f, **arrays)


def own_task_kwargs(policy: 'LinearPolicy') -> dict[str, object]:
  """The policy's task keywords of `OWN_TASK_KWARGS`: a policy trained with
  the damage reflex walks with it on any ground."""
  return {
      name: value
      for name, value in policy.task_kwargs
      if name in OWN_TASK_KWARGS
  }


def task_kwargs_tuple(
    task_kwargs: Mapping[str, object],
) -> tuple[tuple[str, object], ...]:
  """Task keyword arguments as sorted (name, value) pairs: hashable, so
  they can key a worker's cached environments."""
  return tuple(sorted(dict(task_kwargs).items()))


def new_policy(
    env: dm_env.Environment,
    task: str,
    action_space: str,
    gait: str,
    task_kwargs: Mapping[str, object] = (),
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
      weights=np.zeros((action_size, size)),
      obs_mean=np.zeros(size),
      obs_std=np.ones(size),
      observation_keys=keys,
      action_offset=offset,
      action_scale=scale,
      task=task,
      action_space=action_space,
      gait=gait,
      task_kwargs=task_kwargs_tuple(task_kwargs),
  )


def zero_policy(
    task: str,
    action_space: str,
    gait: str,
    task_kwargs: Mapping[str, object] = (),
) -> LinearPolicy:
  """`new_policy` for the environment these arguments make, which it builds
  and closes: where a learner starts."""
  env = suite.load(
      suite.DOMAIN,
      task,
      task_kwargs={
          'action_space': action_space,
          'gait': gait,
          **dict(task_kwargs),
      },
  )
  policy = new_policy(env, task, action_space, gait, task_kwargs)
  env.close()
  return policy


def read(path: str) -> LinearPolicy:
  """Reads a policy file; ValueError naming the file and the field unless
  every field is what a policy needs (dtype, shape, range, finite)."""
  try:
    with open_npz(path) as fields:
      version = fields.integer('format_version')
      if version != _FORMAT_VERSION:
        raise FieldError(
            'format_version',
            _ERR_VERSION.format(version=version, expected=_FORMAT_VERSION),
        )
      weights = fields.reals('weights', (None, None))
      action_size, size = weights.shape
      keys = fields.texts('observation_keys')
      if len(keys) > size:
        raise FieldError(
            'observation_keys',
            f'{len(keys)} keys for an ' f'observation of size {size}',
        )
      gait = fields.text('gait')
      try:
        cpg.gait(gait)
      except ValueError as error:
        raise FieldError('gait', str(error)) from None
      control_timestep = fields.real('control_timestep')
      # The action filter's blend is control_timestep / time constant: any
      # other step than the environment's filters every action wrongly.
      if control_timestep != tasks.CONTROL_TIMESTEP:
        raise FieldError(
            'control_timestep',
            _ERR_CONTROL_TIMESTEP.format(
                value=control_timestep, expected=tasks.CONTROL_TIMESTEP
            ),
        )
      policy = LinearPolicy(
          weights=weights,
          obs_mean=fields.reals('obs_mean', (size,)),
          obs_std=fields.reals('obs_std', (size,), above=0),
          observation_keys=keys,
          action_offset=fields.reals('action_offset', (action_size,)),
          action_scale=fields.reals('action_scale', (action_size,), above=0),
          task=fields.text('task', [name for _, name in suite.ALL_TASKS]),
          action_space=fields.text('action_space', suite.ACTION_SPACES),
          gait=gait,
          metadata=fields.json('metadata', dict),
          task_kwargs=task_kwargs_tuple(
              fields.json('task_kwargs', dict)
              if 'task_kwargs' in fields
              else {}
          ),
          # 0 is no low-pass (`actions.ActionFilter`).
          action_time_constant=fields.real('action_time_constant', at_least=0),
          control_timestep=control_timestep,
      )
      if 'damaged_weights' in fields:
        if keys[-1] != wrappers.LEGS_FOUND_OBSERVATION:
          raise FieldError(
              'observation_keys',
              'a policy switched on damage observes '
              f'{wrappers.LEGS_FOUND_OBSERVATION!r} last',
          )
        policy = dataclasses.replace(
            policy,
            damaged_weights=fields.reals('damaged_weights', weights.shape),
            damaged_obs_mean=fields.reals('damaged_obs_mean', (size,)),
            damaged_obs_std=fields.reals('damaged_obs_std', (size,), above=0),
        )
  except NPZ_READ_ERRORS as error:
    raise ValueError(_ERR_CORRUPT.format(path=path, error=error)) from error
  return policy


def load(path_or_name: str) -> LinearPolicy:
  """A policy from a file, or a shipped one by name ('rl_cpg', 'rl', ...)."""
  if path_or_name in SHIPPED:
    return read(SHIPPED[path_or_name])
  if os.path.exists(path_or_name):
    return read(path_or_name)
  raise ValueError(
      _ERR_UNKNOWN.format(name=path_or_name, shipped=sorted(SHIPPED))
  )
