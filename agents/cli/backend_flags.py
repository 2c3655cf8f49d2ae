"""The flags that choose where rollouts and episodes run, shared by `train`
and `evaluate`.

Defined on import; import it only from a binary (absl flags are global).
"""

import os

from absl import flags

from agents.backends import factory
from agents.cli import finite_flags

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
