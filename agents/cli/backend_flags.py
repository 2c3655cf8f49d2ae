"""The flags that choose where rollouts and episodes run, shared by `train`
and `evaluate`.

Defined on import; import it only from a binary (absl flags are global).
"""

import os
from typing import Sequence

from absl import flags

from agents.backends import factory
from agents.cli import finite_flags
from hexapod_suite import compile_ahead

NUM_WORKERS = flags.DEFINE_integer(
    'num_workers',
    os.cpu_count(),
    'Worker processes, or Ray actors.',
    lower_bound=1,
)
BACKEND = flags.DEFINE_enum(
    'backend',
    'batched',
    list(factory.BACKENDS),
    'batched: the episodes walked together, one mujoco.batch.Batch per '
    'worker process (the fastest here); local: one Composer environment per '
    'worker process; ray: Ray actors, for a cluster. All give the same '
    'numbers.',
)
RAY_ADDRESS = flags.DEFINE_string(
    'ray_address', None, 'Ray cluster address (with --backend=ray).'
)
JOB_TIMEOUT = finite_flags.define(
    'job_timeout',
    None,
    'Seconds the workers (processes or Ray actors) may '
    'return no result before they count as hung and their jobs run again '
    '(default 300).',
    lower_bound=1,
)


def make_backend():
  """The backend the flags choose."""
  return factory.make_backend(
      BACKEND.value, NUM_WORKERS.value, RAY_ADDRESS.value, JOB_TIMEOUT.value
  )


def compile_ahead_of_workers(
    action_spaces: Sequence[str] = tuple(compile_ahead.BATCHED_SHARES),
) -> None:
  """Fills the compile cache for the episodes of `action_spaces` (default:
  every one) that the chosen backend walks, on every core, where it lacks
  them (`hexapod_suite.compile_ahead`): otherwise every worker would compile
  the same formulas at its first episode. Ray's actors compile on their own
  machines."""
  if BACKEND.value == 'batched':
    shares = [
        share
        for space in action_spaces
        for share in compile_ahead.BATCHED_SHARES[space]
    ]
  elif BACKEND.value == 'local':
    shares = ['composer_steps']
  else:
    return
  compile_ahead.compile_ahead(list(dict.fromkeys(shares)))
