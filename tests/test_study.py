"""Studies: seeds trained and measured, resumed, and reported with rliable."""

import csv
import os
import subprocess
import sys

import numpy as np
import pytest
from scipy import stats

from agents import study as study_binary
from agents.ars import policies
from agents.ars import training
from agents.ars import update
from agents.ars import validation
from agents.backends import lanes
from agents.measuring import evaluation
from agents.studies import archive
from agents.studies import configs
from agents.studies import report
from agents.studies import runner

# Real processes, training runs or long episodes: not in `-m "not slow"`.
pytestmark = pytest.mark.slow

_VALIDATION = validation.ValidationConfig(
    every=1, terrains=2, steps=60, select=True
)
_TINY = configs.StudyConfig(
    'rl_cpg',
    'a tiny rl_cpg',
    train_config=lambda seed: training.TrainConfig(
        iterations=2,
        episode_length=40,
        seed=seed,
        hyperparameters=update.ARSConfig(
            num_directions=2, top_directions=2, step_size=0.05
        ),
        validation=_VALIDATION,
    ),
)
_PLAN = runner.Plan(num_terrains=3, steps=60, cpg_validation=_VALIDATION)


def _run(study, config, seeds, **kwargs):
  backend = lanes.BatchedBackend(1)
  try:
    runner.run(str(study), config, seeds, backend, _PLAN, **kwargs)
  finally:
    backend.close()


def _read(path):
  with open(path, newline='') as f:
    return list(csv.DictReader(f))


@pytest.fixture(scope='module')
def study(tmp_path_factory):
  path = tmp_path_factory.mktemp('study')
  _run(path, _TINY, [0, 1])
  _run(path, configs.config('cpg'), [0])
  return path


def test_every_seed_is_trained_validated_and_measured_at_each_setting(study):
  rows = _read(study / 'rl_cpg' / runner.RESULTS)
  cells = {(r['training_seed'], r['setting'], r['controller']) for r in rows}
  assert cells == {
      (seed, setting, name)
      for seed in ('0', '1')
      for setting in ('paper', 'hard')
      for name in ('rl_cpg', 'rl_cpg_last')
  }
  assert len(rows) == 2 * 2 * 2 * _PLAN.num_terrains
  curves = _read(study / 'rl_cpg' / runner.CURVES)
  assert [(c['seed'], c['iteration']) for c in curves] == [
      (s, i) for s in ('0', '1') for i in ('0', '1', '2')
  ]
  assert {c['setting'] for c in curves} == {'paper'}
  pure = _read(study / 'cpg' / runner.CURVES)
  assert [(c['setting'], c['env_steps']) for c in pure] == [
      ('paper', '0'),
      ('hard', '0'),
  ]
  # The pure CPG is the RL-CPG's starting policy: the same validation walk.
  assert pure[0]['distance_mean'] == curves[0]['distance_mean']


def test_a_seed_measured_in_the_study_walks_as_it_does_alone(study):
  policy = policies.read(str(study / 'rl_cpg' / 'seed_1' / training.POLICY))
  setting = configs.SETTINGS['hard']
  controller = evaluation.make_controllers(
      ['rl_cpg'],
      setting.task,
      'tripod',
      {'rl_cpg': str(study / 'rl_cpg' / 'seed_1' / training.POLICY)},
      setting.task_kwargs,
  )
  backend = lanes.BatchedBackend(1)
  alone = evaluation.evaluate(
      controller,
      evaluation.terrain_seeds(0, _PLAN.num_terrains),
      _PLAN.steps,
      backend,
      difficulty=setting.difficulty,
  )
  backend.close()
  rows = [
      r
      for r in _read(study / 'rl_cpg' / runner.RESULTS)
      if r['training_seed'] == '1'
      and r['setting'] == 'hard'
      and r['controller'] == 'rl_cpg'
  ]
  assert [float(r['d_y']) for r in rows] == [a.row['d_y'] for a in alone]
  assert policy.metadata['seed'] == 1


