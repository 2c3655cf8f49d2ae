"""The backend a name chooses (`--backend`)."""

import math
import numbers
from typing import Optional

from agents.backends import lanes
from agents.backends import local
from agents.backends import protocol
from agents.backends import ray_actors

BACKENDS = ('local', 'ray', 'batched')


def make_backend(
    name: str,
    num_workers: int,
    ray_address: Optional[str] = None,
    job_timeout_s: Optional[float] = None,
) -> protocol.Backend:
  """'local' processes, 'ray' actors, or 'batched': the episodes of a job
  list walked together, one `mujoco.batch.Batch` per worker process.

  job_timeout_s: how long the workers may return nothing before they count
  as hung and are replaced (None: `protocol.JOB_TIMEOUT_S`).
  """
  timeout = protocol.JOB_TIMEOUT_S if job_timeout_s is None else job_timeout_s
  if not (
      isinstance(timeout, numbers.Real)
      and math.isfinite(timeout)
      and timeout > 0
  ):
    raise ValueError(
        'job_timeout_s must be a finite number of seconds '
        f'above 0, got {job_timeout_s!r}.'
    )
  if name == 'local':
    return local.LocalBackend(num_workers, timeout)
  if name == 'ray':
    return ray_actors.RayBackend(num_workers, ray_address, timeout)
  if name == 'batched':
    return lanes.BatchedBackend(num_workers, timeout)
  raise ValueError(f'Unknown backend {name!r}; valid: {list(BACKENDS)}.')
