"""Episodes of a controller, measured from the simulator state.

A controller is a linear policy; the pure CPG gait is the zero policy of the
RL-CPG action space (`pure_cpg`). Its episodes are walked by the one driver
(`driver.walk`) and recorded step by step (`record_episodes`); `measure`
turns a recording into one row of figures (`metrics`), the same for Table 2,
the sweeps and the walk report.
"""

import dataclasses
import time
from typing import Callable, Mapping, Optional, Sequence

import numpy as np

from agents.ars import driver
from agents.ars import policies
from agents.measuring import metrics
from hexapod_suite import rewards
from hexapod_suite import suite

_SETTLE_STEPS = 100  # Contacts of the first second are left out of the duty.
_NONE = int(rewards.Termination.NONE)


def pure_cpg(
    task: str, gait: str, task_kwargs: Mapping[str, object] = ()
) -> policies.LinearPolicy:
  """The paper's CPG baseline: zero weights on the RL-CPG action space."""
  env = suite.load(
      suite.DOMAIN, task, task_kwargs={**dict(task_kwargs), 'gait': gait}
  )
  policy = policies.new_policy(env, task, 'cpg', gait, task_kwargs)
  policy.metadata = {'name': 'cpg'}
  env.close()
  return policy


def controller(
    name_or_path: str,
    task: str,
    gait: str,
    task_kwargs: Mapping[str, object] = (),
    load: Callable[[str], policies.LinearPolicy] = policies.load,
) -> policies.LinearPolicy:
  """The pure CPG ('cpg') of `gait` or a trained policy (read by `load`),
  acting on `task` with `task_kwargs` (whatever it was trained on).

  A trained policy keeps the gait it was trained with, and its own task
  keywords (`policies.own_task_kwargs`: the damage reflex). ValueError if
  there is no such policy or it does not fit the task.
  """
  if name_or_path == 'cpg':
    return pure_cpg(task, gait, task_kwargs)
  trained = load(name_or_path)
  policy = dataclasses.replace(
      trained,
      task=task,
      task_kwargs=policies.task_kwargs_tuple(
          {**dict(task_kwargs), **policies.own_task_kwargs(trained)}
      ),
  )
  policy.make_environment().close()  # Checks observation and action.
  policy.metadata = dict(policy.metadata, name=name_or_path)
  return policy


@dataclasses.dataclass
class Trajectory:
  """One episode step by step, read from the simulator.

  Attributes:
    positions: (T + 1, 3) torso position in the world, the start first, m.
    attitudes: (T, 3) roll, pitch and heading after each step, rad.
    contacts: (T, 6) foot contacts after each step.
    power: (T,) mechanical power of the 18 joints in each step, W.
    reward_terms: each unweighted reward term summed over the episode.
    total_reward: the return.
    termination: why it ended ('step budget' if it ran out of steps).
    failed: whether it ended early by a failure.
    control_timestep: s per step.
    mass: the robot's mass, kg.
    elapsed: wall-clock seconds of the steps.
  """

  positions: np.ndarray
  attitudes: np.ndarray
  contacts: np.ndarray
  power: np.ndarray
  reward_terms: dict[str, float]
  total_reward: float
  termination: str
  failed: bool
  control_timestep: float
  mass: float
  elapsed: float

  @property
  def steps(self) -> int:
    return len(self.power)


def record_episodes(
    engine,
    policy: policies.LinearPolicy,
    seeds: Sequence[int],
    steps: int,
    difficulties: Optional[Sequence[Optional[float]]] = None,
    observer: Optional[driver.Observer] = None,
) -> list[Trajectory]:
  """The episodes of `policy` on terrains `seeds` (at terrain difficulties
  `difficulties`; None: the task's own), each at most `steps` long, walked
  together by `engine` (batched, or a `driver.ComposerEngine` for one).

  The terrain and the start pose depend on the seed (and the difficulty)
  only, so every controller given the same seed walks the same ground from
  the same place. `engine` runs `policy`'s task, action space and gait with
  an episode length of `driver.episode_length(steps)`. `observer` sees the
  steps too, after they are recorded.
  """
  start = time.perf_counter()
  n = len(seeds)
  observation = engine.reset(seeds, difficulties)
  # Rows are steps, columns episodes.
  positions = np.empty((steps + 1, n, 3))
  positions[0] = engine.torso_positions
  attitudes = np.empty((steps, n, 3))
  contacts = np.empty((steps, n, observation['walker/foot_contacts'].shape[1]))
  power = np.empty((steps, n))

  class Record(driver.Observer):

    def before_step(self, ids, observations):
      if observer is not None:
        observer.before_step(ids, observations)

    def after_step(self, ids, actions, result):
      if len(ids):
        step = engine.steps[ids]
        seen = result.observation
        positions[step, ids] = engine.torso_positions[ids]
        attitudes[step - 1, ids] = seen['walker/attitude']
        contacts[step - 1, ids] = seen['walker/foot_contacts']
        power[step - 1, ids] = -result.terms['energy']  # Eq. 10: the power.
      if observer is not None:
        observer.after_step(ids, actions, result)

  total, terms = driver.walk(
      engine,
      policy,
      [policy.weights] * n,
      observation,
      max_steps=steps,
      observer=Record(),
  )
  elapsed = time.perf_counter() - start
  failed = engine.failed
  all_steps = max(int(engine.steps.sum()), 1)
  trajectories = []
  for i in range(n):
    taken = int(engine.steps[i])
    trajectories.append(
        Trajectory(
            positions=positions[: taken + 1, i].copy(),
            attitudes=attitudes[:taken, i].copy(),
            contacts=contacts[:taken, i].copy(),
            power=power[:taken, i].copy(),
            reward_terms={
                name: float(terms[name][i]) for name in rewards.TERM_NAMES
            },
            total_reward=float(total[i]),
            termination=(
                rewards.Termination(int(engine.termination[i])).name.lower()
                if engine.termination[i] != _NONE
                else 'step budget'
            ),
            failed=bool(failed[i]),
            control_timestep=engine.control_timestep,
            mass=engine.mass,
            elapsed=elapsed * taken / all_steps,
        )
    )
  return trajectories


