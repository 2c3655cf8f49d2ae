"""PPO (Stable-Baselines3) trained in resumable chunks, validated as ARS is.

A run is `validation.every` PPO iterations at a time. Each chunk starts its
16 environments afresh on terrains of its own seeds, so a chunk's result
depends on the state it starts from and nothing else. After every chunk the
run directory gets, atomically, that state (SB3's model with its optimiser,
`VecNormalize`'s statistics, and the random states SB3 draws from: PyTorch's
and numpy's global generators, Python's `random`), and the chunk's
validation row. A run stopped anywhere and resumed goes on from the last
chunk and ends with the very weights of one that never stopped.

The policy files are `mlp_policy.MLPPolicy`s: `policy.npz` the validated
iterate that walked farthest (or the last, without selection) and
`final_policy.npz` the last. Needs the [examples] extra.
"""

import json
import os
import random
import shutil
import sys
import time
from typing import Callable, Optional

# PyTorch imports Triton on its optimiser's first step; Triton's LLVM
# crashes the process (a segmentation fault) where Mesa's, which MuJoCo's
# EGL and OSMesa renderers load, is there already. Imported first, both work.
if (
    'torch._dynamo' not in sys.modules
    and 'dm_control._render' in sys.modules
    and os.environ.get('MUJOCO_GL') in ('egl', 'osmesa')
):
  raise ImportError(
      'agents.ppo.training must be imported before dm_control, or with '
      'MUJOCO_GL=disabled: with EGL or OSMesa loaded, PyTorch crashes.'
  )
import numpy as np
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import VecNormalize
import torch
import torch._dynamo

from agents.ars import policies
from agents.ars import validation
from agents.measuring import evaluation
from agents.ppo import config as ppo_config
from agents.ppo import mlp_policy
from agents.ppo import vec_env
from hexapod_suite import actions
from hexapod_suite import atomic_files

CONFIG = 'config.json'
PROGRESS = 'progress.json'
POLICY, FINAL_POLICY = 'policy.npz', 'final_policy.npz'
CHECKPOINT = PROGRESS  # Its presence means there is a run to resume.
load_policy = mlp_policy.read  # What reads POLICY and FINAL_POLICY.
_BEST = 'best_policy.npz'
_MODEL, _NORMALIZER, _RANDOM = 'model.zip', 'normalizer.npz', 'random.npz'
_CLIP_OBSERVATION = 10.0


def _training_env(config: ppo_config.PPOConfig) -> vec_env.SB3VecEnv:
  return vec_env.SB3VecEnv(
      vec_env.make_vector_env(
          config.num_envs,
          'SameStep',
          config.task,
          action_space=config.action_space,
          gait=config.gait,
          normalized_actions=config.normalized_actions,
          action_time_constant=actions.ACTION_TIME_CONSTANT,
          time_limit=config.time_limit,
          **config.task_kwargs,
      )
  )


def _new_model(config: ppo_config.PPOConfig, venv) -> PPO:
  return PPO(
      'MlpPolicy',
      venv,
      learning_rate=config.learning_rate,
      n_steps=config.n_steps,
      batch_size=config.batch_size,
      n_epochs=config.n_epochs,
      gamma=config.gamma,
      gae_lambda=config.gae_lambda,
      clip_range=config.clip_range,
      ent_coef=0.0,
      vf_coef=0.5,
      max_grad_norm=0.5,
      policy_kwargs=dict(
          net_arch=dict(pi=list(config.hidden), vf=list(config.hidden)),
          log_std_init=config.log_std_init,
      ),
      seed=config.seed,
      device='cpu',
      verbose=0,
  )


def template(config: ppo_config.PPOConfig) -> policies.LinearPolicy:
  """Zero weights of the learner's environment: its observation keys and
  its action map (`mlp_policy.make`)."""
  return policies.zero_policy(
      config.task, config.action_space, config.gait, config.task_kwargs
  )


