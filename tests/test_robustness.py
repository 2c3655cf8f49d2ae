"""The robustness table: controllers damaged against themselves intact."""

import json

import numpy as np
import pytest

from agents.backends import lanes
from agents.measuring import evaluation
from agents.measuring import robustness
from hexapod_suite import randomization

_STEPS = 200
_CONTROLLERS = ('cpg_tripod', 'rl_cpg')


def _run(controllers, conditions):
  backend = lanes.BatchedBackend(1)
  try:
    return robustness.run(
        controllers,
        conditions,
        ['paper'],
        evaluation.terrain_seeds(0, 3),
        _STEPS,
        backend,
    )
  finally:
    backend.close()


@pytest.fixture(scope='module')
def rows():
  return _run(_CONTROLLERS, ['lost_right_middle', 'weak_right_front'])


def test_intact_is_the_evaluation_s_walk_on_the_same_terrains(rows):
  seeds = evaluation.terrain_seeds(0, 3)
  controllers = evaluation.make_controllers(
      ['cpg_tripod'], 'rough_walk', 'tripod', {}
  )
  backend = lanes.BatchedBackend(1)
  try:
    alone = evaluation.evaluate(controllers, seeds, _STEPS, backend)
  finally:
    backend.close()
  intact = [
      r
      for r in rows
      if r['condition'] == robustness.INTACT and r['controller'] == 'cpg_tripod'
  ]
  assert [r['d_y'] for r in intact] == [a.row['d_y'] for a in alone]


def test_a_lost_middle_leg_costs_the_tripod_most_of_its_distance(rows):
  summary = robustness.summarise(rows, np.random.RandomState(0))
  cells = {(e['condition'], e['controller']): e for e in summary}
  lost = cells['lost_right_middle', 'cpg_tripod']
  assert lost['kept'] < 0.6
  assert lost['kept_low'] <= lost['kept'] <= lost['kept_high']
  intact = cells[robustness.INTACT, 'cpg_tripod']
  assert lost['kept'] == pytest.approx(lost['d_y'] / intact['d_y'])
  assert lost['difference'] == pytest.approx(lost['d_y'] - intact['d_y'])
  assert intact['kept'] == 1.0 and intact['difference'] == 0.0
  assert len(summary) == 3 * len(_CONTROLLERS)


def test_the_outputs_are_written_and_name_each_condition_s_damage(
    rows, tmp_path
):
  summary = robustness.summarise(rows, np.random.RandomState(0))
  robustness.write_outputs(str(tmp_path), rows, summary, {}, _CONTROLLERS)
  with open(tmp_path / robustness.JSON_FILE) as f:
    written = json.load(f)
  assert written['conditions']['lost_right_middle'] == {
      'damage': [{'leg': 'right_middle', 'kind': 'lost', 'at': 0.0}]
  }
  table = (tmp_path / robustness.MARKDOWN_FILE).read_text()
  assert '| lost_right_middle |' in table
  assert (tmp_path / robustness.FIGURE_FILE).stat().st_size > 0


def test_conditions_start_intact_and_unknown_ones_are_refused():
  assert robustness.check_conditions(['lost_left_rear']) == [
      'intact',
      'lost_left_rear',
  ]
  with pytest.raises(ValueError, match='melted'):
    robustness.check_conditions(['melted'])
  # Every condition's keywords are ones the suite reads, and at least two
  # strengths of each randomisation are among them.
  for name in robustness.CONDITIONS:
    robustness.condition_kwargs(name)
  for option in randomization.RANGES + ('observation_noise',):
    assert len(robustness.RANDOMIZATION_STRENGTHS[option]) >= 2


def test_a_controller_with_the_reflex_walks_its_five_leg_gait(rows):
  reflexive = _run(['cpg_tripod+reflex'], ['lost_right_middle'])
  plain = {
      (r['condition'], r['terrain']): r['d_y']
      for r in rows
      if r['controller'] == 'cpg_tripod'
  }
  for row in reflexive:
    key = (row['condition'], row['terrain'])
    if row['condition'] == robustness.INTACT:  # Nothing to find.
      assert row['d_y'] == plain[key]
    else:
      assert row['d_y'] != plain[key]
  assert robustness.base_controller('rl_cpg+reflex') == ('rl_cpg', True)
  with pytest.raises(ValueError, match='suffix'):
    robustness.base_controller('rl_cpg+magic')


def test_a_randomization_condition_walks_its_dynamics_on_the_same_terrains():
  walked = _run(['cpg_tripod'], ['payload_5', 'observation_noise_4'])
  by = {(r['condition'], r['terrain']): r['d_y'] for r in walked}
  terrains = {r['terrain'] for r in walked}
  for terrain in terrains:
    # 5 kg on a 2.4 kg robot changes its walk; noise does not change the
    # pure CPG's, which does not read its observation.
    assert by['payload_5', terrain] != by[robustness.INTACT, terrain]
    assert by['observation_noise_4', terrain] == by[robustness.INTACT, terrain]
