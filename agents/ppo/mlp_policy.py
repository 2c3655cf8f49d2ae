"""A PPO actor as a numpy policy: what the suite's drivers walk.

Stable-Baselines3's deterministic action is its actor network's mean on the
normalised observation, clipped to the action space. `MLPPolicy` is that
function in numpy,

    a = action_offset + action_scale * clip(mlp(clip((o - mean) / std,
                                                     -c, c)), -1, 1)

with `VecNormalize`'s statistics (std = sqrt(var + eps)) and the network's
tanh layers, then the same low-pass as every learner's action. It is a
`LinearPolicy` in all but `act`, so the evaluation, the batched lanes and
the viewer walk it as they walk ARS's policies, in worker processes without
PyTorch; it is saved as an .npz of plain arrays, never a pickle.
"""

import dataclasses
import json
from typing import Optional, Sequence

import numpy as np

from agents.ars import policies
from hexapod_suite import suite
from hexapod_suite import tasks

_FORMAT = 'mlp-1'


@dataclasses.dataclass
class MLPPolicy(policies.LinearPolicy):
  """A tanh network's policy; `weights` is empty (there is no matrix W).

  Attributes (beyond `LinearPolicy`'s):
    layers: (weight (out, in), bias (out,)) of each layer, the last linear.
    clip_observation: c, the normalised observation's bound.
  """

  layers: tuple[tuple[np.ndarray, np.ndarray], ...] = ()
  clip_observation: float = 10.0

  @property
  def observation_size(self) -> int:
    return self.obs_mean.size

  @property
  def action_size(self) -> int:
    return self.action_offset.size

  def act(
      self, observation: np.ndarray, weights: Optional[np.ndarray] = None
  ) -> np.ndarray:
    """The action of flat observations (..., o); `weights` is ignored (the
    drivers pass every policy its weights)."""
    del weights
    hidden = np.clip(
        (np.asarray(observation, float) - self.obs_mean) / self.obs_std,
        -self.clip_observation,
        self.clip_observation,
    )
    for weight, bias in self.layers[:-1]:
      hidden = np.tanh(hidden @ weight.T + bias)
    weight, bias = self.layers[-1]
    mean = hidden @ weight.T + bias
    return self.action_offset + self.action_scale * np.clip(mean, -1.0, 1.0)

  def save(self, path: str) -> None:
    """Writes the policy atomically (a crash leaves the old file or none)."""
    arrays = {}
    for i, (weight, bias) in enumerate(self.layers):
      arrays[f'layer_{i}_weight'], arrays[f'layer_{i}_bias'] = weight, bias
    policies.write_npz_atomically(
        path,
        format=_FORMAT,
        num_layers=len(self.layers),
        obs_mean=self.obs_mean,
        obs_std=self.obs_std,
        clip_observation=self.clip_observation,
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
        **arrays,
    )


def make(
    layers: Sequence[tuple[np.ndarray, np.ndarray]],
    obs_mean: np.ndarray,
    obs_std: np.ndarray,
    clip_observation: float,
    template: policies.LinearPolicy,
    metadata=None,
) -> MLPPolicy:
  """An MLP policy for `template`'s environment, keys and action map (a
  `policies.new_policy` of the learner's task)."""
  size = template.observation_size
  return MLPPolicy(
      weights=np.zeros((template.action_size, 0)),
      obs_mean=np.asarray(obs_mean, float).reshape(size),
      obs_std=np.asarray(obs_std, float).reshape(size),
      observation_keys=template.observation_keys,
      action_offset=template.action_offset,
      action_scale=template.action_scale,
      task=template.task,
      action_space=template.action_space,
      gait=template.gait,
      task_kwargs=template.task_kwargs,
      metadata=dict(metadata or {}),
      layers=tuple(
          (np.asarray(w, float), np.asarray(b, float)) for w, b in layers
      ),
      clip_observation=float(clip_observation),
  )


def read(path: str) -> MLPPolicy:
  """Reads an MLP policy file; ValueError naming the file and the field
  unless every field is what the policy needs."""
  try:
    with policies.open_npz(path) as fields:
      if fields.text('format') != _FORMAT:
        raise policies.FieldError('format', f'not {_FORMAT!r}')
      count = fields.integer('num_layers', low=1)
      size = fields.reals('obs_mean', (None,)).size
      layers, width = [], size
      for i in range(count):
        weight = fields.reals(f'layer_{i}_weight', (None, width))
        layers.append(
            (weight, fields.reals(f'layer_{i}_bias', (weight.shape[0],)))
        )
        width = weight.shape[0]
      control_timestep = fields.real('control_timestep')
      if control_timestep != tasks.CONTROL_TIMESTEP:
        raise policies.FieldError('control_timestep', f'{control_timestep}')
      policy = MLPPolicy(
          weights=np.zeros((width, 0)),
          obs_mean=fields.reals('obs_mean', (size,)),
          obs_std=fields.reals('obs_std', (size,), above=0),
          observation_keys=fields.texts('observation_keys'),
          action_offset=fields.reals('action_offset', (width,)),
          action_scale=fields.reals('action_scale', (width,), above=0),
          task=fields.text('task', [name for _, name in suite.ALL_TASKS]),
          action_space=fields.text('action_space', suite.ACTION_SPACES),
          gait=fields.text('gait'),
          metadata=fields.json('metadata', dict),
          task_kwargs=policies.task_kwargs_tuple(
              fields.json('task_kwargs', dict)
          ),
          action_time_constant=fields.real('action_time_constant', at_least=0),
          control_timestep=control_timestep,
          layers=tuple(layers),
          clip_observation=fields.real('clip_observation', above=0),
      )
  except policies.NPZ_READ_ERRORS as error:
    raise ValueError(
        f'Cannot read the MLP policy file {path!r}: ' f'{error}'
    ) from error
  return policy
