"""The experiment of Section 4.2: controllers compared on the same terrains.

Every controller walks every terrain from the same start (the terrain seed
fixes both). Figures come from the simulator state through `metrics`;
`agents.statistics` gives their intervals and paired tests. The outputs
(CSV, JSON, Markdown, figures, Rerun) are written by `write_outputs`.
"""

import collections
import csv
import json
import os
from typing import Callable, Mapping, Optional, Sequence

import numpy as np
import rerun.blueprint as rrb

from agents.ars import policies
from agents.ars import update
from agents.measuring import episodes
from agents.measuring import figures
from agents.measuring import statistics
from agents.recording import recorder
from agents.recording import rerun_log
from hexapod_suite import atomic_files

CONTROLLERS = ('rl_cpg', 'cpg', 'rl')  # Table 2's, the default.
BASELINE = 'cpg'  # What the paired differences are taken against.
# The pure CPG of each gait by name ('cpg' walks the evaluation's gait).
PURE_CPG_GAITS = {
    'cpg_tripod': 'tripod',
    'cpg_tetrapod': 'tetrapod',
    'cpg_wave': 'wave',
}
# The paper's gait: a learned controller shipped for another walks it
# whatever the evaluation's (`_learned_controllers`).
_PAPER_GAIT = 'tripod'


def _learned_controllers() -> tuple[dict[str, str], dict[str, str]]:
  """The learned controllers, one per shipped policy (the default policy of
  its name): each one's action space, and the gait of those of a gait of
  their own, as their files say."""
  action_spaces, own_gaits = {}, {}
  for name in policies.SHIPPED:
    policy = policies.load(name)
    action_spaces[name] = policy.action_space
    if policy.action_space == 'cpg' and policy.gait != _PAPER_GAIT:
      own_gaits[name] = policy.gait
  return action_spaces, own_gaits


ACTION_SPACES, OWN_GAITS = _learned_controllers()
ALL_CONTROLLERS = (*ACTION_SPACES, 'cpg', *PURE_CPG_GAITS)

# Table 2 of the paper: Avg(d_y), Avg(d_x), Mean|phi_x|, Mean|phi_y|, Died of
# 100 terrains x 5000 steps.
PAPER_TABLE = {
    'rl_cpg': (2.63, 0.41, 0.020, 0.019, 15),
    'cpg': (2.15, 0.46, 0.021, 0.020, 32),
    'rl': (0.96, 0.73, 0.034, 0.035, 18),
}
PAPER_COLUMNS = ('d_y', 'abs_d_x', 'mean_abs_roll', 'mean_abs_pitch', 'died')

# Success: the episode did not die and reached the distance limit or walked
# this far along +y in the horizon, m. Reported beside Died, because a stuck
# robot is not a dead one: an episode is a success, a failure (Died) or stuck.
SUCCESS_DISTANCE = 2.0
# Binary outcomes with an exact paired test (McNemar) against the baseline.
OUTCOMES = ('died', 'success')

# Figure 9's histograms of |roll| and |pitch|: bins up to the roll and pitch
# termination limit.
HISTOGRAM_EDGES = np.linspace(0.0, 0.35, 71)
# Figures with a bootstrap interval and a paired test against the baseline.
COMPARED = (
    'd_y',
    'abs_d_x',
    'mean_abs_roll',
    'mean_abs_pitch',
    'cost_of_transport',
)
OUTPUT_FILES = (
    'results.csv',
    'summary.json',
    'table.md',
    'evaluation.rrd',
    'figure8_attitude.png',
    'figure9_distributions.png',
    'distance_per_terrain.png',
)

_ERR_CONTROLLER = 'Unknown controller {name!r}; valid: {valid}.'
_ERR_ACTION_SPACE = (
    "The {name!r} controller's policy {path!r} acts on the "
    '{got!r} action space; it needs {expected!r}.'
)
_ERR_GAIT = (
    "The {name!r} controller's policy {path!r} was trained for the "
    '{got!r} gait; this evaluation walks the {expected!r} gait.'
)


