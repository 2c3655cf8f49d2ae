"""A study's results across training seeds, as the field reports them.

Agarwal et al. (NeurIPS 2021, `rliable`): a learner's score is a matrix of
runs (training seeds) x tasks (here the evaluation terrains); its figures
are the interquartile mean (IQM) and mean with stratified-bootstrap 95%
intervals, performance profiles (the fraction of episodes past tau) and the
probability of improvement over a baseline. The baseline of each learner
is the pure CPG of its gait, whose one "run" is exact.

rliable's stratified bootstrap draws from numpy's global generator whatever
`random_state` it is given (rliable 1.2, `StratifiedBootstrap._get_indices`),
so `_global_numpy_seeded` seeds that generator for each call and puts its
state back after: the intervals are the same in every run. Its interval of
the probability of improvement calls scipy's Mann-Whitney test per terrain
per resample (about 55 min for 5 runs x 100 terrains x 10 000 resamples
here); `improvement_interval` draws the same stratified independent
resamples and computes the same statistic on all of them at once.
"""

import contextlib
import csv
import dataclasses
import os
from typing import Iterator, Mapping, Sequence

import matplotlib

matplotlib.use('Agg')
import matplotlib.pyplot as plt  # noqa: PLC0415
import numpy as np

from agents.measuring import evaluation
from agents.measuring import statistics
from agents.studies import archive
from agents.studies import configs
from agents.studies import runner
from hexapod_suite import atomic_files

# Bootstrap resamples of every interval; the seed of the generator they use.
RESAMPLES = 10_000
SEED = 0
# Performance profiles: distances, m, at which the fraction past is shown.
TAUS = np.linspace(0.0, 6.0, 121)
# Sample efficiency: what the validation distance must pass, as a fraction
# of the pure CPG's on the same validation terrains.
THRESHOLDS = (0.45, 0.9, 1.02)
# The plateau: the first validation past this fraction of the run's whole
# gain (best validation distance minus the first).
PLATEAU = 0.9

SUMMARY_FILE = 'study_summary.csv'
SEEDS_FILE = 'study_seeds.csv'
EFFICIENCY_FILE = 'study_sample_efficiency.csv'
MARKDOWN_FILE = 'study_summary.md'
CURVES_FIGURE = 'learning_curves.png'
PROFILES_FIGURE = 'performance_profiles.png'
OUTPUT_FILES = (
    SUMMARY_FILE,
    SEEDS_FILE,
    EFFICIENCY_FILE,
    MARKDOWN_FILE,
    CURVES_FIGURE,
    PROFILES_FIGURE,
)

_BASELINES = {'tripod': 'cpg', 'tetrapod': 'cpg_tetrapod', 'wave': 'cpg_wave'}


def baseline(controller: str) -> str:
  """The pure CPG a controller is compared with: its gait's."""
  name = (
      controller[: -len('_last')]
      if controller.endswith('_last')
      else (controller)
  )
  return _BASELINES[configs.config(name).gait]


@contextlib.contextmanager
def _global_numpy_seeded(seed: int) -> Iterator[None]:
  state = np.random.get_state()
  np.random.seed(seed)
  try:
    yield
  finally:
    np.random.set_state(state)


@dataclasses.dataclass
class Scores:
  """One controller at one setting: runs x terrains."""

  seeds: list[int]
  d_y: np.ndarray
  died: np.ndarray
  success: np.ndarray


def _read_tables(folders: Sequence[str], table: str) -> list[dict]:
  """The rows of `table` (a runner file) of every configuration, each seed's
  from the last of `folders` (studies or records) that holds it."""
  return [
      row
      for name in configs.CONFIGS
      for row in archive.merged_table(folders, name, table)
  ]


def read_results(folders: Sequence[str]) -> list[dict]:
  """Every episode row of every configuration the folders hold."""
  return _read_tables(folders, runner.RESULTS)


def read_curves(folders: Sequence[str]) -> list[dict]:
  """Every validation row, its figures as numbers."""
  return [
      {
          k: (v if k in ('config', 'setting') else float(v))
          for k, v in row.items()
      }
      for row in _read_tables(folders, runner.CURVES)
  ]


