"""An ARS run's curves as a Rerun recording, on the iteration axis.

`write` is what `training.train` is given to write `training.CURVES`: it
rewrites the file whole from the run's history (`training`'s figures of
each iteration) and its validation rows.
"""

from typing import Sequence

import rerun.blueprint as rrb

from agents.recording import rerun_log
from hexapod_suite import atomic_files
from hexapod_suite import rewards


def blueprint() -> rrb.Blueprint:
  """The run log's layout: a panel per meaning, on the iteration axis."""
  return rrb.Blueprint(
      rrb.Grid(
          rrb.TimeSeriesView(
              origin='return',
              name='Return: mean, max, min; mean best of the top directions',
          ),
          rrb.TimeSeriesView(
              origin='episode',
              name='Forward distance per rollout, m',
              contents=['$origin/forward_distance'],
          ),
          rrb.TimeSeriesView(
              origin='episode',
              name='Falls and diverged rollouts',
              contents=['$origin/falls', '$origin/diverged'],
          ),
          rrb.TimeSeriesView(
              origin='episode',
              name='Power of the 18 joints, W',
              contents=['$origin/power'],
          ),
          rrb.TimeSeriesView(
              origin='reward_terms',
              name='Reward terms, unweighted, mean per step',
          ),
          rrb.TimeSeriesView(
              origin='terrain',
              name='Terrain level (difficulty, with a curriculum)',
          ),
          rrb.TimeSeriesView(
              origin='env', name='Env steps and steps per second'
          ),
          rrb.TimeSeriesView(
              origin='validation',
              name='Validation: mean distance of the policy, m (after k '
              'iterations)',
          ),
      ),
      collapse_panels=True,
  )


def write(
    path: str, history: Sequence[dict], validations: Sequence[dict] = ()
) -> None:
  """The training curves as a Rerun recording (rewritten whole, atomically;
  `atomic_files.WriteFailed` naming `path` where it cannot be written)."""
  with (
      atomic_files.atomic_path(path) as temporary,
      rerun_log.RunLog(
          'hexapod_suite_training', temporary, blueprint=blueprint()
      ) as log,
  ):
    for row in history:
      log.log_scalars(
          row['iteration'],
          {
              'return/mean': row['return_mean'],
              'return/max': row['return_max'],
              'return/min': row['return_min'],
              **(
                  {'return/top_directions': row['return_top_mean']}
                  if 'return_top_mean' in row
                  else {}
              ),
              'episode/length': row['episode_length_mean'],
              'episode/falls': row['falls'],
              'episode/diverged': row['diverged'],
              'episode/forward_distance': row['forward_distance_mean'],
              'episode/power': -row['reward_energy'],  # Eq. 10's penalty is -W.
              'env/steps': row['env_steps'],
              'env/steps_per_second': row['env_steps_per_second'],
              'time/iteration_s': row['wall_time_s'],
              **(
                  {'terrain/difficulty': row['difficulty_mean']}
                  if 'difficulty_mean' in row
                  else {}
              ),
              **{
                  f'reward_terms/{name}': row[f'reward_{name}']
                  for name in rewards.TERM_NAMES
              },
          },
      )
    for row in validations:
      log.log_scalars(
          row['iteration'],
          {
              'validation/distance': row['distance_mean'],
              'validation/falls': row['falls'],
          },
      )