def policy_of(
    model: PPO,
    normalizer: VecNormalize,
    like: policies.LinearPolicy,
    metadata=None,
) -> mlp_policy.MLPPolicy:
  """The model's deterministic actor, as a numpy policy."""
  linear = [
      m
      for m in (*model.policy.mlp_extractor.policy_net, model.policy.action_net)
      if isinstance(m, torch.nn.Linear)
  ]
  layers = [
      (
          m.weight.detach().numpy().astype(float),
          m.bias.detach().numpy().astype(float),
      )
      for m in linear
  ]
  statistics = normalizer.obs_rms
  return mlp_policy.make(
      layers,
      statistics.mean,
      np.sqrt(statistics.var + normalizer.epsilon),
      normalizer.clip_obs,
      like,
      metadata,
  )


def _chunk_seed(config: ppo_config.PPOConfig, chunk: int) -> int:
  """The first terrain seed of a chunk's environments (env i: + i), drawn
  inside the training range for any run seed, never among the validation
  or evaluation terrains."""
  low = ppo_config.TRAINING_SEED_BASE
  high = 2 * ppo_config.TRAINING_SEED_BASE - config.num_envs
  return int(np.random.default_rng([config.seed, chunk]).integers(low, high))


def _save_state(directory: str, model: PPO, normalizer: VecNormalize) -> None:
  os.makedirs(directory)
  model.save(os.path.join(directory, _MODEL))
  arrays = {}
  for name in ('obs_rms', 'ret_rms'):
    statistics = getattr(normalizer, name)
    arrays.update(
        {
            f'{name}_mean': statistics.mean,
            f'{name}_var': statistics.var,
            f'{name}_count': statistics.count,
        }
    )
  np.savez(os.path.join(directory, _NORMALIZER), **arrays)
  kind, keys, position, has_gauss, gauss = np.random.get_state()
  python = random.getstate()
  np.savez(
      os.path.join(directory, _RANDOM),
      torch=torch.get_rng_state().numpy(),
      numpy_kind=kind,
      numpy_keys=keys,
      numpy_position=position,
      numpy_has_gauss=has_gauss,
      numpy_gauss=gauss,
      python_version=python[0],
      python_state=np.array(python[1]),
      python_gauss=json.dumps(python[2]),
  )


def _load_state(
    directory: str, venv, config: ppo_config.PPOConfig
) -> tuple[PPO, VecNormalize]:
  # SB3's model file is unpickled, which runs code: only this user's files.
  for path in (directory, os.path.join(directory, _MODEL)):
    atomic_files.check_private(path)
  normalizer = VecNormalize(
      venv, gamma=config.gamma, clip_obs=_CLIP_OBSERVATION
  )
  with np.load(os.path.join(directory, _NORMALIZER)) as arrays:
    for name in ('obs_rms', 'ret_rms'):
      statistics = getattr(normalizer, name)
      statistics.mean = arrays[f'{name}_mean']
      statistics.var = arrays[f'{name}_var']
      statistics.count = float(arrays[f'{name}_count'])
  # PPO.load seeds every generator again: the saved states go after it.
  model = PPO.load(
      os.path.join(directory, _MODEL), env=normalizer, device='cpu'
  )
  with np.load(os.path.join(directory, _RANDOM)) as arrays:
    torch.set_rng_state(torch.from_numpy(arrays['torch']))
    np.random.set_state(
        (
            str(arrays['numpy_kind']),
            arrays['numpy_keys'],
            int(arrays['numpy_position']),
            int(arrays['numpy_has_gauss']),
            float(arrays['numpy_gauss']),
        )
    )
    random.setstate(
        (
            int(arrays['python_version']),
            tuple(int(v) for v in arrays['python_state']),
            json.loads(str(arrays['python_gauss'])),
        )
    )
  return model, normalizer


def _validate(
    policy: mlp_policy.MLPPolicy,
    config: ppo_config.PPOConfig,
    done: int,
    backend,
) -> dict:
  checks = config.validation
  results = evaluation.evaluate(
      {'ppo': policy},
      validation.terrain_seeds(checks.terrains),
      checks.steps,
      backend,
      difficulty=config.difficulty if config.terrain else None,
  )
  return validation.row(
      done, [r.row['d_y'] for r in results], [r.row['died'] for r in results]
  )


def _read_progress(directory: str) -> dict:
  with open(os.path.join(directory, PROGRESS)) as f:
    return json.load(f)


def validations(directory: str) -> list[dict]:
  """The run's validation rows so far (none before its first)."""
  path = os.path.join(directory, PROGRESS)
  return (
      _read_progress(directory)['validations'] if os.path.exists(path) else []
  )


