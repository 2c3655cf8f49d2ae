"""Stable-Baselines3's PPO learns to walk on `rough_walk`, on the batched
Gymnasium vector environment, and is compared with the pure CPG gait.

Install (from the repository root) and run:

    pip install -e '.[examples]'        # the suite, Gymnasium, SB3
    python examples/sb3_ppo.py --smoke  # seconds: the whole pipeline, tiny
    python examples/sb3_ppo.py          # the real run (4M steps, one core)
    python examples/sb3_ppo.py --eval_only  # evaluate runs/sb3_ppo again

What it shows:
  * `agents.ppo.vec_env.SB3VecEnv`, a small adapter from a Gymnasium 1.x
    `VectorEnv` (here
    `hexapod_suite.gym_vector.HexapodVectorEnv`, autoreset mode SameStep) to
    SB3's `VecEnv`: SB3 2.x has none of its own. On an episode's end the
    returned observation is the next episode's first one, the last one is
    `infos[i]['terminal_observation']`, and `infos[i]['TimeLimit.truncated']`
    tells PPO to bootstrap the time and distance limits (not the falls).
  * PPO on the paper's RL-CPG action (a turn and six leg height offsets on top
    of the tripod CPG) and the paper's reward, with `VecNormalize`
    (observations and rewards; its statistics are saved with the model).
    The zero action IS the pure CPG gait, so the policy starts close to it
    (SB3's last policy layer starts near 0) and explores with a small
    standard deviation (`log_std_init=-1.5`); actions are low-passed by the
    environment (`action_time_constant=0.05`, 50 ms) so that independent
    exploration noise at 100 Hz does not make the servos chatter.
  * Training episodes are 10 s (`--time_limit`): the paper's forward reward
    is v + d with d the distance since the episode's start, which the
    observation does not contain, so the longer the episode the more of the
    return the critic cannot predict. Evaluation is at the paper's 50 s.
  * An evaluation of the trained policy (deterministic) and of the pure CPG
    (zero action) on the SAME held-out terrains, full 50 s episodes: mean
    forward distance, its spread, falls. Training terrains come from seeds in
    [1e9, 2e9) (as the suite's ARS training draws them); evaluation seeds
    (`--eval_seed`, default 1000..1015) lie below that range.

What to expect: on one core the environment alone steps ~9k control steps/s;
with PPO's rollouts and updates training ran at ~4.9k env steps/s, so the
default 4M steps take about 14 minutes, and the evaluation 20 s. Measured
with the defaults (seed 0, evaluation seeds 1000..1015, 50 s episodes):

    controller distance m  std    95% CI        power W  falls
    PPO              4.90  0.06   [4.87, 4.93]  5.11     0/16
    pure CPG         5.01  0.10   [4.96, 5.07]  6.51     0/16

PPO keeps the CPG's walk (no falls) and raises the paper's return a little
by spending about a fifth less power, at 2% less distance: with these reward
weights the energy term is where PPO finds its gain; it does not learn to
walk farther than the gait it starts from.
"""

import argparse
import os
import pickle
import time

# This script never renders. Without a display the suite picks MuJoCo's EGL
# renderer, and dm_control then loads Mesa's libEGL and with it libLLVM; the
# first PyTorch optimizer later imports Triton, whose own LLVM crashes the
# process (segmentation fault) when another LLVM is already loaded.
os.environ['MUJOCO_GL'] = 'disabled'

import numpy as np
from scipy import stats
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecMonitor
from stable_baselines3.common.vec_env import VecNormalize
import torch

from agents.ppo import vec_env
from hexapod_suite import atomic_files

# Training terrains are drawn from seeds in this range (agents/ars/update.py's
# TRAINING_SEEDS); evaluation seeds must lie below it.
TRAINING_SEED_BASE = 1_000_000_000
ACTION_TIME_CONSTANT = (
    0.05  # s, ARS's own action filter (hexapod_suite.actions).
)
MODEL_FILE, NORMALIZER_FILE = 'ppo.zip', 'vecnormalize.pkl'


def make_vector_env(num_envs: int, autoreset_mode: str, **task_kwargs):
  """The suite's batched vector environment, ARS's action filter on."""
  return vec_env.make_vector_env(
      num_envs,
      autoreset_mode,
      action_time_constant=ACTION_TIME_CONSTANT,
      **task_kwargs,
  )


class WalkLogger(BaseCallback):
  """Adds the training episodes' distance and fall rate to SB3's log."""

  def _on_step(self) -> bool:
    return True

  def _on_rollout_end(self) -> None:
    episodes = [e for e in self.model.ep_info_buffer if 'distance' in e]
    if episodes:
      self.logger.record(
          'rollout/ep_distance_m', np.mean([e['distance'] for e in episodes])
      )
      self.logger.record(
          'rollout/ep_fell', np.mean([e['fell'] for e in episodes])
      )


