"""RunLog writes real .rrd files that read back exactly as they were logged."""

import os
import signal
import subprocess
import sys

import numpy as np
import pytest
import rerun as rr

from agents.recording import rerun_log

_RERUN = os.path.join(os.path.dirname(sys.executable), 'rerun')
_ROWS = 50
_LATE_START = 10  # First step of the series that starts late.


def _row(step: int) -> dict[str, float]:
  """Three series; 'reward_terms/forward' starts at _LATE_START, one NaN."""
  row = {
      'return/mean': 0.5 * step - 3.0,
      'return/std': float('nan') if step == 7 else 1.0 / (step + 1),
  }
  if step >= _LATE_START:
    row['reward_terms/forward'] = np.float32(step) ** 2
  return row


def _expected(steps) -> dict[str, tuple[np.ndarray, np.ndarray]]:
  series = {}
  for step in steps:
    for path, value in _row(step).items():
      series.setdefault(path, ([], []))
      series[path][0].append(step)
      series[path][1].append(float(value))
  return {path: (np.array(s), np.array(v)) for path, (s, v) in series.items()}


def _assert_series_equal(actual, expected):
  assert sorted(actual) == sorted(expected)
  for path, (steps, values) in expected.items():
    np.testing.assert_array_equal(actual[path][0], steps, err_msg=path)
    np.testing.assert_array_equal(actual[path][1], values, err_msg=path)


def test_rows_read_back_exactly(tmp_path):
  path = str(tmp_path / 'run.rrd')
  with rerun_log.RunLog('test_run', path) as log:
    for step in range(_ROWS):
      log.log_scalars(step, _row(step))
  series = rerun_log.read_scalars(path)
  _assert_series_equal(series, _expected(range(_ROWS)))
  assert series['reward_terms/forward'][0][0] == _LATE_START
  assert np.isnan(series['return/std'][1][7])


def test_file_passes_rrd_verify(tmp_path):
  path = str(tmp_path / 'run.rrd')
  log = rerun_log.RunLog('test_run', path)
  for step in range(_ROWS):
    log.log_scalars(step, _row(step))
  log.close()
  # Only a finished file has a footer; `store()` refuses a file without one.
  assert len(rr.chunk.RrdReader(path).store()) > 0
  if not os.path.exists(_RERUN):
    pytest.skip(f'no rerun executable at {_RERUN}')
  result = subprocess.run(
      [_RERUN, 'rrd', 'verify', path],
      capture_output=True,
      text=True,
      timeout=120,
  )
  assert result.returncode == 0, result.stdout + result.stderr


def test_flush_midway_keeps_every_row_once(tmp_path):
  path = str(tmp_path / 'run.rrd')
  log = rerun_log.RunLog('test_run', path)
  for step in range(_ROWS):
    log.log_scalars(step, _row(step))
    if step == 20:
      log.flush()
      log.flush()  # Nothing new: must send nothing.
  log.close()
  log.close()
  _assert_series_equal(rerun_log.read_scalars(path), _expected(range(_ROWS)))


@pytest.mark.filterwarnings('ignore:RRD file has no footer')  # Still open.
def test_the_file_is_written_whole_on_close(tmp_path):
  path = tmp_path / 'run.rrd'
  log = rerun_log.RunLog('test_run', str(path))
  for step in range(5):
    log.log_scalars(step, _row(step))
  log.flush()
  log.log_scalars(5, _row(5))
  assert not path.exists()
  log.close()
  _assert_series_equal(rerun_log.read_scalars(str(path)), _expected(range(6)))


def test_two_logs_in_one_process_write_separate_files(tmp_path):
  first_path, second_path = str(tmp_path / 'a.rrd'), str(tmp_path / 'b.rrd')
  first = rerun_log.RunLog('test_run', first_path)
  second = rerun_log.RunLog('test_run', second_path, timeline='epoch')
  for step in range(_ROWS):
    first.log_scalars(step, {'loss': float(step)})
    second.log_scalars(step, {'loss': -float(step), 'accuracy': 0.01 * step})
  first.close()
  second.close()
  steps = np.arange(_ROWS)
  _assert_series_equal(
      rerun_log.read_scalars(first_path), {'loss': (steps, steps.astype(float))}
  )
  _assert_series_equal(
      rerun_log.read_scalars(second_path, timeline='epoch'),
      {
          'loss': (steps, -steps.astype(float)),
          'accuracy': (steps, 0.01 * steps),
      },
  )


@pytest.mark.parametrize(
    'values',
    [
        {'return/mean': 'high'},
        {'return/mean': None},
        {'return/mean': True},
        {'return/mean': 1 + 2j},
        {'': 1.0},
        {'/': 1.0},
        {'a//b': 1.0},
        {'has space': 1.0},
        {3: 1.0},
    ],
)
def test_bad_input_raises_value_error(tmp_path, values):
  path = str(tmp_path / 'run.rrd')
  with rerun_log.RunLog('test_run', path) as log:
    log.log_scalars(0, {'return/mean': 1.0})
    with pytest.raises(ValueError):
      log.log_scalars(1, {'return/std': 2.0, **values})
  # A rejected row leaves nothing behind, not even its valid values.
  _assert_series_equal(
      rerun_log.read_scalars(path),
      {'return/mean': (np.array([0]), np.array([1.0]))},
  )


