"""The engines' step formulas compiled before the first step, on every core.

On an empty compile cache (a fresh install, an edited formula) the first
step of the batched CPG engine compiles for about 35 s of one core, and each
worker of a training run compiles the same code at the same moment. Here the
step is split into shares that compile independently (`SHARES`: the CPG's
joint targets, the step's transition, the Composer step), each walked in a
process of its own that only fills the cache (`compiled`'s folders), and
the caller goes on once all have: its workers then load what they need.

A share that has compiled leaves a stamp in the cache folder of the current
sources, so later processes skip it; an edit of any formula's module names a
new folder, without stamps.
"""

import multiprocessing
import os
from typing import Callable, Optional, Sequence

import numpy as np

from hexapod_suite import atomic_files
from hexapod_suite import batched
from hexapod_suite import compiled
from hexapod_suite import kinematics
from hexapod_suite import suite

_TASK = 'rough_walk'
_STAMP_PREFIX = 'compiled-ahead-'


def _batched_cpg_targets() -> None:
  """`batched._cpg_joint_targets`, the longest compile of all."""
  engine = batched.BatchedWalk(_TASK, {'action_space': 'cpg'}, nthread=1)
  engine.reset([0])
  engine.joint_targets(np.zeros((1,) + engine.action_spec().shape))
  engine.close()


def _batched_step() -> None:
  """The batched step without the CPG: the transition's observation,
  reward terms and termination, with the joint-space engine's targets."""
  engine = batched.BatchedWalk(_TASK, {'action_space': 'joints'}, nthread=1)
  engine.reset([0])
  engine.step(engine.standing_joint_angles[None])
  engine.close()


def _composer_steps() -> None:
  """The Composer task's step (one robot's shapes), with either action."""
  for action_space in ('cpg', 'joints'):
    env = suite.load(
        suite.DOMAIN, _TASK, task_kwargs={'action_space': action_space}
    )
    env.reset()
    env.step(np.zeros(env.action_spec().shape))
    env.close()


# Each share's compiles are disjoint from the others' but for a few small
# formulas, so that the shares' processes do not compile the same code.
SHARES: dict[str, Callable[[], None]] = {
    'batched_cpg_targets': _batched_cpg_targets,
    'batched_step': _batched_step,
    'composer_steps': _composer_steps,
}
# What a batched engine's episodes need, per action space.
BATCHED_SHARES = {
    'cpg': ('batched_cpg_targets', 'batched_step'),
    'joints': ('batched_step',),
}


def _stamp(share: str) -> Optional[str]:
  """The path of `share`'s stamp, or None when nothing is compiled (numba's
  NUMBA_DISABLE_JIT) or the cache cannot be written."""
  # Every formula of the package has its code in the same folder.
  folder = compiled.cache_folder(kinematics.inverse_kinematics)
  if folder is None or not os.access(folder, os.W_OK):
    return None
  return os.path.join(folder, _STAMP_PREFIX + share)


def missing(shares: Sequence[str]) -> tuple[str, ...]:
  """The shares of `shares` the cache of the current sources lacks."""
  for share in shares:
    if share not in SHARES:
      raise ValueError(f'No share {share!r}; the shares: {sorted(SHARES)}.')
  return tuple(
      share
      for share in shares
      if (path := _stamp(share)) is not None and not os.path.exists(path)
  )


def _compile(share: str) -> None:
  SHARES[share]()
  path = _stamp(share)
  if path is not None:
    try:
      with atomic_files.atomic_path(path) as temporary:
        with open(temporary, 'w') as f:
          f.write(share + '\n')
    except atomic_files.WriteFailed:
      pass  # The next process compiles this share ahead again.


def compile_ahead(
    shares: Sequence[str], processes: Optional[int] = None
) -> tuple[str, ...]:
  """Compiles the shares the cache lacks, each in a fresh process, at most
  `processes` at once (every core); returns the shares it compiled.

  A share that fails raises here, as the same step would in the caller.
  """
  todo = missing(shares)
  if not todo:
    return ()
  count = min(processes or os.cpu_count() or 1, len(todo))
  # Fresh interpreters: a fork would copy whatever the caller holds.
  with multiprocessing.get_context('spawn').Pool(count) as pool:
    pool.map(_compile, todo, chunksize=1)
  return todo