def train(args) -> tuple[PPO, VecNormalize]:
  """PPO on the training terrains; saves model and normalizer statistics."""
  task_kwargs = {'time_limit': args.time_limit} if args.time_limit else {}
  venv = vec_env.SB3VecEnv(
      make_vector_env(args.num_envs, 'SameStep', **task_kwargs)
  )
  venv = VecMonitor(venv, info_keywords=('distance', 'fell'))
  venv = VecNormalize(
      venv, norm_obs=True, norm_reward=True, clip_obs=10.0, gamma=args.gamma
  )
  model = PPO(
      'MlpPolicy',
      venv,
      learning_rate=args.learning_rate,
      n_steps=args.n_steps,
      batch_size=args.batch_size,
      n_epochs=args.n_epochs,
      gamma=args.gamma,
      gae_lambda=0.95,
      clip_range=0.2,
      ent_coef=0.0,
      vf_coef=0.5,
      max_grad_norm=0.5,
      target_kl=args.target_kl,
      policy_kwargs=dict(
          net_arch=dict(pi=[64, 64], vf=[64, 64]),
          log_std_init=args.log_std_init,
      ),
      seed=args.seed,
      device='cpu',
      verbose=1,
  )
  # PPO(seed=...) seeded the environment with `seed`; draw the training
  # terrains from the training range instead (sub-environment i: base + i).
  venv.seed(TRAINING_SEED_BASE + args.seed * args.num_envs)
  began = time.perf_counter()
  model.learn(
      total_timesteps=args.timesteps,
      callback=WalkLogger(),
      log_interval=args.log_interval,
  )
  seconds = time.perf_counter() - began
  print(
      f'\nTraining: {model.num_timesteps} env steps in {seconds:.0f} s '
      f'({model.num_timesteps / seconds:.0f} env steps/s, one core).'
  )
  # Only this user may write where the model is later unpickled from.
  os.makedirs(args.output, mode=0o700, exist_ok=True)
  model.save(os.path.join(args.output, MODEL_FILE))
  venv.save(os.path.join(args.output, NORMALIZER_FILE))
  print(f'Saved {MODEL_FILE} and {NORMALIZER_FILE} to {args.output}.')
  venv.close()
  return model, venv


def load(output: str) -> tuple[PPO, VecNormalize]:
  """The model and statistics `train` saved in `output`. Both files are
  unpickled, which runs code, so the folder and the files must be this
  user's and writable by nobody else (ValueError otherwise)."""
  for path in (
      output,
      os.path.join(output, MODEL_FILE),
      os.path.join(output, NORMALIZER_FILE),
  ):
    atomic_files.check_private(path)
  model = PPO.load(os.path.join(output, MODEL_FILE), device='cpu')
  # VecNormalize.load is this plus set_venv; only its statistics are needed.
  with open(os.path.join(output, NORMALIZER_FILE), 'rb') as file:
    normalizer = pickle.load(file)
  return model, normalizer


def evaluate(
    model: PPO, normalizer: VecNormalize, seeds: list[int], time_limit=None
) -> dict[str, dict[str, np.ndarray]]:
  """PPO (deterministic) and the pure CPG on the same terrain seeds.

  One batch: rows [0, n) are PPO's, rows [n, 2n) the CPG's, both on `seeds`.
  NextStep mode, so that when a row's episode ends its final state is still
  in the engine and its distance is exact.
  """
  normalizer.training, normalizer.norm_reward = False, False
  n = len(seeds)
  task_kwargs = {'time_limit': time_limit} if time_limit else {}
  envs = make_vector_env(2 * n, 'NextStep', **task_kwargs)
  engine = envs.unwrapped.engine
  observations, _ = envs.reset(seed=list(seeds) * 2)
  done = np.zeros(2 * n, bool)
  distance, seconds = np.zeros(2 * n), np.zeros(2 * n)
  fell = np.zeros(2 * n, bool)
  reason = np.full(2 * n, None, dtype=object)
  returns, energy = np.zeros(2 * n), np.zeros(2 * n)  # Sums over steps.
  actions = np.zeros((2 * n, 7), np.float32)
  while not done.all():
    policy_actions, _ = model.predict(
        normalizer.normalize_obs(observations[:n]), deterministic=True
    )
    actions[:n] = policy_actions
    observations, rewards, terminated, truncated, info = envs.step(actions)
    counting = ~done & info['_reward_terms']  # This episode's steps only.
    returns[counting] += rewards[counting]
    energy[counting] += info['reward_terms']['energy'][counting]
    ended = (terminated | truncated) & ~done
    for i in np.flatnonzero(ended):
      distance[i] = engine.forward_distances[i]
      seconds[i] = engine.steps[i] * engine.control_timestep
      fell[i] = terminated[i]
      reason[i] = info['termination'][i]
    done |= ended
  envs.close()
  rows = {'PPO': slice(0, n), 'pure CPG': slice(n, 2 * n)}
  steps = seconds / engine.control_timestep
  power = -energy / np.maximum(steps, 1)  # Mean mechanical power, W.
  return {
      name: dict(
          distance=distance[r],
          seconds=seconds[r],
          fell=fell[r],
          reason=reason[r],
          power=power[r],
          returns=returns[r],
      )
      for name, r in rows.items()
  }


