"""Test helper: the batched engine walked beside the Composer environment."""

import numpy as np

from hexapod_suite import batched
from hexapod_suite import suite


def walk_both(task: str, task_kwargs: dict, seeds, actions: np.ndarray):
  """Walks `seeds` on the batched engine with `actions` (steps, n, A), then
  each seed in its own Composer environment, asserting every observation
  and reward equal; returns (engine, [each seed's environment])."""
  engine = batched.BatchedWalk(task, task_kwargs, nthread=1)
  first, steps = engine.reset(seeds), []
  while len(engine.running):
    steps.append(engine.step(actions[len(steps), engine.running]))
  envs = []
  for i, seed in enumerate(seeds):
    env = suite.load(
        'hexapod', task, task_kwargs=dict(task_kwargs, random=seed)
    )
    for key, value in env.reset().observation.items():
      np.testing.assert_array_equal(first[key][i], value, err_msg=key)
    for k, result in enumerate(steps):
      if i not in result.ids:
        break
      row = list(result.ids).index(i)
      time_step = env.step(actions[k, i])
      for key, value in time_step.observation.items():
        np.testing.assert_array_equal(
            result.observation[key][row], value, err_msg=f'{key}, step {k}'
        )
      assert result.reward[row] == time_step.reward
    envs.append(env)
  return engine, envs