def scores(rows: Sequence[dict]) -> dict[tuple[str, str], Scores]:
  """(controller, setting) -> its runs x terrains; runs missing a terrain
  are left out, so that every matrix is whole."""
  cells = {}
  for row in rows:
    key = (row['controller'], row['setting'])
    cells.setdefault(key, {}).setdefault(int(row['training_seed']), {})[
        int(row['terrain'])
    ] = row
  matrices = {}
  for key, runs in cells.items():
    terrains = sorted(set.union(*(set(r) for r in runs.values())))
    seeds = sorted(s for s, r in runs.items() if set(r) == set(terrains))
    table = [[runs[s][t] for t in terrains] for s in seeds]
    matrices[key] = Scores(
        seeds,
        np.array([[float(r['d_y']) for r in run] for run in table]),
        np.array([[r['died'] == 'True' for r in run] for run in table]),
        np.array(
            [
                [
                    evaluation.succeeded(
                        dict(r, died=r['died'] == 'True', d_y=float(r['d_y']))
                    )
                    for r in run
                ]
                for run in table
            ]
        ),
    )
  return matrices


def _aggregates(matrix: np.ndarray) -> np.ndarray:
  from rliable import metrics  # noqa: PLC0415

  return np.array(
      [metrics.aggregate_iqm(matrix), metrics.aggregate_mean(matrix)]
  )


def probability_of_improvement(x: np.ndarray, y: np.ndarray) -> np.ndarray:
  """P(X_m > Y_m) averaged over tasks m, ties counting half: rliable's
  `metrics.probability_of_improvement` (Mann-Whitney U / (n_x n_y)), for a
  stack of resamples at once: x (..., runs_x, tasks), y (..., runs_y,
  tasks) -> (...)."""
  wins = x[..., :, None, :] > y[..., None, :, :]
  ties = x[..., :, None, :] == y[..., None, :, :]
  return (wins + 0.5 * ties).mean(axis=(-3, -2, -1))


def improvement_interval(
    x: np.ndarray,
    y: np.ndarray,
    resamples: int,
    random_state: np.random.RandomState,
    confidence: float = statistics.CONFIDENCE,
) -> tuple[float, float]:
  """Percentile interval of `probability_of_improvement(x, y)` under
  rliable's stratified independent bootstrap: each (run, task) entry of
  either matrix redrawn from the runs of its own task."""
  values = []
  for start in range(0, resamples, 1000):  # Bounded memory.
    count = min(1000, resamples - start)
    pick_x = random_state.randint(0, x.shape[0], (count,) + x.shape)
    pick_y = random_state.randint(0, y.shape[0], (count,) + y.shape)
    tasks_x, tasks_y = np.arange(x.shape[1]), np.arange(y.shape[1])
    values.append(
        probability_of_improvement(x[pick_x, tasks_x], y[pick_y, tasks_y])
    )
  tail = 100 * (1 - confidence) / 2
  low, high = np.percentile(np.concatenate(values), [tail, 100 - tail])
  return float(low), float(high)


