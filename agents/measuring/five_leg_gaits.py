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

`responses` measures the reflex's two other parts the same way, on the
shipped gaits: their stride (`cpg.Gait.stride_scale`) and the lift for a
locked leg (`reflex.LOCKED_LIFT`), with the heading held by a
proportional turn (as a policy holds it) or not.
"""

import dataclasses
import itertools
from typing import Optional, Sequence

import numpy as np
from scipy import spatial

from agents.ars import validation
from agents.measuring import settings as settings_module
from hexapod_suite import batched
from hexapod_suite import cpg
from hexapod_suite import kinematics
from hexapod_suite import reflex
from hexapod_suite import walker as walker_module
from hexapod_suite import wrappers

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
        surrounds(feet, [leg for leg in legs if leg not in pair])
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
        if all(surrounds(feet, [k for k in legs if k not in g]) for g in order):
          found.add(tuple(np.round(onsets, 6)))
  return sorted(found)


def surrounds(feet: np.ndarray, stance: Sequence[int]) -> bool:
  """Whether the `stance` feet of the standing `feet` (6, 2) surround the
  torso's centre, within `TOLERANCE`."""
  hull = spatial.ConvexHull(feet[list(stance)])
  return bool(np.all(hull.equations[:, 2] <= TOLERANCE))


# The turn per radian of heading off +y that holds the heading in
# `responses` (the action's turn saturates at 0.5 rad).
HEADING_GAIN = 2.0
_STRIDE_SCALES = (1.0, 1.25, 1.5)
_LIFTS = (0.0, reflex.LOCKED_LIFT)


def walk(
    gait: cpg.Gait,
    leg: str,
    kind: str,
    setting: str,
    seeds: Sequence[int],
    seconds: float,
) -> float:
  """The pure CPG's mean distance, m, walking `gait` with `leg` damaged."""
  return float(episodes(gait, leg, kind, setting, seeds, seconds)[0].mean())


def episodes(
    gait: cpg.Gait,
    leg: Optional[str | tuple[str, ...]],
    kind: Optional[str],
    setting: str,
    seeds: Sequence[int],
    seconds: float,
    lift: float = 0.0,
    hold_heading: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
  """(distances, whether each failed), (len(seeds),) each, of the CPG
  walking `gait` with `leg` (or a tuple of legs) damaged (None: intact),
  the other feet reaching `lift` m lower, and its heading held by
  `HEADING_GAIN` or not."""
  chosen = settings_module.SETTINGS[setting]
  legs = () if leg is None else (leg,) if isinstance(leg, str) else leg
  damage = (
      {}
      if kind is None
      else {'damage': [{'leg': name, 'kind': kind} for name in legs]}
  )
  with cpg.registered(gait):
    engine = batched.BatchedWalk(
        chosen.task,
        dict(chosen.task_kwargs, gait=gait.name, time_limit=seconds, **damage),
        nthread=1,
    )
    observations = engine.reset(list(seeds), [chosen.difficulty] * len(seeds))
    action = np.zeros(7)
    action[1:] = -lift / wrappers.MappingParameters().max_compensation
    for name in legs:
      action[1 + kinematics.LEG_NAMES.index(name)] = 0.0
    heading = observations['walker/attitude'][:, 2].copy()
    while len(engine.running):
      actions = np.tile(action, (len(engine.running), 1))
      if hold_heading:
        actions[:, 0] = np.clip(-HEADING_GAIN * heading[engine.running], -1, 1)
      step = engine.step(actions)
      heading[step.ids] = step.observation['walker/attitude'][:, 2]
    result = engine.forward_distances.copy(), engine.failed.copy()
    engine.close()
  return result


def responses(
    num_terrains: int = 6, seconds: float = 30.0, setting: str = 'paper'
) -> list[dict]:
  """For each kind (lost, passive, locked at reset), stride scale, lift and
  heading held or not: the shipped five-leg gaits' distances over the six
  legs on validation terrains (mean and lowest of the legs' means, m) and
  their failures, with the intact tripod's distance beside them."""
  seeds = [int(s) for s in validation.terrain_seeds(num_terrains)]
  tripod = dataclasses.replace(cpg.gait('tripod'), name='probe_tripod')
  intact = episodes(tripod, None, None, setting, seeds, seconds)[0]
  rows = []
  for kind in ('lost', 'passive', 'locked'):
    for scale, lift, held in itertools.product(
        _STRIDE_SCALES, _LIFTS, (False, True)
    ):
      means, failures = [], 0
      for leg, shipped in cpg.FIVE_LEG_GAITS.items():
        gait = dataclasses.replace(
            shipped, name=f'probe_{leg}', stride_scale=scale
        )
        distances, failed = episodes(
            gait, leg, kind, setting, seeds, seconds, lift, held
        )
        means.append(distances.mean())
        failures += int(failed.sum())
      rows.append(
          {
              'kind': kind,
              'stride_scale': scale,
              'lift': lift,
              'heading_held': held,
              'mean': float(np.mean(means)),
              'lowest': float(np.min(means)),
              'failed': failures,
              'episodes': len(means) * len(seeds),
              'intact_tripod': float(intact.mean()),
          }
      )
  return rows


def search(
    leg: str, num_terrains: int = 8, seconds: float = 20.0, finalists: int = 8
) -> list[dict]:
  """Every candidate without `leg`, best first, with its distances."""
  feet = standing_feet()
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


def standing_feet() -> np.ndarray:
  """(6, 2) the standing pose's feet in the torso's plane, m."""
  return walker_module.standing_feet(walker_module.Hexapod().leg_geometry)[
      :, :2
  ]
