"""The speed measurements' figures add up."""

import pytest

from agents.measuring import speed
from agents.measuring import training_speed


def test_speed_measures_both_environments():
  figures = speed.measure_task('flat_walk', steps=50, repeats=1)
  assert figures['substeps_per_control_step'] == 2
  for key in (
      'raw_physics_steps_per_second',
      'joints_env_control_steps_per_second',
      'cpg_env_control_steps_per_second',
      'batched_cpg_control_steps_per_second',
  ):
    assert figures[key] > 0
  assert len(figures['raw_limit_samples']) == 1


def test_the_composer_step_costs_add_up_stage_by_stage():
  rows = speed.composer_step_costs('flat_walk', steps=30, repeats=1)
  assert [row['stage'] for row in rows][0] == 'raw mj_step'
  assert rows[-1]['stage'] == '+ CPGAction: the CPG environment'
  assert len(rows) == 6
  assert rows[0]['overhead_vs_raw_physics'] == 1.0
  total = rows[0]['microseconds_per_control_step']
  for row in rows[1:]:
    total += row['added_microseconds']
    assert row['microseconds_per_control_step'] == pytest.approx(total)
  # Composer and the suite's code add time to the physics they step.
  assert rows[-1]['overhead_vs_raw_physics'] > 1.0


def test_a_training_lane_is_timed_part_by_part():
  figures = training_speed.lane_step_costs(
      rollouts_per_lane=2, episode_length=20, repeats=1
  )
  assert figures['rollouts'] == 2 and len(figures['samples']) == 1
  for key in (
      'env_steps_per_second',
      'physics_us_per_simulation_step',
      'engine_outside_mujoco_us_per_control_step',
      'policy_and_statistics_us_per_control_step',
      'resets_s',
  ):
    assert figures[key] > 0
  # Both rollouts walk all 20 steps: MuJoCo steps two simulations a step.
  assert figures['physics_us_per_control_step'] == pytest.approx(
      2 * figures['physics_us_per_simulation_step']
  )
  with pytest.raises(ValueError, match='even'):
    training_speed.lane_step_costs(rollouts_per_lane=3)


def test_raw_physics_on_every_core_is_sampled_by_the_same_processes():
  together = speed.RawOnCores('flat_walk', cores=2)
  processes = list(together._processes)
  try:
    rates = [together.rate(50), together.rate(50)]
    assert all(rate > 0 for rate in rates)
    assert all(process.is_alive() for process in processes)
  finally:
    together.close()
  assert not any(process.is_alive() for process in processes)
