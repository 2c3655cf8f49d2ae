r"""Walks one episode of the pure CPG gait and prints what happened.

The zero action of the RL-CPG action space is the paper's CPG baseline; the
trained policies arrive with the trainer.

    python -m agents.demo --task=rough_walk --gait=tripod --seed=0 --steps=1000
    python -m agents.demo --terrain=stairs --difficulty=0.4 --gait=wave
"""

import sys

from absl import app
from absl import flags

from agents.cli import environment_flags
from agents.measuring import episodes

_SEED = flags.DEFINE_integer('seed', 0, 'Seed of the terrain.')
_STEPS = flags.DEFINE_integer(
    'steps', 1000, 'Control steps at most.', lower_bound=1
)


def main(argv):
  del argv  # Unused.
  try:
    policy = episodes.pure_cpg(
        environment_flags.task(),
        environment_flags.GAIT.value,
        environment_flags.task_kwargs(),
    )
  except ValueError as error:
    sys.exit(f'agents.demo: {error}')
  job = episodes.EpisodeJob(
      'cpg', policy, terrain=0, seed=_SEED.value, steps=_STEPS.value
  )
  trajectory = episodes.record_episode(
      policy, job.seed, job.steps, environment_flags.difficulty()
  )
  e = episodes.measure(job, trajectory).row
  print(
      f'{policy.task}, pure CPG {policy.gait} gait, seed {job.seed}: '
      f"{e['steps']} steps ({e['steps'] / 100:.2f} s simulated), "
      f"ended by {e['termination']}"
  )
  print(
      f"  walked {e['d_y']:+.3f} m forward (+y), {e['d_x']:+.3f} m "
      f"sideways; largest |heading| {e['max_abs_heading']:.3f} rad; mean "
      f"|roll| {e['mean_abs_roll']:.4f}, |pitch| {e['mean_abs_pitch']:.4f} "
      'rad'
  )
  print(
      f"  return {e['return']:.2f}; mean reward terms: "
      + ', '.join(
          f'{name} {value / max(e["steps"], 1):+.4f}'
          for name, value in trajectory.reward_terms.items()
      )
  )
  print(
      f"  duty factor {e['duty_factor']:.3f}; "
      f'{e["steps"] / trajectory.elapsed:.0f} control steps/s'
  )


if __name__ == '__main__':
  app.run(main)
