"""The batched engine against the Composer environment, step by step."""

import numpy as np
import pytest

from hexapod_suite import batched
from hexapod_suite import suite
from hexapod_suite import transition

_SEEDS = (11, 12, 13)


@pytest.mark.parametrize('task', ['rough_walk', 'flat_walk'])
@pytest.mark.parametrize('action_space', ['cpg', 'joints'])
def test_same_trajectory_reward_and_termination_as_composer(task, action_space):
  steps = 150
  rng = np.random.default_rng(0)
  envs = [
      suite.load(
          'hexapod',
          task,
          task_kwargs={
              'random': seed,
              'action_space': action_space,
              'time_limit': steps * 0.01,
          },
      )
      for seed in _SEEDS
  ]
  first = [env.reset() for env in envs]
  if action_space == 'cpg':
    actions = rng.uniform(-0.5, 0.5, size=(len(_SEEDS), steps, 7))
  else:  # Around the stance, with the last seed folding its legs to fall.
    stand = envs[0].task.walker.standing_joint_angles
    actions = stand + rng.uniform(-0.2, 0.2, size=(len(_SEEDS), steps, 18))
    actions[-1, 20:] = envs[0].task.walker.action_spec.maximum
  engine = batched.BatchedWalk(
      task,
      {'action_space': action_space, 'time_limit': steps * 0.01},
      nthread=2,
  )
  observation = engine.reset(_SEEDS)
  for i, time_step in enumerate(first):
    for key, value in time_step.observation.items():
      np.testing.assert_array_equal(observation[key][i], value)
  step = 0
  composer_steps = np.zeros(len(_SEEDS), int)
  while len(engine.running):
    ids = engine.running
    result = engine.step(actions[ids, step])
    step += 1
    for row, i in enumerate(ids):
      time_step = envs[i].step(actions[i, step - 1])
      composer_steps[i] += 1
      for key, value in time_step.observation.items():
        np.testing.assert_array_equal(result.observation[key][row], value)
      assert result.reward[row] == time_step.reward
      for name, value in envs[i].task.reward_terms.items():
        assert result.terms[name][row] == value
      assert result.termination[row] == int(envs[i].task.termination)
      np.testing.assert_array_equal(
          engine.torso_positions[i],
          envs[i].physics.bind(envs[i].task.walker.root_body).xpos,
      )
  np.testing.assert_array_equal(engine.steps, composer_steps)
  for i, env in enumerate(envs):
    assert env.task.termination_reason is not None  # Every episode ended.
    assert engine.failed[i] == env.task.termination.is_failure
  if action_space == 'joints':
    assert engine.failed[-1] and engine.steps[-1] < steps  # It fell.
  engine.close()


def test_terrain_families_at_per_episode_difficulties_as_composer():
  # The agents' controllers on the engine: imported here, as the suite's own
  # tests need nothing above it.
  from agents.ars import driver  # noqa: PLC0415
  from agents.measuring import episodes  # noqa: PLC0415
  from agents.measuring import evaluation  # noqa: PLC0415

  policy = evaluation.make_controllers(
      ['rl_cpg'],
      'terrain_walk',
      'tripod',
      {},
      {'terrain': 'mixed', 'terrain_size': 6.0},
  )['rl_cpg']
  seeds, difficulties = [11, 12, 11], [0.9, 0.2, 0.2]
  engine = batched.BatchedWalk(
      'terrain_walk',
      {
          **dict(policy.task_kwargs),
          'time_limit': driver.episode_length(120) * 0.01,
      },
  )
  walked = episodes.record_episodes(engine, policy, seeds, 120, difficulties)
  for seed, difficulty, trajectory in zip(seeds, difficulties, walked):
    alone = episodes.record_episode(policy, seed, 120, difficulty)
    np.testing.assert_array_equal(trajectory.positions, alone.positions)
    np.testing.assert_array_equal(trajectory.power, alone.power)
    assert trajectory.termination == alone.termination
  # The same seed at another difficulty is other ground.
  assert not np.array_equal(walked[0].positions, walked[2].positions)
  engine.close()


def test_a_seed_met_again_is_copied_and_a_random_state_drawn_again():
  engine = batched.BatchedWalk('rough_walk', {'time_limit': 0.05}, nthread=1)
  assert len(engine.running) == engine.n == len(engine.steps) == 0
  random = np.random.RandomState(5)
  observation = engine.reset([3, 4, np.int64(3), random, 4, random])
  seeded = suite.load('hexapod', 'rough_walk', task_kwargs={'random': 3})
  drawing = suite.load(
      'hexapod', 'rough_walk', task_kwargs={'random': np.random.RandomState(5)}
  )
  expected = {
      0: seeded.reset().observation,
      3: drawing.reset().observation,
      5: drawing.reset().observation,
  }
  # The generator advanced as the environment's own resets advance it.
  assert random.randint(1 << 30) == drawing.random_state.randint(1 << 30)
  for row, first in expected.items():
    for key, value in first.items():
      np.testing.assert_array_equal(observation[key][row], value)
  for value in observation.values():
    np.testing.assert_array_equal(value[0], value[2])
    np.testing.assert_array_equal(value[1], value[4])
  while len(engine.running):
    engine.step(np.zeros((len(engine.running), 7)))
  positions = engine.torso_positions
  np.testing.assert_array_equal(positions[0], positions[2])
  np.testing.assert_array_equal(positions[1], positions[4])
  assert not np.array_equal(positions[3], positions[5])
  engine.close()


def test_episodes_that_end_apart_compile_nothing_more_than_a_whole_batch():
  """All episodes' rows are views, some episodes' rows are copies and one
  episode's row is contiguous: numba types each apart, and a batch must pass
  them as one type, or a training run compiles its formulas twice."""
  engine = batched.BatchedWalk('rough_walk', {'time_limit': 0.03}, nthread=1)
  rest = np.zeros(engine.action_spec().shape)  # The pure CPG.
  engine.reset([0, 1])
  while len(engine.running):  # Every episode at every step.
    engine.step(np.stack([rest] * len(engine.running)))
  formulas = (batched._cpg_joint_targets, transition._step_arrays)
  compiled = [list(formula.signatures) for formula in formulas]
  engine.reset([0, 1, 2])
  engine.step(np.stack([rest] * 3))
  engine.reset([3], ids=[1])  # Episode 1 starts again; 0 and 2 end first.
  while len(engine.running):  # Two episodes' rows, then one's.
    engine.step(np.stack([rest] * len(engine.running)))
  assert engine.steps.tolist() == [3, 3, 3]
  assert [list(formula.signatures) for formula in formulas] == compiled
  engine.close()
