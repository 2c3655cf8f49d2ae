"""The reflex's delay and false-alarm figures, from short walks."""

import numpy as np
import pytest

from agents.measuring import evaluation
from agents.measuring import reflex_checks
from hexapod_suite import kinematics

_SEEDS = evaluation.terrain_seeds(0, 2)


@pytest.mark.parametrize('controller', ['cpg_tripod', 'rl_cpg'])
def test_every_leg_lost_or_passive_is_found_and_named(controller):
  # A learned policy's actions keep a stump's servos working: it is still
  # found.
  rows = reflex_checks.delays(controller, _SEEDS[:1], 150, strikes=(0.3,))
  assert len(rows) == 6 * len(reflex_checks.KINDS)
  assert {r['leg'] for r in rows} == set(kinematics.LEG_NAMES)
  for row in rows:
    assert row['missed'] == 0 and row['right_leg'] == row['episodes']
    assert 0 < row['delay_mean_s'] <= row['delay_max_s'] <= 1.0


def test_false_alarms_are_counted_per_family_and_difficulty():
  rows = reflex_checks.false_alarms(
      'cpg_tripod', ['rugged'], _SEEDS, 500, difficulties=(0.0,)
  )
  (row,) = rows
  assert (row['family'], row['difficulty'], row['episodes']) == (
      'rugged',
      0.0,
      2,
  )
  assert row['fired'] == 0 and np.isnan(row['first_fire_s'])
  assert row['fired_low'] == 0.0 < row['fired_high']
