"""Robustness: each controller damaged or randomised, against itself intact.

A condition is a set of task keywords (`damage`, `randomization`) that
every controller walks with, on the same terrains from the same start as
it walks intact, at each setting (`settings.SETTINGS`). Per (setting,
condition, controller) the report gives the distance, the share of its own
intact distance it keeps (ratio of means, with a bootstrap interval over
terrains), the paired difference from intact with its Wilcoxon test, and
Died and success with exact McNemar tests against intact.

Every leg is damaged in turn: the robot is left-right symmetric but its
gaits are not (the tetrapod keeps 97% of its walk without its right front
leg and 12% without its left front one, on validation terrains).
"""

import collections
import json
import os
from typing import Callable, Mapping, Optional, Sequence

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt
import numpy as np

from agents.measuring import episodes
from agents.measuring import evaluation
from agents.measuring import settings as settings_module
from agents.measuring import statistics
from hexapod_suite import atomic_files
from hexapod_suite import damage
from hexapod_suite import kinematics
from hexapod_suite import randomization

INTACT = 'intact'
# Mid-walk damage strikes this far into an episode, s: a third of the
# 30 s episodes the robustness table walks.
MID_WALK = 10.0
STEPS = 3000  # 30 s, as the probes that first measured damage walked.
# The parameters of the kinds that take one.
_PARAMETERS = {'weak': {'k': 0.5}, 'short': {'fraction': 0.5}}
_KINDS = ('lost', 'passive', 'locked', 'weak', 'short')
# A controller's suffix that turns on the damage reflex (`reflex`).
REFLEX = 'reflex'
# The controllers of the table: every pure gait, the tripod with the
# reflex, and the shipped RL-CPGs, the tripod's with the reflex too, and
# the one trained for damage (which has the reflex of its own).
CONTROLLERS = (
    'cpg_tripod',
    'cpg_tripod+reflex',
    'cpg_tetrapod',
    'cpg_wave',
    'rl_cpg',
    'rl_cpg+reflex',
    'rl_cpg_curriculum',
    'rl_cpg_robust',
)


# Each randomisation's strengths, every episode at the same value: from
# about legged_gym's range to past where the pure tripod loses distance
# (friction: the contacts' coefficient; payload, kg; com_shift, m; gains
# and force limits, x; latency, s; push, m/s every 5 s; observation noise,
# x legged_gym's scales).
RANDOMIZATION_STRENGTHS = {
    'friction': (0.5, 0.1, 0.02, 0.005),
    'payload': (1.0, 2.5, 5.0),
    'com_shift': (0.02, 0.04, 0.06),
    'servo_gain': (0.6, 0.3, 0.15),
    'force_limit': (0.6, 0.3, 0.15),
    'latency': (0.02, 0.04, 0.08),
    'push': (0.5, 1.0, 2.0),
    'observation_noise': (1.0, 2.0, 4.0),
}


def _conditions() -> dict[str, dict]:
  conditions: dict[str, dict] = {INTACT: {}}
  for kind in _KINDS:
    for leg in kinematics.LEG_NAMES:
      for suffix, at in (('', 0.0), ('_mid_walk', MID_WALK)):
        conditions[f'{kind}_{leg}{suffix}'] = {
            'damage': [
                dict(leg=leg, kind=kind, at=at, **_PARAMETERS.get(kind, {}))
            ]
        }
  # Two legs that are not ring neighbours: a quadruped remains.
  conditions['lost_both_middle'] = {
      'damage': [
          {'leg': leg, 'kind': 'lost'}
          for leg in ('left_middle', 'right_middle')
      ]
  }
  conditions['lost_front_and_opposite_rear'] = {
      'damage': [
          {'leg': leg, 'kind': 'lost'} for leg in ('right_front', 'left_rear')
      ]
  }
  for name, strengths in RANDOMIZATION_STRENGTHS.items():
    for strength in strengths:
      value = strength if name == 'observation_noise' else [strength] * 2
      conditions[f'{name}_{strength:g}'] = {'randomization': {name: value}}
  return conditions


# Each condition's task keywords, as JSON holds them.
CONDITIONS = _conditions()
# How each keyword is read: as engines are keyed, hashable.
_PARSERS = {'damage': damage.parse, 'randomization': randomization.parse}


def condition_kwargs(name: str) -> dict:
  """Condition `name`'s task keywords, parsed."""
  return {key: _PARSERS[key](value) for key, value in CONDITIONS[name].items()}