def summarise(
    matrices: Mapping[tuple[str, str], Scores], resamples: int = RESAMPLES
) -> list[dict]:
  """Per controller and setting: IQM and mean of d_y over runs x terrains
  with stratified-bootstrap intervals, the probability of walking farther
  than its pure CPG, Died and success rates, the spread of the runs."""
  from rliable import library  # noqa: PLC0415
  from rliable import metrics  # noqa: PLC0415

  summary = []
  for (name, setting), score in sorted(matrices.items()):
    with _global_numpy_seeded(SEED):
      point, interval = library.get_interval_estimates(
          {name: score.d_y}, _aggregates, task_bootstrap=True, reps=resamples
      )
    row = {
        'controller': name,
        'setting': setting,
        'runs': len(score.seeds),
        'terrains': score.d_y.shape[1],
        'iqm': point[name][0],
        'iqm_low': interval[name][0, 0],
        'iqm_high': interval[name][1, 0],
        'mean': point[name][1],
        'mean_low': interval[name][0, 1],
        'mean_high': interval[name][1, 1],
        'run_mean_min': score.d_y.mean(axis=1).min(),
        'run_mean_max': score.d_y.mean(axis=1).max(),
        'died_rate': score.died.mean(),
        'success_rate': score.success.mean(),
    }
    run_means = score.d_y.mean(axis=1)
    row['new_seed_low'], row['new_seed_high'] = statistics.prediction_interval(
        run_means
    )
    reference = matrices.get((baseline(name), setting))
    if reference is not None and reference is not score:
      gains = run_means - reference.d_y.mean(axis=1).mean()
      row['new_seed_gain_low'], row['new_seed_gain_high'] = (
          statistics.prediction_interval(gains)
      )
      low, high = improvement_interval(
          score.d_y, reference.d_y, resamples, np.random.RandomState(SEED)
      )
      row.update(
          baseline=baseline(name),
          p_improvement=float(
              metrics.probability_of_improvement(score.d_y, reference.d_y)
          ),
          p_improvement_low=low,
          p_improvement_high=high,
      )
    summary.append(row)
  return summary


def per_seed(matrices: Mapping[tuple[str, str], Scores]) -> list[dict]:
  """Per controller, setting and training seed: mean d_y, its gain over the
  pure CPG on the same terrains (paired), Died and success."""
  rows = []
  for (name, setting), score in sorted(matrices.items()):
    reference = matrices.get((baseline(name), setting))
    for i, seed in enumerate(score.seeds):
      row = {
          'controller': name,
          'setting': setting,
          'training_seed': seed,
          'd_y': score.d_y[i].mean(),
          'died': int(score.died[i].sum()),
          'success': int(score.success[i].sum()),
          'terrains': score.d_y.shape[1],
      }
      if reference is not None and reference is not score:
        test = statistics.paired_difference(
            score.d_y[i], reference.d_y[0], np.random.RandomState(SEED)
        )
        row.update(
            gain=test['mean'],
            gain_low=test['ci95'][0],
            gain_high=test['ci95'][1],
            farther=test['greater'],
            shorter=test['less'],
            wilcoxon_p=test['wilcoxon_p'],
        )
      rows.append(row)
  return rows


def steps_to(curve: Sequence[dict], distance: float) -> tuple[float, float]:
  """(env steps, wall s) of the first validation at or past `distance`;
  NaN where none is."""
  for row in curve:
    if row['distance_mean'] >= distance:
      return row['env_steps'], row['wall_time_s']
  return float('nan'), float('nan')


def sample_efficiency(curves: Sequence[dict]) -> list[dict]:
  """Per learner run: the env steps and wall time until its validation
  distance passes each of `THRESHOLDS` x its pure CPG's, and its plateau."""
  cpg = {
      (row['config'], row['setting']): row['distance_mean']
      for row in curves
      if not configs.config(row['config']).trains
  }
  runs = {}
  for row in curves:
    if configs.config(row['config']).trains:
      runs.setdefault(
          (row['config'], row['setting'], int(row['seed'])), []
      ).append(row)
  # A run still training (or stopped) is left out until it ends where the
  # configuration's other runs end.
  ends = {}
  for (name, setting, _), curve in runs.items():
    last = max(r['iteration'] for r in curve)
    ends[name, setting] = max(ends.get((name, setting), 0), last)
  out = []
  for (name, setting, seed), curve in sorted(runs.items()):
    if max(r['iteration'] for r in curve) < ends[name, setting]:
      continue
    curve = sorted(curve, key=lambda r: r['env_steps'])
    reference = cpg.get((baseline(name), setting))
    distances = [r['distance_mean'] for r in curve]
    gain = max(distances) - distances[0]
    plateau = steps_to(curve, distances[0] + PLATEAU * gain)
    row = {
        'controller': name,
        'setting': setting,
        'training_seed': seed,
        'cpg_distance': reference,
        'first_distance': distances[0],
        'best_distance': max(distances),
        'final_distance': distances[-1],
        'env_steps': curve[-1]['env_steps'],
        'wall_time_s': curve[-1]['wall_time_s'],
        'plateau_env_steps': plateau[0],
        'plateau_wall_time_s': plateau[1],
    }
    for fraction in THRESHOLDS:
      steps, wall = (
          steps_to(curve, fraction * reference)
          if reference is not None
          else (float('nan'),) * 2
      )
      row[f'steps_to_{fraction:g}_cpg'] = steps
      row[f'wall_s_to_{fraction:g}_cpg'] = wall
    out.append(row)
  return out