def _interval(values: np.ndarray) -> float:
  """The mean's 95% t interval half-width (nan for one value)."""
  if len(values) < 2:
    return float('nan')
  return float(
      stats.t.ppf(0.975, len(values) - 1)
      * values.std(ddof=1)
      / np.sqrt(len(values))
  )


def report(results, seeds) -> None:
  n = len(seeds)
  print(
      f'\nEvaluation: {n} held-out rough_walk terrains, seeds '
      f'{seeds[0]}..{seeds[-1]}, episodes up to '
      f'{max(r["seconds"].max() for r in results.values()):.0f} s '
      '(6 m distance limit).'
  )
  header = (
      f'{"controller":<10} {"distance m":>10} {"std":>6} '
      f'{"95% CI":>15} {"min":>6} {"speed m/s":>9} {"power W":>7} '
      f'{"return":>7} {"falls":>7}'
  )
  print(header)
  print('-' * len(header))
  for name, r in results.items():
    d, half = r['distance'], _interval(r['distance'])
    spread = d.std(ddof=1) if n > 1 else 0.0
    interval = f'[{d.mean() - half:.2f}, {d.mean() + half:.2f}]'
    speed = np.mean(d / np.maximum(r['seconds'], 1e-9))
    falls = f'{int(r["fell"].sum())}/{n}'
    print(
        f'{name:<10} {d.mean():>10.2f} {spread:>6.2f} {interval:>15} '
        f'{d.min():>6.2f} {speed:>9.3f} {r["power"].mean():>7.2f} '
        f'{r["returns"].mean():>7.0f} {falls:>7}'
    )
  diff = results['PPO']['distance'] - results['pure CPG']['distance']
  half = _interval(diff)
  print(
      f'PPO - CPG, paired by terrain: {diff.mean():+.2f} m, 95% CI '
      f'[{diff.mean() - half:+.2f}, {diff.mean() + half:+.2f}]; PPO ahead on '
      f'{int((diff > 0).sum())}/{n} terrains.'
  )
  for name, r in results.items():
    ends = {}
    for why in r['reason']:
      ends[why] = ends.get(why, 0) + 1
    print(f'  {name} episode ends: {ends}')


def main():
  parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
  parser.add_argument('--timesteps', type=int, default=4_000_000)
  parser.add_argument('--num_envs', type=int, default=16)
  parser.add_argument(
      '--seed',
      type=int,
      default=0,
      help='PPO seed; training terrains: 1e9 + seed*num_envs+i.',
  )
  parser.add_argument(
      '--time_limit',
      type=float,
      default=10.0,
      help="Training episode length, s (0: the task's 50 s).",
  )
  parser.add_argument(
      '--n_steps',
      type=int,
      default=256,
      help='Steps per env per rollout (x num_envs in all).',
  )
  parser.add_argument('--batch_size', type=int, default=1024)
  parser.add_argument('--n_epochs', type=int, default=10)
  parser.add_argument('--learning_rate', type=float, default=3e-4)
  parser.add_argument('--gamma', type=float, default=0.99)
  parser.add_argument('--log_std_init', type=float, default=-1.5)
  parser.add_argument('--target_kl', type=float, default=None)
  parser.add_argument(
      '--log_interval',
      type=int,
      default=10,
      help='PPO iterations between log tables.',
  )
  parser.add_argument('--eval_terrains', type=int, default=16)
  parser.add_argument(
      '--eval_seed',
      type=int,
      default=1000,
      help='First held-out terrain seed (below 1e9).',
  )
  parser.add_argument(
      '--output',
      default=os.path.join('runs', 'sb3_ppo'),
      help='Directory of the saved model and statistics '
      '(made writable by you alone; --eval_only refuses one '
      'that others can write).',
  )
  parser.add_argument(
      '--eval_only',
      action='store_true',
      help='Evaluate the model saved in --output.',
  )
  parser.add_argument(
      '--smoke',
      action='store_true',
      help='A tiny run: 4096 steps, 1 s training episodes, '
      '2 evaluation terrains of 2 s.',
  )
  args = parser.parse_args()
  eval_time_limit = None  # The task's own, 50 s.
  if args.smoke:
    args.timesteps, args.n_steps, args.batch_size = 4096, 64, 256
    args.time_limit, args.eval_terrains, args.log_interval = 1.0, 2, 1
    eval_time_limit = 2.0
  seeds = list(range(args.eval_seed, args.eval_seed + args.eval_terrains))
  if seeds[-1] >= TRAINING_SEED_BASE:
    parser.error('Evaluation seeds must lie below the training range (1e9).')
  torch.set_num_threads(1)

  if args.eval_only:
    try:
      model, normalizer = load(args.output)
    except (OSError, ValueError) as error:
      parser.error(str(error))
  else:
    model, normalizer = train(args)
  began = time.perf_counter()
  results = evaluate(model, normalizer, seeds, eval_time_limit)
  report(results, seeds)
  print(f'Evaluation took {time.perf_counter() - began:.0f} s.')


if __name__ == '__main__':
  main()
