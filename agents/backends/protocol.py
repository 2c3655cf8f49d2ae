"""Where jobs run: the `Backend` protocol, and the backend a name chooses.

A job list (ARS's `rollouts.RolloutSpec`s, an evaluation's
`episodes.EpisodeJob`s) goes to `backend.run(jobs, function)`, which returns
`function(job)` for each, in order, whatever ran them: worker processes on
this machine (`local`), Ray actors on a cluster (`ray_actors`), or worker
processes that walk many episodes together on the batched engine (`lanes`).
A worker that dies is replaced and its jobs redone, at most `MAX_ATTEMPTS`
times each.
"""

import math
import numbers
from typing import Any, Callable, Optional, Protocol, Sequence

# A job whose worker dies this many times stops the run: it is not the
# worker but the job (or the machine) that is broken.
MAX_ATTEMPTS = 3
BACKENDS = ('local', 'ray', 'batched')
_ERR_GIVE_UP = ('A job killed its worker {attempts} times ({job}); '
                'giving up.')


class Backend(Protocol):
  """What runs jobs."""

  restarts: int  # Workers started again after one died.

  def run(self, jobs: Sequence[Any], function: Callable,
          progress: Optional[Callable[[int, int], None]] = None) -> list:
    """`function(job)` for every job, in order; `progress(done, total)` as
    results arrive."""

  def worker_pids(self) -> list[int]:
    """The processes that run the jobs."""

  def close(self) -> None:
    """Stops the workers."""


def count_attempt(attempts: list[int], index: int, job) -> None:
  """Counts one more try of job `index`; gives up after MAX_ATTEMPTS."""
  attempts[index] += 1
  if attempts[index] > MAX_ATTEMPTS:
    raise RuntimeError(_ERR_GIVE_UP.format(attempts=MAX_ATTEMPTS,
                                           job=job.describe()))


def report(progress: Optional[Callable[[int, int], None]], done: int,
           total: int) -> None:
  if progress is not None:
    progress(done, total)


def make_backend(name: str, num_workers: int,
                 ray_address: Optional[str] = None,
                 job_timeout_s: Optional[float] = None) -> Backend:
  """'local' processes, 'ray' actors, or 'batched': the episodes of a job
  list walked together, one `mujoco.batch.Batch` per worker process.

  job_timeout_s: how long the workers may return nothing before they count
  as hung and are replaced (None: `local.JOB_TIMEOUT_S`).
  """
  # Imported here: each backend module builds on this one.
  # pylint: disable=g-import-not-at-top
  from agents.backends import local
  timeout = local.JOB_TIMEOUT_S if job_timeout_s is None else job_timeout_s
  if not (isinstance(timeout, numbers.Real) and math.isfinite(timeout)
          and timeout > 0):
    raise ValueError('job_timeout_s must be a finite number of seconds '
                     f'above 0, got {job_timeout_s!r}.')
  if name == 'local':
    return local.LocalBackend(num_workers, timeout)
  if name == 'ray':
    from agents.backends import ray_actors
    return ray_actors.RayBackend(num_workers, ray_address, timeout)
  if name == 'batched':
    from agents.backends import lanes
    return lanes.BatchedBackend(num_workers, timeout)
  raise ValueError(f'Unknown backend {name!r}; valid: {list(BACKENDS)}.')
