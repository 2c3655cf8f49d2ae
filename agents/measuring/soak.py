"""The soak test: many short episodes of random and adversarial actions on
every task, action space, gait and the hardest terrains, counting what broke.

Each episode cycles to the next setting (`SETTINGS`) and action kind
(`ACTION_KINDS`): uniform in the action space, +-1e6, alternating between the
two ends of the range, and NaN (which every environment must refuse with a
ValueError before stepping). It counts exceptions, non-finite observations
or rewards, MuJoCo's warnings, termination reasons, and this process's
resident memory after every 100 episodes. The vector environment's episodes
are rows of one `make_vec` batch per setting.
"""

import collections
import itertools
import os
import traceback
from typing import Optional

import numpy as np

from hexapod_suite import cpg
from hexapod_suite import suite
from hexapod_suite import terrain_families

ACTION_KINDS = ('uniform', 'huge', 'alternating', 'nan')
# (task, task keyword arguments): the paper's ground, flat ground, and every
# family of the ladder at its hardest.
TERRAINS = (('rough_walk', ()), ('flat_walk', ())) + tuple(
    ('terrain_walk', (('terrain', family), ('difficulty', 1.0)))
    for family in sorted(terrain_families.FAMILIES)
)
SETTINGS = tuple(
    itertools.product(TERRAINS, suite.ACTION_SPACES, sorted(cpg.GAITS))
)
_HUGE = 1e6


def _resident_mib() -> float:
  with open('/proc/self/statm') as f:
    return int(f.read().split()[1]) * os.sysconf('SC_PAGE_SIZE') / 2**20


def _action(kind: str, spec, step: int, rng: np.random.Generator):
  low = np.broadcast_to(spec.minimum, spec.shape)
  high = np.broadcast_to(spec.maximum, spec.shape)
  if kind == 'uniform':
    return rng.uniform(low, high)
  if kind == 'huge':
    return rng.choice([-_HUGE, _HUGE], size=spec.shape)
  if kind == 'alternating':
    return high if step % 2 else low
  return np.full(spec.shape, np.nan)


class Report:
  """What the soak has seen so far."""

  def __init__(self):
    self.episodes = 0
    self.steps = 0
    self.exceptions = []  # (setting, action kind, traceback's last line)
    self.non_finite = 0  # Steps with a non-finite observation or reward.
    self.nan_refused = 0
    self.nan_accepted = 0
    self.warnings = 0  # MuJoCo warnings raised during the episodes.
    self.terminations = collections.Counter()
    self.memory_mib = []  # Resident memory after every 100 episodes.
    # The largest readings of any step: how far from the divergence bounds
    # (`rewards.MAX_BODY_SPEED`, `rewards.MAX_JOINT_SPEED`) the robot goes.
    self.largest = dict.fromkeys(('body_speed', 'joint_speed', 'reward'), 0.0)

  def as_dict(self) -> dict:
    growth = np.diff(self.memory_mib) if len(self.memory_mib) > 1 else []
    return {
        'episodes': self.episodes,
        'steps': self.steps,
        'exceptions': len(self.exceptions),
        'exception_examples': self.exceptions[:5],
        'non_finite_steps': self.non_finite,
        'nan_actions_refused': self.nan_refused,
        'nan_actions_accepted': self.nan_accepted,
        'mujoco_warnings': self.warnings,
        'terminations': dict(self.terminations),
        'largest': dict(self.largest),
        'memory_mib_every_100_episodes': self.memory_mib,
        'memory_growth_mib_per_100_episodes': (
            float(np.median(growth)) if len(growth) else 0.0
        ),
    }


def _finite(time_step) -> bool:
  return np.isfinite(time_step.reward or 0.0) and all(
      np.isfinite(v).all() for v in time_step.observation.values()
  )


def _note_largest(report: Report, body_speed, joint_speed, reward) -> None:
  for name, value in (
      ('body_speed', body_speed),
      ('joint_speed', joint_speed),
      ('reward', reward),
  ):
    report.largest[name] = max(
        report.largest[name], float(np.max(np.abs(value), initial=0.0))
    )