def test_a_study_stopped_during_training_goes_on_to_the_same_tables(
    tmp_path, study
):
  def stop(figures):
    if figures['iteration'] == 0:
      raise KeyboardInterrupt

  with pytest.raises(KeyboardInterrupt):
    _run(tmp_path, _TINY, [0, 1], train_report=stop)
  assert not (tmp_path / 'rl_cpg' / runner.RESULTS).exists()
  _run(tmp_path, _TINY, [0, 1])
  for name in (runner.RESULTS, runner.CURVES):
    again, first = (
        _read(tmp_path / 'rl_cpg' / name),
        _read(study / 'rl_cpg' / name),
    )
    for row in again + first:
      row.pop('wall_time_s', None)
    assert again == first, name


def test_a_finished_study_is_not_run_again(study):
  before = os.path.getmtime(
      study / 'rl_cpg' / 'seed_0' / 'evaluation_paper.csv'
  )
  lines = []
  _run(study, _TINY, [0], report=lines.append)
  assert all(line.endswith(('trained', 'measured')) for line in lines)
  assert (
      os.path.getmtime(study / 'rl_cpg' / 'seed_0' / 'evaluation_paper.csv')
      == before
  )


def test_the_report_is_rliable_s_statistics_of_the_runs(tmp_path, study):
  state = np.random.get_state()
  summary = report.write([str(study)], str(tmp_path / 'docs'), resamples=200)
  assert np.all(np.random.get_state()[1] == state[1])  # Left as it was.
  for name in report.OUTPUT_FILES:
    assert (tmp_path / 'docs' / name).stat().st_size > 0, name
  matrices = report.scores(report.read_results([str(study)]))
  for row in summary:
    d_y = matrices[(row['controller'], row['setting'])].d_y
    assert row['mean'] == pytest.approx(d_y.mean())
    assert row['iqm'] == pytest.approx(stats.trim_mean(d_y, 0.25, axis=None))
    assert row['iqm_low'] <= row['iqm'] <= row['iqm_high']
    if row['controller'] != 'cpg':
      # Against a single exact run: the fraction of (run, terrain) pairs
      # that walked farther, ties counting half.
      cpg = matrices[('cpg', row['setting'])].d_y
      expected = np.mean((d_y > cpg) + 0.5 * (d_y == cpg))
      assert row['p_improvement'] == pytest.approx(expected)

  def comparable(rows):  # NaN (a one-run prediction interval) == NaN.
    return [{k: None if v != v else v for k, v in row.items()} for row in rows]

  assert comparable(
      report.write([str(study)], str(tmp_path / 'again'), resamples=200)
  ) == comparable(summary)
  for row in summary:
    runs = matrices[(row['controller'], row['setting'])].d_y.mean(axis=1)
    if len(runs) > 1:  # A new seed's interval holds the seeds' mean.
      assert row['new_seed_low'] < runs.mean() < row['new_seed_high']
      assert row['new_seed_gain_low'] < row['new_seed_gain_high']
    else:
      assert np.isnan(row['new_seed_low'])
  seeds = _read(tmp_path / 'docs' / report.SEEDS_FILE)
  assert {(r['controller'], r['training_seed']) for r in seeds} >= {
      ('rl_cpg', '0'),
      ('rl_cpg', '1'),
      ('cpg', '0'),
  }


def test_the_record_holds_each_stored_seed_as_the_study_does(tmp_path, study):
  record = str(tmp_path / 'record')
  for seed in (1, 0):  # In either order, each seed's rows in place.
    archive.store(record, str(study), _TINY, seed)
  archive.store(record, str(study), _TINY, 1)  # Again: replaced, not added.
  for table in (runner.RESULTS, runner.CURVES):
    assert _read(tmp_path / 'record' / 'rl_cpg' / table) == _read(
        study / 'rl_cpg' / table
    ), table
  assert archive.seeds(record, _TINY) == {0, 1}


