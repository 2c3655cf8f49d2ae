r"""Walks one episode of the pure CPG gait and prints what happened.

The zero action of the RL-CPG action space is the paper's CPG baseline; the
trained policies arrive with the trainer.

    python -m agents.demo --task=rough_walk --gait=tripod --seed=0 --steps=1000
"""

from absl import app
from absl import flags

from agents import episodes
from hexapod_suite import cpg
from hexapod_suite import suite

_TASK = flags.DEFINE_enum('task', 'rough_walk',
                          [name for _, name in suite.ALL_TASKS], 'Task.')
_GAIT = flags.DEFINE_enum('gait', 'tripod', sorted(cpg.GAITS), 'Gait.')
_SEED = flags.DEFINE_integer('seed', 0, 'Seed of the terrain.')
_STEPS = flags.DEFINE_integer('steps', 1000, 'Control steps at most.',
                              lower_bound=1)


def main(argv):
  del argv  # Unused.
  e = episodes.measure_episode(episodes.pure_cpg(_TASK.value, _GAIT.value),
                               _SEED.value, _STEPS.value)
  print(f"{e['task']}, pure CPG {e['gait']} gait, seed {e['seed']}: "
        f"{e['steps']} steps ({e['steps'] / 100:.2f} s simulated), "
        f"ended by {e['termination']}")
  print(f"  walked {e['forward_m']:+.3f} m forward (+y), "
        f"{e['lateral_m']:+.3f} m sideways; heading "
        f"{e['final_heading_rad']:+.3f} rad; mean |roll| "
        f"{e['mean_abs_roll_rad']:.4f}, |pitch| {e['mean_abs_pitch_rad']:.4f} rad")
  print(f"  return {e['return']:.2f}; mean reward terms: " + ', '.join(
      f'{name} {value:+.4f}'
      for name, value in e['mean_reward_terms'].items()))
  print(f"  duty factor {e['duty_factor']:.3f}; "
        f"{e['control_steps_per_second']:.0f} control steps/s")


if __name__ == '__main__':
  app.run(main)