def soak(
    episodes: int,
    steps: int,
    seed: int = 0,
    vector_envs: int = 4,
    report: Optional[Report] = None,
) -> Report:
  """Runs `episodes` episodes of at most `steps` control steps each."""
  report = report or Report()
  rng = np.random.default_rng(seed)
  environments = {}
  for episode in range(episodes):
    setting = SETTINGS[episode % len(SETTINGS)]
    # Every action kind in every window of episodes, every pair in time.
    kind = ACTION_KINDS[
        (episode + episode // len(SETTINGS)) % len(ACTION_KINDS)
    ]
    (task, task_kwargs), action_space, gait = setting
    try:
      if setting not in environments:
        environments[setting] = suite.load(
            suite.DOMAIN,
            task,
            task_kwargs={
                **dict(task_kwargs),
                'action_space': action_space,
                'gait': gait,
                'time_limit': steps * 0.01,
            },
        )
      env = environments[setting]
      env.random_state.seed(seed + episode)
      time_step = env.reset()
      physics = env.physics
      warnings_before = int(physics.data.warning.number.sum())
      spec = env.action_spec()
      for step in range(steps):
        action = _action(kind, spec, step, rng)
        if kind == 'nan':
          try:
            env.step(action)
            report.nan_accepted += 1
          except ValueError:
            report.nan_refused += 1
          action = _action('uniform', spec, step, rng)
        time_step = env.step(action)
        report.steps += 1
        report.non_finite += not _finite(time_step)
        observation = time_step.observation
        _note_largest(
            report,
            np.linalg.norm(observation['walker/linear_velocity']),
            observation['walker/joint_velocities'],
            time_step.reward,
        )
        if time_step.last():
          break
      report.warnings += int(physics.data.warning.number.sum()) - (
          warnings_before
      )
      report.terminations[env.task.termination_reason or 'step budget'] += 1
    except Exception:  # noqa: BLE001
      report.exceptions.append(
          (repr(setting), kind, traceback.format_exc().splitlines()[-1])
      )
    report.episodes += 1
    if report.episodes % 100 == 0:
      report.memory_mib.append(_resident_mib())
  for env in environments.values():
    env.close()
  if vector_envs:
    _soak_vector_env(vector_envs, steps, seed, rng, report)
  return report


def _soak_vector_env(
    num_envs: int,
    steps: int,
    seed: int,
    rng: np.random.Generator,
    report: Report,
) -> None:
  """Every terrain and action space on `make_vec`, its own checks included."""
  try:
    import gymnasium  # noqa: PLC0415

    from hexapod_suite import gym_envs  # noqa: PLC0415
  except ImportError:
    return
  names = {task: name for name, task in gym_envs.ENVIRONMENTS.items()}
  for (task, task_kwargs), action_space in itertools.product(
      TERRAINS, suite.ACTION_SPACES
  ):
    try:
      envs = gymnasium.make_vec(
          f'hexapod_suite.gym_envs:{names[task]}',
          num_envs=num_envs,
          vectorization_mode='vector_entry_point',
          action_space=action_space,
          time_limit=steps * 0.01,
          **dict(task_kwargs),
      )
      envs.reset(seed=seed)
      space = envs.action_space
      try:
        envs.step(np.full(space.shape, np.nan, np.float32))
        report.nan_accepted += 1
      except ValueError:
        report.nan_refused += 1
      for step in range(steps):
        huge = rng.choice([-_HUGE, _HUGE], size=space.shape)
        action = huge if step % 2 else rng.uniform(space.low, space.high)
        observations, rewards, terminated, truncated, info = envs.step(
            action.astype(np.float32)
        )
        report.steps += num_envs
        report.non_finite += int(
            (
                ~np.isfinite(observations).all(axis=1) | ~np.isfinite(rewards)
            ).sum()
        )
        for reason in info['termination'][terminated | truncated]:
          report.terminations[reason] += 1
          report.episodes += 1
      envs.close()
    except Exception:  # noqa: BLE001
      report.exceptions.append(
          (
              f'vector {task} {task_kwargs} {action_space}',
              'mixed',
              traceback.format_exc().splitlines()[-1],
          )
      )
