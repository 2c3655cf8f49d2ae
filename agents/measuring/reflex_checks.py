"""How fast the damage reflex finds a damaged leg, and how often it fires
on an intact robot.

- **Delay**: each leg lost, passive or locked, struck at reset and in
  mid-walk, on the paper's ground: the time from the strike to the reflex's
  first find, and whether the leg it found first is the damaged one.
- **False alarms**: the intact robot on every family of the ladder at each
  difficulty: the share of episodes in which the reflex fired at all.

Both walk a controller with `damage_reflex=True` on the batched engine.
"""

from typing import Mapping, Optional, Sequence

import numpy as np

from agents.ars import driver
from agents.measuring import evaluation
from agents.measuring import statistics
from hexapod_suite import damage as damage_module
from hexapod_suite import kinematics
from hexapod_suite import tasks

KINDS = ('lost', 'passive', 'locked')
# Strike times, s: at reset, and in mid-walk at a time no gait's cycle
# divides evenly.
STRIKES = (0.0, 10.37)
DIFFICULTIES = (0.0, 0.25, 0.5, 0.75, 1.0)


def _walk(
    controller: str,
    task: str,
    task_kwargs: Mapping[str, object],
    seeds: Sequence[int],
    steps: int,
    difficulty: Optional[float] = None,
    policy_paths: Optional[Mapping[str, str]] = None,
):
  """The batched engine after `controller` walked `seeds` with the reflex
  on: its `reflex_fired_at` and `reflex_first_leg` per episode."""
  (policy,) = evaluation.make_controllers(
      [controller],
      task,
      'tripod',
      policy_paths or {},
      dict(task_kwargs, damage_reflex=True),
  ).values()
  engine = driver.batched_engine(policy, driver.episode_length(steps))
  observation = engine.reset(list(seeds), [difficulty] * len(seeds))
  driver.walk(engine, policy, [policy.weights] * len(seeds), observation, steps)
  return engine.reflex_fired_at.copy(), engine.reflex_first_leg.copy()


def delays(
    controller: str,
    seeds: Sequence[int],
    steps: int,
    policy_paths: Optional[Mapping[str, str]] = None,
    strikes: Sequence[float] = STRIKES,
) -> list[dict]:
  """Per leg, kind and strike time: the reflex's delay (mean, max, s) over
  the episodes it fired in, how many it missed, and how many times the leg
  it found first was the damaged one."""
  rows = []
  for leg in kinematics.LEG_NAMES:
    for kind in KINDS:
      for at in strikes:
        # LegDamages, not dicts: engines are keyed by their task keywords.
        damage = damage_module.parse({'leg': leg, 'kind': kind, 'at': at})
        fired, first = _walk(
            controller,
            'rough_walk',
            {'damage': damage},
            seeds,
            steps,
            policy_paths=policy_paths,
        )
        found = fired >= 0
        delay = fired[found] * tasks.CONTROL_TIMESTEP - at
        rows.append(
            {
                'controller': controller,
                'leg': leg,
                'kind': kind,
                'at': at,
                'episodes': len(seeds),
                'missed': int(np.sum(~found)),
                'right_leg': int(
                    np.sum(first[found] == kinematics.LEG_NAMES.index(leg))
                ),
                'delay_mean_s': float(delay.mean()) if found.any() else np.nan,
                'delay_max_s': float(delay.max()) if found.any() else np.nan,
                # Fired before the strike: a false alarm, not a find.
                'before_strike': int(np.sum(delay <= 0)),
            }
        )
  return rows


def false_alarms(
    controller: str,
    families: Sequence[str],
    seeds: Sequence[int],
    steps: int,
    difficulties: Sequence[float] = DIFFICULTIES,
    policy_paths: Optional[Mapping[str, str]] = None,
) -> list[dict]:
  """Per family and difficulty: the intact robot's episodes in which the
  reflex fired, with an exact 95% interval of the share."""
  rows = []
  for family in families:
    for difficulty in difficulties:
      fired, _ = _walk(
          controller,
          'terrain_walk',
          {'terrain': family},
          seeds,
          steps,
          difficulty,
          policy_paths,
      )
      count = int(np.sum(fired >= 0))
      low, high = statistics.proportion_interval(count, len(seeds))
      rows.append(
          {
              'controller': controller,
              'family': family,
              'difficulty': difficulty,
              'episodes': len(seeds),
              'fired': count,
              'fired_low': low,
              'fired_high': high,
              'first_fire_s': (
                  float(fired[fired >= 0].min() * tasks.CONTROL_TIMESTEP)
                  if count
                  else np.nan
              ),
          }
      )
  return rows