def terrain_seeds(seed: int, num_terrains: int) -> np.ndarray:
  """`num_terrains` distinct terrain seeds below the training seeds' range."""
  rng = np.random.default_rng(seed)
  return rng.choice(update.TRAINING_SEEDS[0], size=num_terrains, replace=False)


def make_controllers(
    names: Sequence[str],
    task: str,
    gait: str,
    policy_paths: Mapping[str, str],
    task_kwargs: Mapping[str, object] = (),
) -> dict[str, policies.LinearPolicy]:
  """The policy of each controller name, on `task` (with `task_kwargs`)
  and `gait`.

  `policy_paths` maps learned controllers ('rl_cpg', 'rl', ...) to a file or
  shipped name (default: the shipped policy of the controller's name).
  Raises ValueError for an unknown name or a policy that does not fit.
  """
  controllers = {}
  for name in names:
    if name not in ALL_CONTROLLERS:
      raise ValueError(
          _ERR_CONTROLLER.format(name=name, valid=list(ALL_CONTROLLERS))
      )
    if name == BASELINE or name in PURE_CPG_GAITS:
      policy = episodes.controller(
          'cpg', task, PURE_CPG_GAITS.get(name, gait), task_kwargs
      )
    else:
      policy = _learned_controller(
          name,
          policy_paths.get(name, name),
          task,
          OWN_GAITS.get(name, gait),
          task_kwargs,
      )
    policy.metadata = dict(policy.metadata, name=name)
    controllers[name] = policy
  return controllers


def _learned_controller(
    name: str,
    path: str,
    task: str,
    gait: str,
    task_kwargs: Mapping[str, object],
) -> policies.LinearPolicy:
  """The policy at `path` for controller `name`; ValueError unless it acts
  on that controller's action space (and, on the CPG, walks `gait`)."""
  policy = episodes.controller(path, task, gait, task_kwargs)
  if policy.action_space != ACTION_SPACES[name]:
    raise ValueError(
        _ERR_ACTION_SPACE.format(
            name=name,
            path=path,
            got=policy.action_space,
            expected=ACTION_SPACES[name],
        )
    )
  if policy.action_space == 'cpg' and policy.gait != gait:
    raise ValueError(
        _ERR_GAIT.format(name=name, path=path, got=policy.gait, expected=gait)
    )
  return policy


def evaluate(
    controllers: Mapping[str, policies.LinearPolicy],
    seeds: Sequence[int],
    steps: int,
    backend,
    progress: Optional[Callable[[int, int], None]] = None,
    difficulty: Optional[float] = None,
) -> list[episodes.EpisodeResult]:
  """Every controller on every terrain seed, in (controller, terrain) order
  (at terrain `difficulty`; None: the task's own)."""
  jobs = [
      episodes.EpisodeJob(name, policy, terrain, int(seed), steps, difficulty)
      for name, policy in controllers.items()
      for terrain, seed in enumerate(seeds)
  ]
  return backend.run(jobs, progress=progress)


def walk_cells(
    cells: Sequence[
        tuple[
            Mapping[str, object],
            Mapping[str, policies.LinearPolicy],
            Optional[float],
        ]
    ],
    seeds: Sequence[int],
    steps: int,
    backend,
    progress: Optional[Callable[[int, int], None]] = None,
) -> list[dict]:
  """Many evaluations in one run of the backend: each cell (its fields,
  its controllers, its difficulty) on every terrain seed. One row per
  episode: its figures, the cell's fields and its success."""
  jobs, fields = [], []
  for cell, controllers, difficulty in cells:
    for name, policy in controllers.items():
      for index, seed in enumerate(seeds):
        jobs.append(
            episodes.EpisodeJob(
                name, policy, index, int(seed), steps, difficulty
            )
        )
        fields.append(cell)
  results = backend.run(jobs, progress=progress)
  return [
      dict(result.row, **cell, success=succeeded(result.row))
      for result, cell in zip(results, fields)
  ]


def write_table(path: str, columns: Sequence[str], rows) -> None:
  """`rows` (dicts) as a CSV of `columns`; other keys are left out."""
  with open(path, 'w', newline='') as f:
    writer = csv.DictWriter(f, fieldnames=columns, extrasaction='ignore')
    writer.writeheader()
    writer.writerows(rows)


