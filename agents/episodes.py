"""Episodes of a controller, measured from the simulator state.

A controller is a linear policy; the pure CPG gait is the zero policy of the
RL-CPG action space (`pure_cpg`). Figures come through `agents.metrics`.
"""

import collections
import time

import numpy as np

from agents import metrics
from agents import policies
from hexapod_suite import cpg
from hexapod_suite import rewards
from hexapod_suite import suite
from hexapod_suite import tasks

_SETTLE_STEPS = 100  # Contacts of the first second are left out of the duty.

SUMMARY_COLUMNS = (
    ('controller', lambda r: r['controller'], ''),
    ('task', lambda r: r['task'], ''),
    ('gait', lambda r: r['gait'], ''),
    ('d_y m', lambda r: r['forward_m'], '.3f'),
    ('speed m/s', lambda r: r['speed_m_s'], '.3f'),
    ('duty', lambda r: r['duty_factor'], '.3f'),
    ('duty expected', lambda r: r['duty_factor_expected'], '.3f'),
    ('mean |d_x| m', lambda r: r['mean_abs_lateral_m'], '.3f'),
    ('|d_x|/d_y', lambda r: r['drift_ratio'], '.3f'),
    ('max |heading| rad', lambda r: r['max_abs_heading_rad'], '.3f'),
    ('mean |roll| rad', lambda r: r['mean_abs_roll_rad'], '.4f'),
    ('mean |pitch| rad', lambda r: r['mean_abs_pitch_rad'], '.4f'),
    ('failures', lambda r: f"{r['failures']}/{r['episodes']}", ''),
    ('ends', lambda r: str(r['terminations']), ''),
)


def pure_cpg(task: str, gait: str) -> policies.LinearPolicy:
  """The paper's CPG baseline: zero weights on the RL-CPG action space."""
  env = suite.load(suite.DOMAIN, task, task_kwargs={'gait': gait})
  policy = policies.new_policy(env, task, 'cpg', gait)
  policy.metadata = {'name': 'cpg'}
  env.close()
  return policy


def measure_episode(policy: policies.LinearPolicy, seed: int,
                    steps: int) -> dict:
  """One episode of `policy` on terrain `seed`, at most `steps` long.

  Returns the walk's figures from the simulator state, the return, the mean
  of every reward term and the control steps per second.
  """
  env = policy.make_environment(
      random=seed, time_limit=max(steps * tasks.CONTROL_TIMESTEP,
                                  tasks.DEFAULT_TIME_LIMIT))
  time_step = env.reset()
  torso = env.physics.bind(env.task.walker.root_body)
  positions, attitudes, contacts = [np.array(torso.xpos)], [], []
  terms = dict.fromkeys(rewards.TERM_NAMES, 0.0)
  total_reward = 0.0
  start = time.perf_counter()
  while not time_step.last() and len(positions) <= steps:
    time_step = env.step(policy(time_step))
    total_reward += time_step.reward
    for name, value in env.task.reward_terms.items():
      terms[name] += value
    positions.append(np.array(torso.xpos))
    attitudes.append(time_step.observation['walker/attitude'])
    contacts.append(time_step.observation['walker/foot_contacts'])
  elapsed = time.perf_counter() - start
  positions, attitudes = np.array(positions), np.array(attitudes)
  seconds = (len(positions) - 1) * env.control_timestep()
  sway = metrics.mean_absolute(attitudes)
  return {
      'controller': policy.metadata.get('name', policy.action_space),
      'task': policy.task, 'gait': policy.gait, 'seed': seed,
      'steps': len(positions) - 1,
      'termination': env.task.termination_reason or 'step budget',
      'failed': env.task.termination.is_failure,
      'return': total_reward,
      'mean_reward_terms': {name: value / (len(positions) - 1)
                            for name, value in terms.items()},
      'control_steps_per_second': (len(positions) - 1) / elapsed,
      'forward_m': metrics.forward_distance(positions),
      'lateral_m': metrics.lateral_offset(positions),
      'speed_m_s': metrics.forward_distance(positions) / seconds,
      'final_heading_rad': float(attitudes[-1, 2]),
      'max_abs_heading_rad': float(np.abs(attitudes[:, 2]).max()),
      'mean_abs_roll_rad': float(sway[0]),
      'mean_abs_pitch_rad': float(sway[1]),
      'duty_factor': metrics.duty_factor(np.array(
          contacts[min(_SETTLE_STEPS, len(contacts) // 2):])),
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


