"""Episodes of a controller, measured from the simulator state.

A controller is a linear policy; the pure CPG gait is the zero policy of the
RL-CPG action space (`pure_cpg`). Figures come through `agents.metrics`.
"""

import collections
import dataclasses
import time
from typing import Mapping, Optional

import dm_env
import numpy as np

from agents import metrics
from agents import policies
from hexapod_suite import cpg
from hexapod_suite import rewards
from hexapod_suite import suite
from hexapod_suite import tasks

_SETTLE_STEPS = 100  # Contacts of the first second are left out of the duty.

SUMMARY_COLUMNS = (
    ('controller', 'controller', ''),
    ('task', 'task', ''),
    ('gait', 'gait', ''),
    ('d_y m', 'forward_m', '.3f'),
    ('speed m/s', 'speed_m_s', '.3f'),
    ('duty', 'duty_factor', '.3f'),
    ('duty expected', 'duty_factor_expected', '.3f'),
    ('mean |d_x| m', 'mean_abs_lateral_m', '.3f'),
    ('|d_x|/d_y', 'drift_ratio', '.3f'),
    ('max |heading| rad', 'max_abs_heading_rad', '.3f'),
    ('mean |roll| rad', 'mean_abs_roll_rad', '.4f'),
    ('mean |pitch| rad', 'mean_abs_pitch_rad', '.4f'),
    ('failures', lambda r: f"{r['failures']}/{r['episodes']}", ''),
    ('ends', lambda r: str(r['terminations']), ''),
)


def pure_cpg(task: str, gait: str,
             task_kwargs: Mapping[str, object] = ()) -> policies.LinearPolicy:
  """The paper's CPG baseline: zero weights on the RL-CPG action space."""
  env = suite.load(suite.DOMAIN, task,
                   task_kwargs={**dict(task_kwargs), 'gait': gait})
  policy = policies.new_policy(env, task, 'cpg', gait, task_kwargs)
  policy.metadata = {'name': 'cpg'}
  env.close()
  return policy


def controller(name_or_path: str, task: str, gait: str,
               task_kwargs: Mapping[str, object] = ()
               ) -> policies.LinearPolicy:
  """The pure CPG ('cpg') of `gait` or a trained policy, acting on `task`
  with `task_kwargs` (whatever it was trained on).

  A trained policy keeps the gait it was trained with. ValueError if there
  is no such policy or it does not fit the task.
  """
  if name_or_path == 'cpg':
    return pure_cpg(task, gait, task_kwargs)
  policy = dataclasses.replace(
      policies.load(name_or_path), task=task,
      task_kwargs=policies.task_kwargs_tuple(task_kwargs))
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


def episode_length(steps: int) -> int:
  """The task's step limit for a measured walk of `steps`: the suite's
  default episode, or longer; a shorter walk ends by its step budget."""
  return max(steps, tasks.EPISODE_STEPS)


def walk_environment(policy: policies.LinearPolicy, seed: int,
                     steps: int) -> dm_env.Environment:
  """`policy`'s environment on terrain `seed`, for a walk of `steps`."""
  return policy.make_environment(
      random=seed,
      time_limit=episode_length(steps) * tasks.CONTROL_TIMESTEP)


def record_episode(policy: policies.LinearPolicy, seed: int, steps: int,
                   difficulty: Optional[float] = None) -> Trajectory:
  """One episode of `policy` on terrain `seed`, at most `steps` long, at
  terrain difficulty `difficulty` (None: the task's own).

  The terrain and the start pose depend on `seed` (and the difficulty) only,
  so every controller given the same seed walks the same ground from the
  same place.
  """
  env = walk_environment(policy, seed, steps)
  env.task.arena.difficulty = difficulty
  time_step = env.reset()
  torso = env.physics.bind(env.task.walker.root_body)
  positions, attitudes, contacts, power = [np.array(torso.xpos)], [], [], []
  terms = dict.fromkeys(rewards.TERM_NAMES, 0.0)
  total_reward = 0.0
  start = time.perf_counter()
  while not time_step.last() and len(power) < steps:
    time_step = env.step(policy(time_step))
    total_reward += time_step.reward
    step_terms = env.task.reward_terms
    for name, value in step_terms.items():
      terms[name] += value
    observation = time_step.observation
    positions.append(np.array(torso.xpos))
    attitudes.append(observation['walker/attitude'])
    contacts.append(observation['walker/foot_contacts'])
    power.append(-step_terms['energy'])  # Eq. 10 is the joints' power.
  elapsed = time.perf_counter() - start
  trajectory = Trajectory(
      positions=np.array(positions), attitudes=np.array(attitudes),
      contacts=np.array(contacts), power=np.array(power),
      reward_terms=terms, total_reward=total_reward,
      termination=env.task.termination_reason or 'step budget',
      failed=env.task.termination.is_failure,
      control_timestep=env.control_timestep(),
      mass=float(torso.subtreemass), elapsed=elapsed)
  env.close()
  return trajectory