def succeeded(row: Mapping) -> bool:
  """Whether an episode's row (`episodes.EPISODE_COLUMNS`) is a success."""
  return bool(
      not row['died']
      and (row['termination'] == 'distance' or row['d_y'] >= SUCCESS_DISTANCE)
  )


def _finite(values: np.ndarray) -> np.ndarray:
  return values[np.isfinite(values)]


def summarise(
    results: Sequence[episodes.EpisodeResult],
    random_state: np.random.RandomState,
    columns: Sequence[str] = COMPARED,
) -> dict:
  """Per controller: the means of `columns` (Table 2's by default) with 95%
  intervals; paired tests against the pure CPG where it was walked.

  Roll and pitch are means over all steps of all episodes (step-weighted);
  the cost of transport is the mean over episodes that moved.
  """
  by_controller = collections.defaultdict(list)
  for result in results:
    by_controller[result.row['controller']].append(result.row)
  summary = {'controllers': {}, 'paired_vs_' + BASELINE: {}}
  for name, rows in by_controller.items():
    steps = np.array([r['steps'] for r in rows], dtype=float)
    entry = {
        'episodes': len(rows),
        'died': int(sum(r['died'] for r in rows)),
        'success': int(sum(succeeded(r) for r in rows)),
        'terminations': dict(
            collections.Counter(r['termination'] for r in rows)
        ),
    }
    for column in columns:
      values = np.array([r[column] for r in rows], dtype=float)
      weights = steps if column in ('mean_abs_roll', 'mean_abs_pitch') else None
      if column == 'cost_of_transport':
        values = _finite(values)
      if not len(values):
        entry[column] = {'mean': float('nan'), 'ci95': [float('nan')] * 2}
        continue
      entry[column] = {
          'mean': statistics.weighted_mean(values, weights),
          'ci95': list(
              statistics.bootstrap_interval(values, random_state, weights)
          ),
      }
    summary['controllers'][name] = entry
  baseline = sorted(by_controller.get(BASELINE, []), key=lambda r: r['terrain'])
  for name, rows in by_controller.items():
    if name == BASELINE or not baseline:
      continue
    rows = sorted(rows, key=lambda r: r['terrain'])
    summary['paired_vs_' + BASELINE][name] = {
        column: statistics.paired_difference(
            [r[column] for r in rows],
            [r[column] for r in baseline],
            random_state,
        )
        for column in columns
        if column != 'cost_of_transport'
    }
    summary.setdefault('mcnemar_vs_' + BASELINE, {})[name] = {
        outcome: statistics.mcnemar_exact(
            _outcome(rows, outcome), _outcome(baseline, outcome)
        )
        for outcome in OUTCOMES
    }
  return summary


def _outcome(rows, outcome: str) -> np.ndarray:
  return np.array(
      [succeeded(r) if outcome == 'success' else bool(r['died']) for r in rows]
  )


def _interval(entry: dict, spec: str) -> str:
  low, high = entry['ci95']
  return f"{entry['mean']:{spec}} [{low:{spec}}, {high:{spec}}]"