CSV_FILE = 'robustness.csv'
EPISODES_FILE = 'robustness_episodes.csv'
JSON_FILE = 'robustness.json'
FIGURE_FILE = 'robustness.png'
MARKDOWN_FILE = 'robustness.md'
_EPISODE_COLUMNS = (
    ('setting', 'condition') + episodes.EPISODE_COLUMNS + ('success',)
)
_CELL_COLUMNS = (
    'setting',
    'condition',
    'controller',
    'episodes',
    'd_y',
    'd_y_low',
    'd_y_high',
    'kept',
    'kept_low',
    'kept_high',
    'difference',
    'difference_low',
    'difference_high',
    'wilcoxon_p',
    'died',
    'died_mcnemar_p',
    'success',
    'success_mcnemar_p',
)


def base_controller(name: str) -> tuple[str, bool]:
  """A controller of the table and whether it walks with the damage
  reflex: 'cpg_tripod+reflex' is the pure tripod with `damage_reflex`."""
  base, plus, suffix = name.partition('+')
  if plus and suffix != REFLEX:
    raise ValueError(f'{name!r}: the only suffix is +{REFLEX}.')
  return base, bool(plus)


def check_conditions(names: Sequence[str]) -> list[str]:
  """`names` with the intact condition first (every other is read against
  it); ValueError naming an unknown one."""
  unknown = sorted(set(names) - set(CONDITIONS))
  if unknown:
    raise ValueError(
        f'Unknown robustness conditions {unknown}; valid: {list(CONDITIONS)}.'
    )
  return [INTACT] + [name for name in names if name != INTACT]


def run(
    controller_names: Sequence[str],
    conditions: Sequence[str],
    setting_names: Sequence[str],
    seeds: Sequence[int],
    steps: int,
    backend,
    policy_paths: Optional[Mapping[str, str]] = None,
    progress: Optional[Callable[[int, int], None]] = None,
) -> list[dict]:
  """Every controller on every seed of every (setting, condition), intact
  included: one row per episode, `evaluation`'s figures plus setting,
  condition and success."""
  cells = []
  for setting_name in setting_names:
    setting = settings_module.SETTINGS[setting_name]
    for condition in check_conditions(conditions):
      kwargs = dict(setting.task_kwargs, **condition_kwargs(condition))
      controllers = {}
      for name in controller_names:
        base, reflexive = base_controller(name)
        (policy,) = evaluation.make_controllers(
            [base],
            setting.task,
            'tripod',
            policy_paths or {},
            dict(kwargs, damage_reflex=True) if reflexive else kwargs,
        ).values()
        policy.metadata = dict(policy.metadata, name=name)
        controllers[name] = policy
      cell = {'setting': setting_name, 'condition': condition}
      cells.append((cell, controllers, setting.difficulty))
  return evaluation.walk_cells(cells, seeds, steps, backend, progress)


def kept_interval(
    damaged: np.ndarray,
    intact: np.ndarray,
    random_state: np.random.RandomState,
    resamples: int = statistics.RESAMPLES,
) -> tuple[float, float]:
  """Percentile bootstrap interval of mean(damaged) / mean(intact), the
  terrains (pairs) resampled together."""
  picks = random_state.randint(0, len(damaged), size=(resamples, len(damaged)))
  ratios = damaged[picks].mean(axis=1) / intact[picks].mean(axis=1)
  tail = 100 * (1 - statistics.CONFIDENCE) / 2
  low, high = np.percentile(ratios, [tail, 100 - tail])
  return float(low), float(high)


def summarise(
    rows: Sequence[dict], random_state: np.random.RandomState
) -> list[dict]:
  """One entry per (setting, condition, controller), in the rows' order."""
  cells = collections.defaultdict(list)
  for row in rows:
    cells[row['setting'], row['condition'], row['controller']].append(row)
  entries = []
  for (setting, condition, name), group in cells.items():
    group = sorted(group, key=lambda r: r['terrain'])
    intact = sorted(cells[setting, INTACT, name], key=lambda r: r['terrain'])
    if [r['terrain'] for r in intact] != [r['terrain'] for r in group]:
      raise ValueError(
          f'{name} at {setting}: {condition} walked other terrains than intact.'
      )
    distances = np.array([r['d_y'] for r in group])
    reference = np.array([r['d_y'] for r in intact])
    entry = {
        'setting': setting,
        'condition': condition,
        'controller': name,
        'episodes': len(group),
        'd_y': float(distances.mean()),
    }
    entry['d_y_low'], entry['d_y_high'] = statistics.bootstrap_interval(
        distances, random_state
    )
    entry['kept'] = float(distances.mean() / reference.mean())
    entry['kept_low'], entry['kept_high'] = kept_interval(
        distances, reference, random_state
    )
    test = statistics.paired_difference(distances, reference, random_state)
    entry['difference'] = test['mean']
    entry['difference_low'], entry['difference_high'] = test['ci95']
    entry['wilcoxon_p'] = test['wilcoxon_p']
    for outcome in evaluation.OUTCOMES:
      values = np.array([bool(r[outcome]) for r in group])
      entry[outcome] = int(values.sum())
      entry[f'{outcome}_mcnemar_p'] = statistics.mcnemar_exact(
          values, [bool(r[outcome]) for r in intact]
      )['p']
    entries.append(entry)
  return entries