def measure_episode(policy: policies.LinearPolicy, seed: int,
                    steps: int) -> dict:
  """The figures of `record_episode`'s walk, the return, the mean of every
  reward term and the control steps per second."""
  episode = record_episode(policy, seed, steps)
  positions, attitudes = episode.positions, episode.attitudes
  seconds = episode.steps * episode.control_timestep
  sway = metrics.mean_absolute(attitudes)
  return {
      'controller': policy.metadata.get('name', policy.action_space),
      'task': policy.task, 'gait': policy.gait, 'seed': seed,
      'steps': episode.steps,
      'termination': episode.termination,
      'failed': episode.failed,
      'return': episode.total_reward,
      'mean_reward_terms': {name: value / episode.steps
                            for name, value in episode.reward_terms.items()},
      'control_steps_per_second': episode.steps / episode.elapsed,
      'forward_m': metrics.forward_distance(positions),
      'lateral_m': metrics.lateral_offset(positions),
      'speed_m_s': metrics.forward_distance(positions) / seconds,
      'final_heading_rad': float(attitudes[-1, 2]),
      'max_abs_heading_rad': float(np.abs(attitudes[:, 2]).max()),
      'mean_abs_roll_rad': float(sway[0]),
      'mean_abs_pitch_rad': float(sway[1]),
      'duty_factor': metrics.duty_factor(episode.contacts[
          min(_SETTLE_STEPS, episode.steps // 2):]),
  }


def summarise(episodes: list[dict]) -> list[dict]:
  """One row per (controller, task, gait): means over seeds, failures."""
  groups = collections.defaultdict(list)
  for episode in episodes:
    groups[episode['controller'], episode['task'],
           episode['gait']].append(episode)
  rows = []
  for (controller, task, gait), group in sorted(groups.items()):
    def mean(key):
      return float(np.mean([e[key] for e in group]))
    rows.append({
        'controller': controller, 'task': task, 'gait': gait,
        'episodes': len(group),
        'forward_m': mean('forward_m'),
        'speed_m_s': mean('speed_m_s'),
        'duty_factor': mean('duty_factor'),
        'duty_factor_expected': cpg.GAITS[gait].duty_factor,
        'mean_abs_lateral_m': float(np.mean([abs(e['lateral_m'])
                                             for e in group])),
        'drift_ratio': float(np.mean([abs(e['lateral_m']) / max(
            abs(e['forward_m']), 1e-9) for e in group])),
        'max_abs_heading_rad': float(max(e['max_abs_heading_rad']
                                         for e in group)),
        'mean_abs_roll_rad': mean('mean_abs_roll_rad'),
        'mean_abs_pitch_rad': mean('mean_abs_pitch_rad'),
        'failures': sum(e['failed'] for e in group),
        'terminations': dict(collections.Counter(
            e['termination'] for e in group)),
    })
  return rows


# Per-episode figures: what results.csv holds for every controller x terrain.
EPISODE_COLUMNS = ('controller', 'terrain', 'seed', 'steps', 'termination',
                   'died', 'd_y', 'd_x', 'abs_d_x', 'mean_abs_roll',
                   'mean_abs_pitch', 'energy_j', 'cost_of_transport',
                   'return')


@dataclasses.dataclass(frozen=True)
class EpisodeJob:
  """One controller on one terrain, for a rollout backend (`run_episode`)."""
  controller: str
  policy: policies.LinearPolicy
  terrain: int  # Index among the evaluation's terrains.
  seed: int
  steps: int
  difficulty: Optional[float] = None  # Of the terrain; None: the task's.

  def describe(self) -> str:
    return (f'{self.controller} on terrain {self.terrain} (seed {self.seed}, '
            f'difficulty {self.difficulty})')


@dataclasses.dataclass
class EpisodeResult:
  row: dict  # The EPISODE_COLUMNS of this episode.
  attitudes: np.ndarray  # (T, 2) roll and pitch, float32, for the figures.


def run_episode(job: EpisodeJob) -> EpisodeResult:
  """Walks `job` in this process and measures it."""
  return measure(job, record_episode(job.policy, job.seed, job.steps,
                                     job.difficulty))


def measure(job: EpisodeJob,
            trajectory: Trajectory) -> EpisodeResult:
  """The figures of `job`'s walk, from its trajectory."""
  positions = trajectory.positions
  sway = metrics.mean_absolute(trajectory.attitudes)
  work = metrics.energy(trajectory.power, trajectory.control_timestep)
  row = {
      'controller': job.controller, 'terrain': job.terrain, 'seed': job.seed,
      'steps': trajectory.steps, 'termination': trajectory.termination,
      'died': trajectory.failed,
      'd_y': metrics.forward_distance(positions),
      'd_x': metrics.lateral_offset(positions),
      'abs_d_x': abs(metrics.lateral_offset(positions)),
      'mean_abs_roll': float(sway[0]), 'mean_abs_pitch': float(sway[1]),
      'energy_j': work,
      'cost_of_transport': metrics.cost_of_transport(
          work, trajectory.mass, metrics.horizontal_displacement(positions)),
      'return': trajectory.total_reward,
  }
  return EpisodeResult(row=row, attitudes=np.asarray(
      trajectory.attitudes[:, :2], dtype=np.float32))