def table_markdown(summary: dict, num_terrains: int, steps: int) -> str:
  """Table 2's layout, ours with 95% intervals beside the paper's."""
  lines = [
      f'Ours: {num_terrains} terrains x {steps} control steps; mean '
      '[95% bootstrap interval]. Paper: 100 terrains x 5000 steps.',
      '',
      '| controller | Avg(d_y) m | Avg(abs d_x) m | Mean(abs roll) rad | '
      'Mean(abs pitch) rad | Died | Success | cost of transport |',
      '| --- | --- | --- | --- | --- | --- | --- | --- |',
  ]
  for name, entry in summary['controllers'].items():
    lines.append(
        f"| {name} | {_interval(entry['d_y'], '.3f')} | "
        f"{_interval(entry['abs_d_x'], '.3f')} | "
        f"{_interval(entry['mean_abs_roll'], '.4f')} | "
        f"{_interval(entry['mean_abs_pitch'], '.4f')} | "
        f"{entry['died']}/{entry['episodes']} | "
        f"{entry['success']}/{entry['episodes']} | "
        f"{_interval(entry['cost_of_transport'], '.2f')} |"
    )
    if name in PAPER_TABLE:
      d_y, d_x, roll, pitch, died = PAPER_TABLE[name]
      lines.append(
          f'| {name} (paper) | {d_y:.2f} | {d_x:.2f} | {roll:.3f} | '
          f'{pitch:.3f} | {died}/100 | | |'
      )
  paired = summary['paired_vs_' + BASELINE]
  if paired:
    lines += [
        '',
        f'Paired differences against {BASELINE} on the same '
        'terrains: mean [95% interval], Wilcoxon signed-rank p, '
        'pairs where it is larger / smaller.',
        '',
        '| controller | figure | difference | p | larger / smaller |',
        '| --- | --- | --- | --- | --- |',
    ]
    for name, columns in paired.items():
      for column, test in columns.items():
        lines.append(
            f"| {name} | {column} | {_interval(test, '.4f')} | "
            f"{test['wilcoxon_p']:.3g} | "
            f"{test['greater']} / {test['less']} |"
        )
  mcnemar = summary.get('mcnemar_vs_' + BASELINE)
  if mcnemar:
    lines += [
        '',
        f'Died and success against {BASELINE} on the same '
        'terrains: exact McNemar test (terrains where only this '
        f'controller / only {BASELINE} had the outcome). Success: '
        f'alive at the distance limit, or after at least '
        f'{SUCCESS_DISTANCE:g} m along +y.',
        '',
        '| controller | outcome | only this / only baseline | p |',
        '| --- | --- | --- | --- |',
    ]
    for name, outcomes in mcnemar.items():
      for outcome, test in outcomes.items():
        lines.append(
            f"| {name} | {outcome} | {test['only_first']} / "
            f"{test['only_second']} | {test['p']:.3g} |"
        )
  return '\n'.join(lines) + '\n'


def _write_csv(path: str, results: Sequence[episodes.EpisodeResult]) -> None:
  with open(path, 'w', newline='') as f:
    writer = csv.DictWriter(f, fieldnames=episodes.EPISODE_COLUMNS)
    writer.writeheader()
    for result in results:
      writer.writerow(result.row)


def histograms(
    results: Sequence[episodes.EpisodeResult],
) -> dict[str, np.ndarray]:
  """Per controller, counts of |roll| (row 0) and |pitch| (row 1) in
  `HISTOGRAM_EDGES` over all steps; beyond the last edge counts in the last
  bin."""
  counts = {}
  for result in results:
    name = result.row['controller']
    angles = np.minimum(np.abs(result.attitudes), HISTOGRAM_EDGES[-1])
    episode = np.stack(
        [np.histogram(angles[:, axis], HISTOGRAM_EDGES)[0] for axis in range(2)]
    )
    counts[name] = counts.get(name, 0) + episode
  return counts


SCENES = 'scene'  # evaluation.rrd's 3D episodes: scene/<controller>/world.
PER_TERRAIN = 'per_terrain'  # Static bar charts: per_terrain/<controller>/d_y.


def rerun_blueprint(
    controllers: Sequence[str], scenes: bool = False
) -> rrb.Blueprint:
  """evaluation.rrd's layout: Figure 8's attitude; per controller, d_y and
  |d_x| on each terrain and Figure 9's histograms (bar charts, which show
  on any timeline); and (with `scenes`) each controller walking Figure 8's
  terrain in 3D."""
  charts = []
  for name in controllers:
    charts += [
        rrb.BarChartView(
            origin=f'{PER_TERRAIN}/{name}/d_y',
            name=f'{name} d_y per terrain, m',
        ),
        rrb.BarChartView(
            origin=f'{PER_TERRAIN}/{name}/abs_d_x',
            name=f'{name} |d_x| per terrain, m',
        ),
        *(
            rrb.BarChartView(
                origin=f'figure9/{name}/abs_{axis}',
                name=f'{name} |{axis}| (Figure 9)',
            )
            for axis in ('roll', 'pitch')
        ),
    ]
  series = rrb.Vertical(
      rrb.TimeSeriesView(
          origin='figure8', name='Figure 8: roll and pitch on terrain 0'
      ),
      rrb.Grid(*charts, grid_columns=4),
      row_shares=[1, len(controllers)],
  )
  if not scenes:
    return rrb.Blueprint(series, collapse_panels=True)
  views = rrb.Tabs(
      *(
          recorder.scene_view(
              f'{SCENES}/{name}/',
              f'{name} on terrain {figures.FIGURE8_TERRAIN}',
          )
          for name in controllers
      )
  )
  return rrb.Blueprint(
      rrb.Horizontal(views, series, column_shares=[2, 3]),
      rrb.TimePanel(timeline='step', state='collapsed'),
      collapse_panels=True,
  )