def test_non_integer_step_and_closed_log_raise(tmp_path):
  log = rerun_log.RunLog('test_run', str(tmp_path / 'run.rrd'))
  with pytest.raises(ValueError, match='not an integer'):
    log.log_scalars(1.5, {'loss': 1.0})
  log.close()
  with pytest.raises(RuntimeError, match='closed'):
    log.log_scalars(0, {'loss': 1.0})


def test_columns_and_timelines_read_back(tmp_path):
  path = str(tmp_path / 'columns.rrd')
  with rerun_log.RunLog('test', path, timeline='step') as log:
    log.send_scalar_columns(
        np.arange(5), {'a/b': np.arange(5) * 0.5}, seconds=np.arange(5) * 0.01
    )
    log.log_scalars(3, {'per_terrain': 7.0}, timeline='terrain')
    log.send_columns(
        'points',
        np.arange(2),
        rr.Points3D.columns(positions=np.arange(9.0).reshape(3, 3)).partition(
            [1, 2]
        ),
    )
    log.log_static('mesh', rr.Points3D([[0, 0, 0]]))
    with pytest.raises(ValueError, match='3 values for 5 steps'):
      log.send_scalar_columns(np.arange(5), {'c': np.zeros(3)})
  steps, values = rerun_log.read_scalars(path, timeline='step')['a/b']
  np.testing.assert_array_equal(steps, np.arange(5))
  np.testing.assert_allclose(values, np.arange(5) * 0.5)
  per_terrain = rerun_log.read_scalars(path, timeline='terrain')
  assert list(per_terrain) == ['per_terrain']
  np.testing.assert_array_equal(per_terrain['per_terrain'][0], [3])
  np.testing.assert_array_equal(per_terrain['per_terrain'][1], [7.0])
  points = rerun_log.read_columns(path, 'points')
  np.testing.assert_array_equal(points['step'], [0, 1])
  assert [len(p) for p in points['Points3D:positions']] == [1, 2]
  assert 'mesh' in rerun_log.static_entity_paths(path)


def test_a_view_under_a_prefix_writes_there_into_the_same_file(tmp_path):
  path = str(tmp_path / 'under.rrd')
  with rerun_log.RunLog('test', path, timeline='step') as log:
    episode = log.under('scene/cpg')
    episode.log_scalars(0, {'reward/total': 1.5})
    episode.under('world').log_static('terrain', rr.Points3D([[0, 0, 0]]))
    episode.send_scalar_columns(np.arange(3), {'attitude/roll': np.ones(3)})
    log.log_scalars(0, {'distance/cpg': 2.0})
    with pytest.raises(ValueError, match='Entity path'):
      log.under('bad prefix')
  assert set(rerun_log.read_scalars(path, timeline='step')) == {
      'scene/cpg/reward/total',
      'scene/cpg/attitude/roll',
      'distance/cpg',
  }
  assert 'scene/cpg/world/terrain' in rerun_log.static_entity_paths(path)


_LOG_UNDER_A_FILE_SIZE_LIMIT = """
import resource, signal, sys
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # Writes then fail: EFBIG.
resource.setrlimit(resource.RLIMIT_FSIZE, (20_000, 20_000))
from agents.recording import rerun_log
from hexapod_suite import atomic_files
try:
  with atomic_files.atomic_path(sys.argv[1]) as temporary:
    with rerun_log.RunLog('limited', temporary) as log:
      for step in range(20_000):
        log.log_scalars(step, {'a/b': float(step)})
except atomic_files.WriteFailed as error:
  print(error)
"""


def test_a_file_rerun_cannot_write_is_a_write_failure_naming_it(tmp_path):
  """Rerun's own file writer says 'File-writer thread shut down
  prematurely', or its flush blocks for ever."""
  path = tmp_path / 'curves.rrd'
  result = subprocess.run(
      [sys.executable, '-c', _LOG_UNDER_A_FILE_SIZE_LIMIT, str(path)],
      capture_output=True,
      text=True,
      timeout=120,
  )
  assert result.returncode == 0, result.stderr
  assert result.stdout == f"Cannot write '{path}': File too large.\n"
  assert os.listdir(tmp_path) == []


def test_a_ctrl_c_while_the_log_closes_is_raised_not_lost(
    tmp_path, monkeypatch
):
  """Rerun's stream finaliser sweeps its orphaned recordings; a Ctrl-C that
  lands there is one Python prints and drops ("Exception ignored in
  __del__"), and a training run so interrupted kept going."""
  sweep = rr.recording_stream.bindings.disconnect_orphaned_recordings

  def interrupted_sweep():
    signal.raise_signal(signal.SIGINT)
    sweep()

  monkeypatch.setattr(
      rr.recording_stream.bindings,
      'disconnect_orphaned_recordings',
      interrupted_sweep,
  )
  log = rerun_log.RunLog('test', str(tmp_path / 'run.rrd'))
  log.log_scalars(0, {'return/mean': 1.0})
  with pytest.raises(KeyboardInterrupt):
    log.close()
  assert os.path.exists(tmp_path / 'run.rrd')