def record_episode(
    policy: policies.LinearPolicy,
    seed: int,
    steps: int,
    difficulty: Optional[float] = None,
) -> Trajectory:
  """`record_episodes` of one seed, in a Composer environment."""
  env = driver.walk_environment(policy, seed, steps)
  (trajectory,) = record_episodes(
      driver.ComposerEngine(env), policy, [seed], steps, [difficulty]
  )
  env.close()
  return trajectory


# Per-episode figures: what results.csv holds for every controller x terrain.
EPISODE_COLUMNS = (
    'controller',
    'terrain',
    'seed',
    'steps',
    'termination',
    'died',
    'd_y',
    'd_x',
    'abs_d_x',
    'mean_abs_roll',
    'mean_abs_pitch',
    'energy_j',
    'cost_of_transport',
    'return',
    'speed',
    'max_abs_heading',
    'duty_factor',
)


@dataclasses.dataclass(frozen=True)
class EpisodeJob:
  """One controller on one terrain, for a backend (`protocol.Job`, and
  `lanes.Walkable` with the others of its controller)."""

  controller: str
  policy: policies.LinearPolicy
  terrain: int  # Index among the evaluation's terrains.
  seed: int
  steps: int
  difficulty: Optional[float] = None  # Of the terrain; None: the task's.

  def describe(self) -> str:
    return (
        f'{self.controller} on terrain {self.terrain} (seed {self.seed}, '
        f'difficulty {self.difficulty})'
    )

  def run(self) -> 'EpisodeResult':
    return run_episode(self)

  def lane_key(self) -> tuple:
    return (
        driver.engine_key(self.policy, driver.episode_length(self.steps)),
        self.controller,
        self.steps,
    )

  @classmethod
  def walk_together(cls, jobs: Sequence['EpisodeJob']) -> list['EpisodeResult']:
    """The results of `jobs` of one controller and step budget, walked on
    one batched engine."""
    first = jobs[0]
    engine = driver.batched_engine(
        first.policy, driver.episode_length(first.steps)
    )
    trajectories = record_episodes(
        engine,
        first.policy,
        [job.seed for job in jobs],
        first.steps,
        [job.difficulty for job in jobs],
    )
    return [
        measure(job, trajectory) for job, trajectory in zip(jobs, trajectories)
    ]


@dataclasses.dataclass
class EpisodeResult:
  row: dict  # The EPISODE_COLUMNS of this episode.
  attitudes: np.ndarray  # (T, 2) roll and pitch, float32, for the figures.


def run_episode(job: EpisodeJob) -> EpisodeResult:
  """Walks `job` in this process and measures it."""
  return measure(
      job, record_episode(job.policy, job.seed, job.steps, job.difficulty)
  )


def measure(job: EpisodeJob, trajectory: Trajectory) -> EpisodeResult:
  """The figures of `job`'s walk, from its trajectory."""
  positions = trajectory.positions
  sway = metrics.mean_absolute(trajectory.attitudes)
  work = metrics.energy(trajectory.power, trajectory.control_timestep)
  row = {
      'controller': job.controller,
      'terrain': job.terrain,
      'seed': job.seed,
      'steps': trajectory.steps,
      'termination': trajectory.termination,
      'died': trajectory.failed,
      'd_y': metrics.forward_distance(positions),
      'd_x': metrics.lateral_offset(positions),
      'abs_d_x': abs(metrics.lateral_offset(positions)),
      'mean_abs_roll': float(sway[0]),
      'mean_abs_pitch': float(sway[1]),
      'energy_j': work,
      'cost_of_transport': metrics.cost_of_transport(
          work, trajectory.mass, metrics.horizontal_displacement(positions)
      ),
      'return': trajectory.total_reward,
      'speed': metrics.forward_distance(positions)
      / max(trajectory.steps * trajectory.control_timestep, 1e-9),
      'max_abs_heading': float(
          np.abs(trajectory.attitudes[:, 2]).max(initial=0.0)
      ),
      'duty_factor': metrics.duty_factor(
          trajectory.contacts[min(_SETTLE_STEPS, trajectory.steps // 2) :]
      ),
  }
  return EpisodeResult(
      row=row,
      attitudes=np.asarray(trajectory.attitudes[:, :2], dtype=np.float32),
  )