def _efficiency_columns() -> list[str]:
  return [f'steps_to_{f:g}_cpg' for f in THRESHOLDS] + ['plateau_env_steps']


def efficiency_summary(efficiency: Sequence[dict]) -> list[dict]:
  """Per learner and setting, over its runs (`sample_efficiency`'s rows):
  for each line and the plateau, how many runs reach it, and the mean of
  their env steps with its t interval (`statistics.mean_interval`, cut at
  0, where env steps start). The mean is of the runs that reach it; the
  count says how many do not."""
  groups = {}
  for row in efficiency:
    groups.setdefault((row['controller'], row['setting']), []).append(row)
  out = []
  for (name, setting), rows in sorted(groups.items()):
    summary = {'controller': name, 'setting': setting, 'runs': len(rows)}
    for column in _efficiency_columns():
      reached = [r[column] for r in rows if not np.isnan(r[column])]
      summary[f'{column}_runs'] = len(reached)
      summary[column] = float(np.mean(reached)) if reached else float('nan')
      low, high = statistics.mean_interval(reached)
      summary[f'{column}_low'], summary[f'{column}_high'] = max(low, 0.0), high
    out.append(summary)
  return out


def _millions(row: dict, column: str) -> str:
  """'k of n: mean [low, high] M' env steps, or what of it there is."""
  reached = f"{row[f'{column}_runs']} of {row['runs']}"
  if not row[f'{column}_runs']:
    return reached
  text = f'{reached}: {row[column] / 1e6:.1f}'
  if not np.isnan(row[f'{column}_low']):
    text += (
        f" [{row[f'{column}_low'] / 1e6:.1f}, "
        f"{row[f'{column}_high'] / 1e6:.1f}]"
    )
  return text + ' M'


def _write_csv(path: str, rows: Sequence[dict]) -> None:
  columns = list(dict.fromkeys(k for row in rows for k in row))
  with open(path, 'w', newline='') as f:
    writer = csv.DictWriter(f, fieldnames=columns)
    writer.writeheader()
    writer.writerows(rows)


def _setting_axes(settings: Sequence[str]):
  """A figure with one panel per setting, titled."""
  figure, axes = plt.subplots(
      1,
      max(len(settings), 1),
      squeeze=False,
      figsize=(6.5 * max(len(settings), 1), 6.0),
  )
  for axis, setting in zip(axes[0], settings):
    axis.set_title(f'{setting} setting')
  return figure, axes[0]


# A pure CPG is black, one dash pattern per gait; a learner has one colour
# in every figure, from its place among the learners (tab10 holds them
# all), so the two figures and every report read alike.
_GAIT_DASHES = {'tripod': '--', 'tetrapod': ':', 'wave': '-.'}


def _style(name: str) -> dict:
  """Line properties of controller `name` (a config, or its `_last`)."""
  base = name.removesuffix('_last')
  config = configs.config(base)
  if not config.trains:
    return {'color': 'k', 'linestyle': _GAIT_DASHES[config.gait]}
  learners = [n for n, c in configs.CONFIGS.items() if c.trains]
  return {
      'color': plt.get_cmap('tab10')(learners.index(base) % 10),
      'linestyle': '-',
  }