def train(
    config: ppo_config.PPOConfig,
    directory: str,
    backend,
    resume: bool = False,
    report: Optional[Callable[[dict], None]] = None,
) -> mlp_policy.MLPPolicy:
  """Trains (or, with `resume`, goes on with) the run in `directory`;
  returns its policy (also written as `POLICY`)."""
  torch.set_num_threads(1)
  os.makedirs(directory, exist_ok=True)
  config_path = os.path.join(directory, CONFIG)
  if resume:
    with open(config_path) as f:
      if json.load(f) != json.loads(json.dumps(config.to_json())):
        raise ValueError(f'{directory} holds a run of another configuration.')
  elif os.path.exists(os.path.join(directory, PROGRESS)):
    raise ValueError(f'{directory} holds a run: pass resume=True.')
  else:
    atomic_files.write_json(config_path, config.to_json())
  like = template(config)
  venv = _training_env(config)
  if resume and os.path.exists(os.path.join(directory, PROGRESS)):
    progress = _read_progress(directory)
    model, normalizer = _load_state(
        os.path.join(directory, progress['state']), venv, config
    )
  else:
    normalizer = VecNormalize(
        venv, gamma=config.gamma, clip_obs=_CLIP_OBSERVATION
    )
    model = _new_model(config, normalizer)
    progress = {
        'state': None,
        'iterations': 0,
        'env_steps': 0,
        'wall_time_s': 0.0,
        'validations': [],
    }
  if like.observation_size != venv.observation_space.shape[0]:
    raise AssertionError(
        'The policy and the vector env see different ' 'observations.'
    )
  checks = config.validation
  every = checks.every or config.iterations
  began = time.perf_counter() - progress['wall_time_s']

  def validate_and_keep(done: int) -> None:
    policy = policy_of(
        model, normalizer, like, {'iterations': done, 'seed': config.seed}
    )
    row = _validate(policy, config, done, backend)
    row.update(
        env_steps=int(model.num_timesteps),
        wall_time_s=time.perf_counter() - began,
    )
    rows = progress['validations'] + [row]
    if validation.best(rows) == len(rows) - 1:
      policy.save(os.path.join(directory, _BEST))
    progress['validations'] = rows
    if report is not None:
      report(
          {
              'iteration': done - 1,
              'iterations': config.iterations,
              'validation_distance': row['distance_mean'],
          }
      )

  if checks.enabled and not progress['validations']:
    validate_and_keep(0)
    atomic_files.write_json(os.path.join(directory, PROGRESS), progress)
  while progress['iterations'] < config.iterations:
    chunk = progress['iterations'] // every
    count = min(every, config.iterations - progress['iterations'])
    normalizer.seed(_chunk_seed(config, chunk))
    model._last_obs = None  # noqa: SLF001
    model.learn(
        total_timesteps=count * config.steps_per_iteration,
        reset_num_timesteps=False,
    )
    progress['iterations'] += count
    progress['env_steps'] = int(model.num_timesteps)
    if checks.enabled:
      validate_and_keep(progress['iterations'])
    progress['wall_time_s'] = time.perf_counter() - began
    state = f"state_{progress['iterations']:07d}"
    shutil.rmtree(os.path.join(directory, state), ignore_errors=True)
    _save_state(os.path.join(directory, state), model, normalizer)
    previous, progress['state'] = progress['state'], state
    atomic_files.write_json(os.path.join(directory, PROGRESS), progress)
    if previous is not None:
      shutil.rmtree(os.path.join(directory, previous), ignore_errors=True)
  final = policy_of(
      model,
      normalizer,
      like,
      {'iterations': config.iterations, 'seed': config.seed},
  )
  final.save(os.path.join(directory, FINAL_POLICY))
  chosen = final
  if checks.select:
    chosen = mlp_policy.read(os.path.join(directory, _BEST))
    chosen.metadata = dict(
        chosen.metadata,
        selected_iteration=int(
            progress['validations'][validation.best(progress['validations'])][
                'iteration'
            ]
        ),
    )
  chosen.save(os.path.join(directory, POLICY))
  normalizer.close()
  return chosen