def test_a_seed_in_the_record_is_not_trained_again(tmp_path, study):
  record = str(tmp_path / 'record')
  archive.store(record, str(study), _TINY, 0)
  lines = []
  backend = lanes.BatchedBackend(1)
  try:
    archive.run(
        record,
        str(tmp_path / 'new'),
        _TINY,
        [0],
        backend,
        _PLAN,
        report=lines.append,
    )
  finally:
    backend.close()
  assert lines == [f'rl_cpg seed 0: measured, in {record}']
  assert not (tmp_path / 'new').exists()


def test_each_seed_is_read_from_the_last_folder_holding_it(tmp_path, study):
  record = tmp_path / 'record'
  archive.store(str(record), str(study), _TINY, 0)
  rows = _read(record / 'rl_cpg' / runner.RESULTS)
  for row in rows:
    row['d_y'] = '-1.0'
  with open(record / 'rl_cpg' / runner.RESULTS, 'w', newline='') as f:
    writer = csv.DictWriter(f, fieldnames=runner.RESULT_COLUMNS)
    writer.writeheader()
    writer.writerows(rows)
  merged = archive.merged_table(
      [str(record), str(study)], 'rl_cpg', runner.RESULTS
  )
  assert merged == _read(study / 'rl_cpg' / runner.RESULTS)
  merged = archive.merged_table(
      [str(study), str(record)], 'rl_cpg', runner.RESULTS
  )
  assert {r['d_y'] for r in merged if r['training_seed'] == '0'} == {'-1.0'}
  assert {r['training_seed'] for r in merged} == {'0', '1'}


def test_the_improvement_statistic_is_rliable_s_on_every_resample():
  from rliable import metrics  # noqa: PLC0415  The [study] extra.

  rng = np.random.RandomState(3)
  x = rng.normal(size=(4, 6)).round(1)  # Ties too.
  y = rng.normal(size=(2, 6)).round(1)
  for _ in range(20):
    pick_x, pick_y = rng.randint(0, 4, x.shape), rng.randint(0, 2, y.shape)
    resampled_x = x[pick_x, np.arange(6)]
    resampled_y = y[pick_y, np.arange(6)]
    assert report.probability_of_improvement(
        resampled_x, resampled_y
    ) == pytest.approx(
        metrics.probability_of_improvement(resampled_x, resampled_y)
    )
  low, high = report.improvement_interval(x, y, 500, np.random.RandomState(0))
  assert low <= metrics.probability_of_improvement(x, y) <= high


def test_sample_efficiency_reads_the_first_validation_past_each_line():
  curve = [
      {'env_steps': s, 'wall_time_s': s / 10, 'distance_mean': d}
      for s, d in ((0, 1.0), (100, 2.0), (200, 4.0), (300, 5.0))
  ]
  assert report.steps_to(curve, 2.0) == (100, 10.0)
  assert report.steps_to(curve, 4.5) == (300, 30.0)
  assert np.isnan(report.steps_to(curve, 6.0)[0])


def test_sample_efficiency_over_seeds_counts_the_runs_that_never_get_there():
  def run(seed, steps):
    row = {'controller': 'ars_joints', 'setting': 'paper'}
    row['training_seed'] = seed
    for column in ('steps_to_0.45_cpg', 'steps_to_0.9_cpg'):
      row[column] = steps
    row['steps_to_1.02_cpg'] = row['plateau_env_steps'] = float('nan')
    return row

  (summary,) = report.efficiency_summary(
      [run(0, 100.0), run(1, 300.0), run(2, float('nan'))]
  )
  assert summary['runs'] == 3 and summary['steps_to_0.45_cpg_runs'] == 2
  assert summary['steps_to_0.45_cpg'] == 200.0
  assert summary['steps_to_0.45_cpg_low'] == 0.0  # t(1) is wide: cut at 0.
  assert summary['steps_to_0.45_cpg_high'] > 300.0
  assert summary['steps_to_1.02_cpg_runs'] == 0
  assert np.isnan(summary['steps_to_1.02_cpg'])


def test_every_controller_has_its_own_line_in_both_figures():
  names = list(configs.CONFIGS)
  styles = {
      n: (str(report._style(n)['color']), report._style(n)['linestyle'])
      for n in names
  }
  assert len(set(styles.values())) == len(names)
  assert report._style('rl_cpg_last') == report._style('rl_cpg')
  for name, config in configs.CONFIGS.items():
    assert (styles[name][0] == 'k') == (not config.trains)