def _write_rerun(
    path: str,
    results: Sequence[episodes.EpisodeResult],
    counts: Mapping[str, np.ndarray],
    scenes: Mapping[str, policies.LinearPolicy],
    difficulty: Optional[float],
) -> None:
  controllers = list(dict.fromkeys(r.row['controller'] for r in results))
  with rerun_log.RunLog(
      'hexapod_suite_evaluation',
      path,
      timeline='step',
      blueprint=rerun_blueprint(controllers, bool(scenes)),
  ) as log:
    for result in results:
      name, terrain = result.row['controller'], result.row['terrain']
      log.log_scalars(
          terrain,
          {
              f'distance/{name}': result.row['d_y'],
              f'offset/{name}': result.row['abs_d_x'],
          },
          timeline='terrain',
      )
      if terrain == figures.FIGURE8_TERRAIN:
        log.send_scalar_columns(
            np.arange(len(result.attitudes)),
            {
                f'figure8/{name}/roll': result.attitudes[:, 0],
                f'figure8/{name}/pitch': result.attitudes[:, 1],
            },
        )
        if name in scenes:
          # The same episode again, in a Composer env (== the batched one).
          recorder.record(
              scenes[name],
              result.row['seed'],
              result.row['steps'],
              log.under(f'{SCENES}/{name}'),
              difficulty=difficulty,
          )
    for name in controllers:
      rows = [r.row for r in results if r.row['controller'] == name]
      for column in ('d_y', 'abs_d_x'):
        log.log_bar_chart(
            f'{PER_TERRAIN}/{name}/{column}',
            np.array([row[column] for row in rows]),
        )
    for name, histogram in counts.items():
      log.log_bar_chart(f'figure9/{name}/abs_roll', histogram[0])
      log.log_bar_chart(f'figure9/{name}/abs_pitch', histogram[1])


def write_outputs(
    output_dir: str,
    results: Sequence[episodes.EpisodeResult],
    summary: dict,
    config: dict,
    timestep: float,
    scenes: Optional[Mapping[str, policies.LinearPolicy]] = None,
) -> None:
  """Writes every file of `OUTPUT_FILES`, all or none.

  `scenes` (controller name -> its policy) are walked again on Figure 8's
  terrain, recorded in 3D into evaluation.rrd.

  Each is written beside its path and renamed into place only when all of
  them are complete, summary.json last (`atomic_files.atomic_paths`), so an
  error leaves no partial set behind as if complete.
  """
  os.makedirs(output_dir, exist_ok=True)
  names = sorted(OUTPUT_FILES, key=lambda name: name != 'summary.json')
  with atomic_files.atomic_paths(
      [os.path.join(output_dir, name) for name in names]
  ) as temporaries:
    paths = dict(zip(names, temporaries))
    _write_csv(paths['results.csv'], results)
    with open(paths['summary.json'], 'w') as f:
      json.dump({'config': config, **summary}, f, indent=2)
    with open(paths['table.md'], 'w') as f:
      f.write(table_markdown(summary, config['num_terrains'], config['steps']))
    counts = histograms(results)
    _write_rerun(
        paths['evaluation.rrd'],
        results,
        counts,
        scenes or {},
        config.get('difficulty'),
    )
    figures.attitude_series(paths['figure8_attitude.png'], results, timestep)
    figures.distributions(
        paths['figure9_distributions.png'], counts, HISTOGRAM_EDGES
    )
    figures.distance_per_terrain(paths['distance_per_terrain.png'], results)
