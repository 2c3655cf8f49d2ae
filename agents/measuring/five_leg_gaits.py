"""The search that chose `cpg.FIVE_LEG_GAITS`: gaits for five legs, ranked
by how far the pure CPG walks them on validation terrains.

For a lost leg, a candidate is one of two families:
- three phases (`THREE_PHASE_DUTY`, the tetrapod's 2/3): the five other
  legs split into two pairs and one leg that swing in turn, each for a
  third of the cycle;
- five phases (`FIVE_PHASE_DUTY`, 3/5): the five legs swing in a cyclic
  order, a fifth of a cycle apart, each for two fifths, so that two legs
  next in the order swing together and three stand. Every swing lasts as
  long in every gait (`cpg.HopfParameters.swing_frequency`), so stance
  lasts 1.5 swings rather than 2 and the walk is a third faster.
It passes the static test if at the middle of every phase the stance feet
of the standing pose surround the torso's centre (within 1 mm: the hexagon
puts the centre on the diagonals, and the tetrapod walks with it there).
The survivors walk with the leg lost on the paper's ground; the best
`finalists` also passive there and lost and passive at the hard setting,
and the best mean of those four distances wins.
"""

import itertools
from typing import Sequence

import numpy as np
from scipy import spatial

from agents.ars import validation
from agents.measuring import settings as settings_module
from hexapod_suite import batched
from hexapod_suite import cpg
from hexapod_suite import kinematics
from hexapod_suite import walker as walker_module

THREE_PHASE_DUTY = 2 / 3
FIVE_PHASE_DUTY = 3 / 5
TOLERANCE = 1e-3  # m: how far outside the stance polygon the centre may be.


def candidates(
    lost: int, feet: np.ndarray
) -> list[tuple[float, tuple[float, ...]]]:
  """(duty factor, onsets (6,)) of every table of both families without
  leg `lost` (ring index) that passes the static test with the standing
  `feet` (6, 2)."""
  return [(THREE_PHASE_DUTY, o) for o in three_phase(lost, feet)] + [
      (FIVE_PHASE_DUTY, o) for o in five_phase(lost, feet)
  ]


def five_phase(lost: int, feet: np.ndarray) -> list[tuple[float, ...]]:
  """The onsets (6,) of every five-phase table without leg `lost` that
  passes the static test: the two legs next in the order swing together."""
  legs = [leg for leg in range(cpg.NUM_LEGS) if leg != lost]
  found = []
  for rest in itertools.permutations(legs[1:]):
    order = (legs[0],) + rest
    swinging = [(order[k], order[(k + 1) % 5]) for k in range(5)]
    if all(
        _surrounds(feet, [leg for leg in legs if leg not in pair])
        for pair in swinging
    ):
      onsets = np.zeros(cpg.NUM_LEGS)
      onsets[list(order)] = np.arange(5) / 5
      found.append(tuple(np.round(onsets, 6)))
  return sorted(found)


def three_phase(lost: int, feet: np.ndarray) -> list[tuple[float, ...]]:
  """The onsets (6,) of every three-phase table without leg `lost` that
  passes the static test."""
  legs = [leg for leg in range(cpg.NUM_LEGS) if leg != lost]
  found = set()
  for single in legs:
    rest = [leg for leg in legs if leg != single]
    for pair in itertools.combinations(rest, 2):
      groups = (pair, tuple(leg for leg in rest if leg not in pair), (single,))
      for order in itertools.permutations(groups):
        onsets = np.zeros(cpg.NUM_LEGS)
        for phase, group in enumerate(order):
          onsets[list(group)] = phase / 3
        onsets = (onsets - onsets[legs[0]]) % 1.0
        onsets[lost] = 0.0  # Its own onset only sets the ring coupling.
        if all(
            _surrounds(feet, [k for k in legs if k not in g]) for g in order
        ):
          found.add(tuple(np.round(onsets, 6)))
  return sorted(found)


def _surrounds(feet: np.ndarray, stance: Sequence[int]) -> bool:
  hull = spatial.ConvexHull(feet[list(stance)])
  return bool(np.all(hull.equations[:, 2] <= TOLERANCE))


def walk(
    gait: cpg.Gait,
    leg: str,
    kind: str,
    setting: str,
    seeds: Sequence[int],
    seconds: float,
) -> float:
  """The pure CPG's mean distance, m, walking `gait` with `leg` damaged."""
  chosen = settings_module.SETTINGS[setting]
  with cpg.registered(gait):
    engine = batched.BatchedWalk(
        chosen.task,
        dict(
            chosen.task_kwargs,
            gait=gait.name,
            time_limit=seconds,
            damage={'leg': leg, 'kind': kind},
        ),
        nthread=1,
    )
    engine.reset(list(seeds), [chosen.difficulty] * len(seeds))
    while len(engine.running):
      engine.step(np.zeros((len(engine.running), 7)))
    distance = float(engine.forward_distances.mean())
    engine.close()
  return distance


def search(
    leg: str, num_terrains: int = 8, seconds: float = 20.0, finalists: int = 8
) -> list[dict]:
  """Every candidate without `leg`, best first, with its distances."""
  feet = walker_module.standing_feet(_geometry())[:, :2]
  seeds = [int(s) for s in validation.terrain_seeds(num_terrains)]
  lost = kinematics.LEG_NAMES.index(leg)
  rows = []
  for k, (duty, onsets) in enumerate(candidates(lost, feet)):
    gait = cpg.Gait(f'candidate_{leg}_{k}', duty, onsets)
    rows.append(
        {
            'leg': leg,
            'duty_factor': duty,
            'onsets': onsets,
            'lost_paper': walk(gait, leg, 'lost', 'paper', seeds, seconds),
        }
    )
  rows.sort(key=lambda row: -row['lost_paper'])
  for k, row in enumerate(rows[:finalists]):
    gait = cpg.Gait(f'finalist_{leg}_{k}', row['duty_factor'], row['onsets'])
    row['passive_paper'] = walk(gait, leg, 'passive', 'paper', seeds, seconds)
    row['lost_hard'] = walk(gait, leg, 'lost', 'hard', seeds, seconds)
    row['passive_hard'] = walk(gait, leg, 'passive', 'hard', seeds, seconds)
    row['score'] = float(
        np.mean(
            [
                row[name]
                for name in (
                    'lost_paper',
                    'passive_paper',
                    'lost_hard',
                    'passive_hard',
                )
            ]
        )
    )
  return (
      sorted(rows[:finalists], key=lambda row: -row['score']) + rows[finalists:]
  )


def _geometry() -> kinematics.LegGeometry:
  return walker_module.Hexapod().leg_geometry