@pytest.mark.parametrize(
    'text, seeds', [('0-4', [0, 1, 2, 3, 4]), ('3', [3]), ('1,5-6', [1, 5, 6])]
)
def test_seeds_are_read_as_ranges_and_lists(text, seeds):
  assert study_binary.parse_seeds(text) == seeds


@pytest.mark.parametrize('text', ['a', '4-2', '-1', '1,1', '1-'])
def test_bad_seeds_are_refused(text):
  with pytest.raises(ValueError, match='--seeds'):
    study_binary.parse_seeds(text)


def test_the_study_binary_reports_a_study_it_does_not_hold(tmp_path):
  done = subprocess.run(
      [
          sys.executable,
          '-m',
          'agents.study',
          '--report',
          f'--study_dir={tmp_path}',
          f'--output_dir={tmp_path / "out"}',
          f'--archive_dir={tmp_path / "record"}',
      ],
      capture_output=True,
      text=True,
      check=False,
  )
  assert done.returncode == 1
  assert 'hold no measured configuration' in done.stderr


def test_every_configuration_validates_on_the_pure_cpg_s_terrains():
  for config in configs.CONFIGS.values():
    if config.trains:
      run = config.train_config(0)
      assert run.validation.enabled, config.name
      assert (run.validation.terrains, run.validation.steps) == (
          runner.Plan().cpg_validation.terrains,
          runner.Plan().cpg_validation.steps,
      ), config.name
      assert run.seed == 0


def test_each_configuration_validates_where_it_trains():
  assert (
      runner.validation_setting(configs.config('rl_cpg').train_config(0))
      == 'paper'
  )
  assert (
      runner.validation_setting(
          configs.config('rl_cpg_curriculum').train_config(0)
      )
      == 'hard'
  )
  assert (
      runner.validation_setting(
          training.TrainConfig(
              task='terrain_walk', terrain='steps', difficulty=0.3
          )
      )
      == 'steps@0.3'
  )


def test_sample_efficiency_of_each_finished_run_against_its_cpg():
  def row(config, seed, iteration, steps, distance):
    return {
        'config': config,
        'seed': float(seed),
        'setting': 'paper',
        'iteration': float(iteration),
        'env_steps': float(steps),
        'wall_time_s': steps / 1000,
        'distance_mean': distance,
        'falls': 0.0,
    }

  curves = [
      row('cpg', 0, 0, 0, 5.0),
      row('rl_cpg', 0, 0, 0, 5.0),
      row('rl_cpg', 0, 25, 400, 5.05),
      row('rl_cpg', 0, 50, 800, 5.2),
      row('rl_cpg', 1, 0, 0, 5.0),
  ]  # Still training: left out.
  (run,) = report.sample_efficiency(curves)
  assert (run['training_seed'], run['cpg_distance']) == (0, 5.0)
  assert run['steps_to_1.02_cpg'] == 800  # 5.1 m first passed at 800.
  assert run['steps_to_0.9_cpg'] == 0
  assert run['plateau_env_steps'] == 800  # 90% of the 0.2 m gain.


def test_the_committed_record_holds_the_committed_seed_table_s_runs():
  """docs/study_runs/ and docs/study_seeds.csv were measured apart; each
  seed both hold has the same mean distance to the last bit."""
  root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
  docs = os.path.join(root, 'docs')
  matrices = report.scores(
      report.read_results([os.path.join(docs, 'study_runs')])
  )
  table = {
      (r['controller'], r['setting'], int(r['training_seed'])): float(r['d_y'])
      for r in _read(os.path.join(docs, report.SEEDS_FILE))
  }
  both = 0
  for (name, setting), score in matrices.items():
    for i, seed in enumerate(score.seeds):
      if (name, setting, seed) in table:
        assert score.d_y[i].mean() == table[name, setting, seed]
        both += 1
  assert both >= 4  # The pure CPG and rl_cpg's seed 0 at both settings.