def _save(figure, path: str, axes) -> None:
  # Below each panel, so that no entry hides a curve.
  for axis in axes:
    axis.legend(
        fontsize=7,
        loc='upper center',
        bbox_to_anchor=(0.5, -0.15),
        ncol=2,
        frameon=False,
    )
  figure.tight_layout()
  figure.savefig(path, dpi=120)
  plt.close(figure)


def learning_curves_figure(path: str, curves: Sequence[dict]) -> None:
  """Validation distance against env steps (log axis), the mean over seeds
  with their range, per learner; each setting's pure CPG as a line."""
  # A setting no learner validates at has only its CPG line: no panel.
  settings = sorted(
      {row['setting'] for row in curves if configs.config(row['config']).trains}
  )
  figure, axes = _setting_axes(settings)
  for axis, setting in zip(axes, settings):
    rows = [r for r in curves if r['setting'] == setting]
    # A pure CPG's line only where a learner of its gait has a curve.
    gaits = {
        configs.config(r['config']).gait
        for r in rows
        if configs.config(r['config']).trains
    }
    rows = [r for r in rows if configs.config(r['config']).gait in gaits]
    for name in dict.fromkeys(r['config'] for r in rows):
      mine = [r for r in rows if r['config'] == name]
      if not configs.config(name).trains:
        pure = mine[0]['distance_mean']
        axis.axhline(
            pure, linewidth=1, label=f'{name}: {pure:.2f} m', **_style(name)
        )
        continue
      # Seeds validate at the same iterations; their env steps differ a
      # little where episodes ended early. Runs still training count where
      # they have got to.
      by_iteration = {}
      for r in mine:
        by_iteration.setdefault(r['iteration'], []).append(r)
      seeds = len({r['seed'] for r in mine if r['iteration'] > 0})
      points = [
          (
              np.mean([r['env_steps'] for r in rows_k]),
              [r['distance_mean'] for r in rows_k],
          )
          for _, rows_k in sorted(by_iteration.items())
      ]
      points = [(steps, values) for steps, values in points if steps > 0]
      if not points:
        continue
      steps = [p[0] for p in points]
      values = [p[1] for p in points]
      style = _style(name)
      axis.plot(
          steps,
          [np.mean(v) for v in values],
          label=f'{name} ({seeds} seed{"s" * (seeds != 1)}: mean, range)',
          **style,
      )
      axis.fill_between(
          steps,
          [min(v) for v in values],
          [max(v) for v in values],
          color=style['color'],
          alpha=0.2,
      )
    axis.set_xscale('log')
    axis.set_xlabel('env steps')
    axis.set_ylabel('validation distance d_y, m (50 s episodes)')
  _save(figure, path, axes)


