"""The search that chose `cpg.FOUR_LEG_GAITS`: gaits for the four legs left
when two are lost, ranked by how far the pure CPG walks them on validation
terrains.

Four legs keep three on the ground only if one swings at a time, so every
candidate is a crawl: four phases at `DUTY` (3/4), the legs swinging in a
cyclic order a quarter of a cycle apart. A stance lasts three swings, so a
stride of `STRIDE_SCALE` (3) times the tripod's keeps the tripod's speed,
as 1.5 does for five legs. Each order passes the static test of the
five-leg search (`five_leg_gaits.surrounds`) or not; an order of the first
leg and a permutation of the other three gives six per pair. The pure CPG
walks every one at that stride with both legs lost and its heading held (as
a policy holds it), at the paper's and the hard setting, and the best mean
wins, whether it passes or not: only the three pairs of opposite legs have
orders that pass. Then the winners walk at each of `STRIDE_SCALES` against
the five-leg gaits without either leg, which the reflex walked before
crawls existed.
"""

import dataclasses
import itertools
from typing import Sequence

import numpy as np

from agents.ars import validation
from agents.measuring import five_leg_gaits
from hexapod_suite import cpg
from hexapod_suite import kinematics

DUTY = 3 / 4
STRIDE_SCALE = 3.0
STRIDE_SCALES = (1.0, 2.0, 3.0, 4.0)


def pairs() -> list[tuple[int, int]]:
  """Every pair of legs (ring indices), in ring order."""
  return list(itertools.combinations(range(cpg.NUM_LEGS), 2))


def candidates(
    lost: tuple[int, int], feet: np.ndarray
) -> list[tuple[tuple[float, ...], bool]]:
  """(onsets (6,), whether it passes the static test) of the six crawls
  without the legs `lost`, with the standing `feet` (6, 2)."""
  legs = [leg for leg in range(cpg.NUM_LEGS) if leg not in lost]
  found = []
  for rest in itertools.permutations(legs[1:]):
    order = (legs[0],) + rest
    onsets = np.zeros(cpg.NUM_LEGS)
    onsets[list(order)] = np.arange(4) / 4
    stable = all(
        five_leg_gaits.surrounds(feet, [leg for leg in legs if leg != swing])
        for swing in order
    )
    found.append((tuple(np.round(onsets, 6)), stable))
  return found


def _names(lost: tuple[int, int]) -> tuple[str, str]:
  return tuple(kinematics.LEG_NAMES[leg] for leg in lost)  # type: ignore


def search(
    lost: tuple[int, int], num_terrains: int = 8, seconds: float = 20.0
) -> list[dict]:
  """Every crawl without the legs `lost`, best first, with its distances
  (both lost, the paper's and the hard setting, m)."""
  seeds = [int(s) for s in validation.terrain_seeds(num_terrains)]
  names = _names(lost)
  rows = []
  for k, (onsets, stable) in enumerate(
      candidates(lost, five_leg_gaits.standing_feet())
  ):
    gait = cpg.Gait(
        f'candidate_{"_".join(names)}_{k}', DUTY, onsets, STRIDE_SCALE
    )
    row = {'legs': names, 'onsets': onsets, 'static': stable}
    for setting in ('paper', 'hard'):
      row[setting] = _walked(gait, names, seeds, seconds, setting)
    row['score'] = (row['paper'] + row['hard']) / 2
    rows.append(row)
  return sorted(rows, key=lambda row: -row['score'])


def strides(
    gaits: Sequence[tuple[tuple[int, int], cpg.Gait]],
    num_terrains: int = 8,
    seconds: float = 30.0,
) -> list[dict]:
  """Per pair of `gaits` and stride scale, the distance walked with both
  legs lost and the heading held, on the paper's ground; the five-leg gaits
  without either leg beside it (as shipped)."""
  seeds = [int(s) for s in validation.terrain_seeds(num_terrains)]
  rows = []
  for lost, gait in gaits:
    names = _names(lost)
    row: dict = {'legs': names}
    for name in names:
      five = cpg.FIVE_LEG_GAITS[name]
      probe = dataclasses.replace(five, name=f'probe_{five.name}')
      row[f'without_{name}'] = _walked(probe, names, seeds, seconds)
    for scale in STRIDE_SCALES:
      probe = cpg.Gait(
          f'probe_{gait.name}_{scale:g}', DUTY, gait.swing_onsets, scale
      )
      row[scale] = _walked(probe, names, seeds, seconds)
    rows.append(row)
  return rows


def _walked(
    gait: cpg.Gait,
    legs: tuple[str, ...],
    seeds: Sequence[int],
    seconds: float,
    setting: str = 'paper',
) -> float:
  distances, _ = five_leg_gaits.episodes(
      gait, legs, 'lost', setting, seeds, seconds, hold_heading=True
  )
  return float(distances.mean())
