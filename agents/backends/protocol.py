"""Where jobs run: the `Job` and `Backend` protocols.

A job knows how to compute its result (`job.run()`, in whatever process runs
it) and how to name itself in an error. A job list (ARS's
`rollouts.RolloutSpec`s, an evaluation's `episodes.EpisodeJob`s) goes to
`backend.run(jobs)`, which returns `job.run()` of each, in order, whatever
ran them: worker processes on this machine (`local`), Ray actors on a
cluster (`ray_actors`), or worker processes that walk many jobs together on
the batched engine (`lanes`). A worker that dies is replaced and its jobs
redone, at most `MAX_ATTEMPTS` times each.
"""

from typing import Any, Callable, Optional, Protocol, Sequence

# A job whose worker dies this many times stops the run: it is not the
# worker but the job (or the machine) that is broken.
MAX_ATTEMPTS = 3
# A backend that returns no result for this long holds a worker that hangs:
# it is replaced and the jobs not yet returned run again, s. The longest
# job, a lane of 32 evaluation episodes of 5000 steps, takes ~15 s, and a
# worker's first one adds ~20 s of compiling on a fresh install.
JOB_TIMEOUT_S = 300.0
_ERR_GIVE_UP = 'A job killed its worker {attempts} times ({job}); ' 'giving up.'


class Job(Protocol):
  """A unit of work a backend sends to a worker (picklable)."""

  def run(self) -> Any:
    """The job's result, computed in this process."""

  def describe(self) -> str:
    """The job in a few words, for an error message."""


class Backend(Protocol):
  """What runs jobs."""

  restarts: int  # Workers started again after one died.

  def run(
      self,
      jobs: Sequence[Job],
      progress: Optional[Callable[[int, int], None]] = None,
  ) -> list:
    """`job.run()` for every job, in order; `progress(done, total)` as
    results arrive."""

  def worker_pids(self) -> list[int]:
    """The processes that run the jobs."""

  def close(self) -> None:
    """Stops the workers."""


def count_attempt(attempts: list[int], index: int, job: Job) -> None:
  """Counts one more try of job `index`; gives up after MAX_ATTEMPTS."""
  attempts[index] += 1
  if attempts[index] > MAX_ATTEMPTS:
    raise RuntimeError(
        _ERR_GIVE_UP.format(attempts=MAX_ATTEMPTS, job=job.describe())
    )


def report(
    progress: Optional[Callable[[int, int], None]], done: int, total: int
) -> None:
  if progress is not None:
    progress(done, total)