def markdown(summary: Sequence[dict], controllers: Sequence[str]) -> str:
  """Per setting, a row per condition: each controller's kept share of its
  intact distance, its distance and its Died count."""
  lines = []
  for setting in dict.fromkeys(e['setting'] for e in summary):
    entries = {
        (e['condition'], e['controller']): e
        for e in summary
        if e['setting'] == setting
    }
    lines += [
        '',
        f'**{setting} setting**: kept share of intact distance '
        '[95% interval], distance, Died',
        '',
        '| condition | ' + ' | '.join(controllers) + ' |',
        '| --- |' + ' --- |' * len(controllers),
    ]
    for condition in dict.fromkeys(c for c, _ in entries):
      cells = []
      for name in controllers:
        e = entries.get((condition, name))
        cells.append(
            ''
            if e is None
            else f"{e['kept']:.0%} [{e['kept_low']:.0%}, "
            f"{e['kept_high']:.0%}], {e['d_y']:.2f} m, {e['died']}"
        )
      lines.append(f'| {condition} | ' + ' | '.join(cells) + ' |')
  return '\n'.join(lines[1:]) + '\n'


def figure(path: str, summary: Sequence[dict]) -> None:
  """Per setting, the kept share of each controller under each damaged
  condition, with its interval."""
  setting_names = list(dict.fromkeys(e['setting'] for e in summary))
  damaged = [e for e in summary if e['condition'] != INTACT]
  conditions = list(dict.fromkeys(e['condition'] for e in damaged))
  controllers = list(dict.fromkeys(e['controller'] for e in damaged))
  figure_, axes = plt.subplots(
      len(setting_names),
      1,
      squeeze=False,
      figsize=(
          min(18.0, max(8.0, 0.55 * len(conditions))),
          4.8 * len(setting_names),
      ),
  )
  width = 0.8 / max(len(controllers), 1)
  for axis, setting in zip(axes[:, 0], setting_names):
    cells = {
        (e['condition'], e['controller']): e
        for e in damaged
        if e['setting'] == setting
    }
    for k, name in enumerate(controllers):
      x, kept, errors = [], [], [[], []]
      for i, condition in enumerate(conditions):
        e = cells.get((condition, name))
        if e is None:
          continue
        x.append(i + (k - (len(controllers) - 1) / 2) * width)
        kept.append(e['kept'])
        errors[0].append(e['kept'] - e['kept_low'])
        errors[1].append(e['kept_high'] - e['kept'])
      axis.bar(x, kept, width, yerr=errors, label=name, capsize=1.5)
    axis.axhline(1.0, color='k', linewidth=0.8)
    axis.axhline(0.6, color='k', linewidth=0.8, linestyle=':')
    axis.set_xticks(range(len(conditions)))
    axis.set_xticklabels(conditions, rotation=60, ha='right', fontsize=7)
    axis.set_ylabel('distance kept (share of intact)')
    axis.set_title(f'{setting} setting')
    axis.legend(fontsize=7)
  figure_.tight_layout()
  figure_.savefig(path, dpi=110)
  plt.close(figure_)


def write_outputs(
    output_dir: str,
    rows: Sequence[dict],
    summary: Sequence[dict],
    config: dict,
    controllers: Sequence[str],
) -> None:
  """The per-cell CSV, the per-episode CSV, the table, the JSON and the
  figure, all or none (the JSON last)."""
  os.makedirs(output_dir, exist_ok=True)
  names = (JSON_FILE, EPISODES_FILE, CSV_FILE, MARKDOWN_FILE, FIGURE_FILE)
  with atomic_files.atomic_paths(
      [os.path.join(output_dir, name) for name in names]
  ) as (json_path, episodes_path, cells_path, markdown_path, figure_path):
    evaluation.write_table(episodes_path, _EPISODE_COLUMNS, rows)
    evaluation.write_table(cells_path, _CELL_COLUMNS, summary)
    with open(markdown_path, 'w') as f:
      f.write(markdown(summary, controllers))
    with open(json_path, 'w') as f:
      json.dump(
          {
              'config': config,
              'conditions': {
                  name: CONDITIONS[name]
                  for name in dict.fromkeys(e['condition'] for e in summary)
              },
              'cells': summary,
          },
          f,
          indent=2,
      )
    figure(figure_path, summary)