def performance_profiles_figure(
    path: str,
    matrices: Mapping[tuple[str, str], Scores],
    resamples: int = RESAMPLES,
) -> None:
  """Per setting, the fraction of episodes (runs x terrains) with d_y past
  tau, with stratified-bootstrap 95% bands (rliable)."""
  from rliable import library  # noqa: PLC0415

  settings = sorted({setting for _, setting in matrices})
  figure, axes = _setting_axes(settings)
  for axis, setting in zip(axes, settings):
    chosen = {
        name: score.d_y
        for (name, s), score in sorted(matrices.items())
        if s == setting and not name.endswith('_last')
    }
    with _global_numpy_seeded(SEED):
      profiles, bands = library.create_performance_profile(
          chosen, TAUS, reps=max(resamples // 5, 1)
      )
    for name in chosen:
      style = _style(name)
      axis.plot(TAUS, profiles[name], label=name, **style)
      axis.fill_between(
          TAUS,
          bands[name][0],
          bands[name][1],
          color=style['color'],
          alpha=0.2,
      )
    axis.set_xlabel('tau: distance d_y, m')
    axis.set_ylabel('fraction of episodes with d_y > tau')
  _save(figure, path, axes)


def _cell(row: dict, name: str, spec: str = '.3f') -> str:
  return (
      f"{row[name]:{spec}} [{row[name + '_low']:{spec}}, "
      f"{row[name + '_high']:{spec}}]"
  )


def markdown(
    summary: Sequence[dict],
    seeds: Sequence[dict],
    efficiency: Sequence[dict] = (),
) -> str:
  lines = [
      '| controller | setting | runs | IQM d_y m | mean d_y m | '
      "run means | a new seed's mean, gain (95% prediction) | "
      'P(farther than its CPG) | Died | success |',
      '| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |',
  ]
  for row in summary:
    improvement = (
        _cell(row, 'p_improvement', '.2f')
        if 'p_improvement' in row
        and not np.isnan(row.get('p_improvement', np.nan))
        else ''
    )
    new_seed = ''
    if row['new_seed_low'] == row['new_seed_low']:  # Not NaN: >= 2 runs.
      new_seed = f"[{row['new_seed_low']:.3f}, {row['new_seed_high']:.3f}]"
      if 'new_seed_gain_low' in row:
        new_seed += (
            f", [{row['new_seed_gain_low']:+.3f}, "
            f"{row['new_seed_gain_high']:+.3f}]"
        )
    lines.append(
        f"| {row['controller']} | {row['setting']} | {row['runs']} | "
        f"{_cell(row, 'iqm')} | {_cell(row, 'mean')} | "
        f"{row['run_mean_min']:.3f}-{row['run_mean_max']:.3f} | "
        f"{new_seed} | {improvement} | {row['died_rate']:.1%} | "
        f"{row['success_rate']:.1%} |"
    )
  lines += [
      '',
      '| controller | setting | seed | d_y m | gain over its CPG m '
      '| farther / shorter | Died | success |',
      '| --- | --- | --- | --- | --- | --- | --- | --- |',
  ]
  for row in seeds:
    gain = (
        f"{_cell(row, 'gain')} | {row['farther']} / {row['shorter']}"
        if 'gain' in row and row['gain'] == row['gain']
        else ' | '
    )
    lines.append(
        f"| {row['controller']} | {row['setting']} | "
        f"{row['training_seed']} | {row['d_y']:.3f} | {gain} | "
        f"{row['died']} | {row['success']} |"
    )
  if efficiency:
    lines += [
        '',
        '| controller | setting | '
        + ' | '.join(f'env steps to {f:g}x its CPG' for f in THRESHOLDS)
        + ' | to the plateau |',
        '| --- | --- |' + ' --- |' * (len(THRESHOLDS) + 1),
    ]
    for row in efficiency_summary(efficiency):
      lines.append(
          f"| {row['controller']} | {row['setting']} | "
          + ' | '.join(_millions(row, c) for c in _efficiency_columns())
          + ' |'
      )
  return '\n'.join(lines) + '\n'


def write(
    folders: Sequence[str], output_dir: str, resamples: int = RESAMPLES
) -> list[dict]:
  """Writes `OUTPUT_FILES` to `output_dir` from everything `folders` (studies
  or records, each seed from the last that holds it) hold, all or none
  (intervals from `resamples` bootstrap resamples); returns the summary
  rows."""
  matrices = scores(read_results(folders))
  if not matrices:
    raise ValueError(
        f'{", ".join(folders)} hold no measured configuration; run '
        'python -m agents.study --config=... first.'
    )
  curves = read_curves(folders)
  summary, seeds = summarise(matrices, resamples), per_seed(matrices)
  os.makedirs(output_dir, exist_ok=True)
  names = list(OUTPUT_FILES)
  with atomic_files.atomic_paths(
      [os.path.join(output_dir, name) for name in names]
  ) as temporaries:
    paths = dict(zip(names, temporaries))
    _write_csv(paths[SUMMARY_FILE], summary)
    _write_csv(paths[SEEDS_FILE], seeds)
    efficiency = sample_efficiency(curves)
    _write_csv(paths[EFFICIENCY_FILE], efficiency or [{}])
    with open(paths[MARKDOWN_FILE], 'w') as f:
      f.write(markdown(summary, seeds, efficiency))
    learning_curves_figure(paths[CURVES_FIGURE], curves)
    performance_profiles_figure(paths[PROFILES_FIGURE], matrices, resamples)
  return summary
