"""A fingerprint of whole trajectories, to show that a change moved no bit.

`episode_hash` steps one episode of a task with actions drawn from a seeded
`RandomState` and hashes every observation, reward and reward term, in the
Composer environment or in the batched engine. A refactor that keeps the
physics and every formula as they were leaves `CONFIGURATIONS`' hashes as
they were; the two engines give the same hash because they follow the same
trajectory bit for bit.
"""

import hashlib
from typing import Any, Mapping

import numpy as np

from hexapod_suite import batched
from hexapod_suite import suite

# (task, task keyword arguments): the paper's ground with the tripod's CPG
# action, the wave on it, and the joints on the ladder's mixed terrain.
CONFIGURATIONS = (
    ('rough_walk', {}),
    ('rough_walk', {'gait': 'wave'}),
    (
        'terrain_walk',
        {'action_space': 'joints', 'terrain': 'mixed', 'difficulty': 0.5},
    ),
)
STEPS = 300
ENGINES = ('composer', 'batched')
# CONFIGURATIONS' hashes (seed 0, STEPS) on the pinned MuJoCo, as every
# figure in docs/ was measured: another physics moves them
# (docs/decisions/pinned-physics.md).
RECORDED = (
    'c725cb445247ea5ada29a8ac49bc739cc15ced7082f77f77800a560df366ed26',
    '61295740c3a7775080b66b3946c09e8407720bbbb6ea0dd211ac2ca94f785c87',
    '24f2b6d26ddff4eb2546ffcbba3744695cddf6b14493e2266f6edffc1ec8262a',
)


def _actions(spec, steps: int, seed: int) -> np.ndarray:
  """Uniform actions within half the spec's range about its middle: large
  enough to move every joint, small enough to keep the episode going."""
  low, high = spec.minimum, spec.maximum
  middle, half = (high + low) / 2, (high - low) / 4
  return middle + half * np.random.RandomState(seed).uniform(
      -1, 1, (steps,) + spec.shape
  )


def _update(
    digest,
    observation: Mapping[str, np.ndarray],
    reward,
    terms: Mapping[str, Any],
) -> None:
  for key in sorted(observation):
    digest.update(key.encode())
    digest.update(np.ascontiguousarray(observation[key], np.float64).tobytes())
  digest.update(np.float64(reward).tobytes())
  for name in sorted(terms):
    digest.update(name.encode())
    digest.update(np.float64(terms[name]).tobytes())


def episode_hash(
    task: str,
    task_kwargs: Mapping[str, Any],
    engine: str,
    steps: int = STEPS,
    seed: int = 0,
) -> str:
  """SHA-256 of `steps` control steps of the episode of terrain `seed`.

  Stops early where the episode ends; the hash covers the steps taken and
  how many there were.
  """
  digest = hashlib.sha256()
  if engine == 'composer':
    env = suite.load(
        suite.DOMAIN, task, task_kwargs={**task_kwargs, 'random': seed}
    )
    actions = _actions(env.action_spec(), steps, seed)
    env.reset()
    taken = 0
    for action in actions:
      timestep = env.step(action)
      taken += 1
      _update(
          digest, timestep.observation, timestep.reward, env.task.reward_terms
      )
      if timestep.last():
        break
    env.close()
  elif engine == 'batched':
    walk = batched.BatchedWalk(task, task_kwargs, nthread=1)
    actions = _actions(walk.action_spec(), steps, seed)
    walk.reset([seed])
    taken = 0
    for action in actions:
      step = walk.step(action[None])
      taken += 1
      _update(
          digest,
          {k: v[0] for k, v in step.observation.items()},
          step.reward[0],
          {k: v[0] for k, v in step.terms.items()},
      )
      if len(walk.running) == 0:
        break
    walk.close()
  else:
    raise ValueError(f'Unknown engine {engine!r}; valid: {ENGINES}')
  digest.update(np.int64(taken).tobytes())
  return digest.hexdigest()
