r"""Runs one episode of a hexapod task and prints what happened.

The robot holds its standing pose with small random joint perturbations; the
gait generator and the trained policies arrive with later modules.

    python -m agents.demo --task=rough_walk --seed=0 --steps=500
"""

import time

from absl import app
from absl import flags
import numpy as np

from hexapod_suite import rewards
from hexapod_suite import suite

_TASK = flags.DEFINE_enum('task', 'rough_walk',
                          [name for _, name in suite.ALL_TASKS], 'Task.')
_SEED = flags.DEFINE_integer('seed', 0, 'Seed of the terrain and the noise.')
_STEPS = flags.DEFINE_integer('steps', 500, 'Control steps at most.',
                              lower_bound=1)
_NOISE = flags.DEFINE_float('noise', 0.05,
                            'Std of the joint target noise, rad.',
                            lower_bound=0.0)


def run_episode(task: str, seed: int, steps: int, noise: float) -> dict:
  """Runs one episode; returns the figures `main` prints."""
  env = suite.load(suite.DOMAIN, task, task_kwargs={'random': seed})
  rng = np.random.default_rng(seed)
  stand = env.task.walker.standing_joint_angles
  time_step = env.reset()
  totals = dict.fromkeys(rewards.TERM_NAMES, 0.0)
  total_reward, count = 0.0, 0
  start = time.perf_counter()
  while count < steps:
    time_step = env.step(stand + rng.normal(scale=noise, size=stand.shape))
    count += 1
    total_reward += time_step.reward
    for name, value in env.task.reward_terms.items():
      totals[name] += value
    if time_step.last():
      break
  elapsed = time.perf_counter() - start
  torso = env.physics.bind(env.task.walker.root_body).xpos
  return {
      'task': task,
      'seed': seed,
      'steps': count,
      'seconds_simulated': count * env.control_timestep(),
      'termination': env.task.termination_reason or 'step budget',
      'return': total_reward,
      'mean_terms': {name: value / count for name, value in totals.items()},
      'displacement_xy': (torso[:2] - env.task.start_position).tolist(),
      'height_above_ground': float(
          torso[2] - env.task.arena.ground_height(torso[:2])),
      'control_steps_per_second': count / elapsed,
  }


def main(argv):
  del argv  # Unused.
  summary = run_episode(_TASK.value, _SEED.value, _STEPS.value, _NOISE.value)
  print(f"{summary['task']} seed {summary['seed']}: {summary['steps']} steps "
        f"({summary['seconds_simulated']:.2f} s simulated), "
        f"ended by {summary['termination']}")
  print(f"  return {summary['return']:.3f}; mean reward terms: " + ', '.join(
      f'{name} {value:+.4f}' for name, value in summary['mean_terms'].items()))
  dx, dy = summary['displacement_xy']
  print(f'  torso moved x {dx:+.3f} m, y {dy:+.3f} m; '
        f"{summary['height_above_ground']:.3f} m above the ground")
  print(f"  {summary['control_steps_per_second']:.0f} control steps/s")


if __name__ == '__main__':
  app.run(main)
