"""Which terrain difficulty each ARS direction walks in an iteration.

Three schedules:
- 'fixed': every direction at the run's difficulty.
- 'uniform': each direction at a difficulty drawn uniformly from [0, 1],
  from (seed, iteration) alone.
- 'curriculum': legged_gym's terrain curriculum, with the N directions of an
  iteration as its robots. Direction slot k walks level `levels[k]` of
  `LEVELS` (difficulty = level / (LEVELS - 1)); after the iteration a slot
  whose two rollouts walked on average at least `PROMOTE` of the pure gait's
  flat-ground distance goes up a level, one under `DEMOTE` goes down, and one
  that clears the top level is sent to a random level (legged_gym's answer
  to robots piling up at the top). Distance, not return and not time-outs,
  decides: a stuck robot is demoted, a slow but steady one is not.

A run may also send a share of its directions to a second ground
(`second_ground_slots`), at that ground's own fixed difficulty.

The levels depend only on the rollouts' results, which no backend or worker
count changes, and they are checkpointed, so a resumed run goes on exactly.
"""

import numpy as np

SCHEDULES = ('fixed', 'uniform', 'curriculum')
LEVELS = 10
# m/s of the pure CPG tripod on flat ground (5.35 m in 50 s, docs/gaits.md):
# what "enough progress" is measured against.
FLAT_SPEED = 0.107
PROMOTE = 0.75
DEMOTE = 0.4

_ERR_SCHEDULE = 'Unknown difficulty schedule {name!r}; valid: {valid}.'


def check_schedule(name: str) -> None:
  if name not in SCHEDULES:
    raise ValueError(_ERR_SCHEDULE.format(name=name, valid=list(SCHEDULES)))


def level_difficulty(levels: np.ndarray) -> np.ndarray:
  """The terrain difficulty of each curriculum level, in [0, 1]."""
  return np.asarray(levels, float) / (LEVELS - 1)


def initial_levels(num_directions: int) -> np.ndarray:
  """Every slot starts on the easiest level."""
  return np.zeros(num_directions, int)


def difficulties(
    schedule: str,
    difficulty: float,
    levels: np.ndarray,
    seed: int,
    iteration: int,
) -> np.ndarray:
  """Each direction's terrain difficulty (N,) in iteration `iteration`."""
  check_schedule(schedule)
  if schedule == 'fixed':
    return np.full(len(levels), float(difficulty))
  if schedule == 'uniform':
    return np.random.default_rng([seed, iteration, 1]).uniform(
        0.0, 1.0, size=len(levels)
    )
  return level_difficulty(levels)


def next_levels(
    levels: np.ndarray,
    distances: np.ndarray,
    episode_seconds: float,
    seed: int,
    iteration: int,
) -> np.ndarray:
  """The slots' levels after an iteration whose direction k walked
  `distances[k]` m (the mean of its two rollouts) in `episode_seconds`."""
  flat = FLAT_SPEED * episode_seconds
  distances = np.asarray(distances)
  new = (
      np.asarray(levels)
      + (distances >= PROMOTE * flat)
      - (distances < DEMOTE * flat)
  )
  top = new >= LEVELS
  new[top] = np.random.default_rng([seed, iteration, 2]).integers(
      0, LEVELS, size=int(top.sum())
  )
  return np.maximum(new, 0)


def second_ground_slots(num_directions: int, share: float) -> np.ndarray:
  """Which direction slots (N,) walk a run's second ground: `share` of
  them, spread evenly (every other one at 0.5), at least one."""
  slots = np.arange(num_directions)
  chosen = np.floor((slots + 1) * share) > np.floor(slots * share)
  if not chosen.any():
    raise ValueError(
        f'second_share {share} gives none of {num_directions} directions '
        'the second ground.'
    )
  return chosen
