"""The rhythm's disk cache: read only when the file proves itself, the same
bits as integrating, and never a reason for a CPG environment to fail."""

import os
import platform
import threading
import time
import zipfile

import numpy as np
import pytest

from hexapod_suite import cpg
from hexapod_suite import rhythm
from hexapod_suite import rhythm_cache

_PARAMS = cpg.HopfParameters()
_DT = 0.01
_ROWS = 400
# Rows 0-199 are the wave's, then a transition to the tripod: every column
# of the table (states, delays, stage) carries something.
_SWITCHING = ((0, cpg.gait('wave')), (200, cpg.gait('tripod')))
_CHECKSUM = rhythm_cache._checksum
try:
  from numpy._core import _multiarray_umath
except ImportError:  # numpy 1.
  from numpy.core import _multiarray_umath


def _table(schedule_):
  network = rhythm.Rhythm(schedule_, _PARAMS, _DT)
  return (
      *network.states(_ROWS),
      network.delays(_ROWS),
      network.transitioning(_ROWS),
  )


def _assert_same(a, b):
  for column_a, column_b in zip(a, b, strict=True):
    np.testing.assert_array_equal(column_a, column_b)
    assert column_a.dtype == column_b.dtype


@pytest.fixture(name='integrated', scope='module')
def _integrated(tmp_path_factory):
  """The rows integrated with no cache to read (its folder cannot be made)."""
  blocker = tmp_path_factory.mktemp('uncached') / 'a file'
  blocker.write_text('')
  with pytest.MonkeyPatch.context() as patch:
    patch.setenv(rhythm_cache.CACHE_VARIABLE, str(blocker / 'cache'))
    tables = {
        name: _table(schedule_)
        for name, schedule_ in (
            ('wave', cpg.gait('wave')),
            ('switching', _SWITCHING),
        )
    }
  assert not os.path.exists(blocker / 'cache')
  return tables


@pytest.fixture(name='cache')
def _cache(tmp_path, monkeypatch):
  monkeypatch.setenv(rhythm_cache.CACHE_VARIABLE, str(tmp_path))
  return tmp_path


def _only_file(folder):
  [path] = list(folder.iterdir())
  return path


def _read_without_integrating(monkeypatch, schedule_):
  """A new table (as in another process) that can only read the disk."""
  with monkeypatch.context() as patch:
    patch.setattr(cpg, 'step', None)
    return _table(schedule_)


def test_the_steady_rows_are_the_network_stepped(integrated):
  gait = cpg.gait('wave')
  ring = cpg.ring_coupling(cpg.coupling_phase_differences(gait.phases))
  x, y = cpg.initial_state(gait, _PARAMS)
  for step in range(_ROWS + 1):
    np.testing.assert_array_equal(integrated['wave'][0][step], x)
    np.testing.assert_array_equal(integrated['wave'][1][step], y)
    x, y = cpg.step(x, y, gait.duty_factor, ring, _PARAMS, _DT)


@pytest.mark.parametrize(
    'name, schedule_', [('wave', cpg.gait('wave')), ('switching', _SWITCHING)]
)
def test_a_later_process_reads_the_integrated_bits(
    integrated, cache, monkeypatch, name, schedule_
):
  _assert_same(_table(schedule_), integrated[name])
  assert _only_file(cache).suffix == '.npz'
  read = _read_without_integrating(monkeypatch, schedule_)
  _assert_same(read, integrated[name])
  assert not read[0].flags.writeable


def _stored(path):
  with np.load(path) as stored:
    return {name: stored[name] for name in stored.files}


def _save(path, fields):
  with open(path, 'wb') as f:
    np.savez(f, **fields)


def _checksummed(fields):
  """The checksum the cache's writer gives `fields`."""
  columns = {name: fields[name] for name in ('x', 'y', 'delays', 'stage')}
  return np.array(_CHECKSUM(str(fields['key']), columns))


def _row_changed(path):
  fields = _stored(path)
  fields['x'][300] = 0.123  # The checksum is the old one.
  _save(path, fields)


def _nan_row_checksummed(path):
  fields = _stored(path)
  fields['y'][250] = np.nan
  fields['checksum'] = _checksummed(fields)
  _save(path, fields)


def _stage_too_wide_checksummed(path):
  fields = _stored(path)
  fields['stage'] = np.pad(fields['stage'], ((0, 0), (0, 4)))
  fields['checksum'] = _checksummed(fields)
  _save(path, fields)


def _truncated(path):
  path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])


def _zip_of_other_things(path):
  path.unlink()
  with zipfile.ZipFile(path, 'w') as archive:
    archive.writestr('notes.txt', 'not a rhythm')


def _an_npy_table(path):
  """The cache's former format: an (n, 4, 6) .npy array at the path."""
  with open(path, 'wb') as f:
    np.save(f, np.zeros((_ROWS + 1, 4, 6)))


def _emptied(path):
  path.write_bytes(b'')


def _not_a_table(path):
  path.write_bytes(b'not a table')


def _a_directory(path):
  path.unlink()
  path.mkdir()
  (path / 'inside').write_text('')


@pytest.mark.parametrize(
    'damage',
    [
        _row_changed,
        _nan_row_checksummed,
        _stage_too_wide_checksummed,
        _truncated,
        _zip_of_other_things,
        _an_npy_table,
        _a_directory,
        _emptied,
        _not_a_table,
    ],
)
def test_a_damaged_file_is_computed_again_and_replaced(
    integrated, cache, monkeypatch, damage
):
  _table(_SWITCHING)
  path = _only_file(cache)
  damage(path)
  with monkeypatch.context() as patch:  # The damaged file is not taken.
    patch.setattr(cpg, 'step', None)
    with pytest.raises(TypeError):
      _table(_SWITCHING)
  _assert_same(_table(_SWITCHING), integrated['switching'])
  if path.is_dir():  # Left alone: a cache that cannot be written is slower.
    assert [p.name for p in path.iterdir()] == ['inside']
    assert _only_file(cache) == path
  else:  # Rewritten whole: a later process reads it.
    _assert_same(
        _read_without_integrating(monkeypatch, _SWITCHING),
        integrated['switching'],
    )


def test_a_file_of_another_key_renamed_to_the_path_is_not_taken(
    integrated, cache, monkeypatch
):
  # The switching schedule's file, whole and checksummed, at the wave's
  # path: their rows agree up to row 200, so only the key tells them apart.
  _table(_SWITCHING)
  theirs = _only_file(cache)
  _table(cpg.gait('wave'))
  [ours] = [p for p in cache.iterdir() if p != theirs]
  os.replace(theirs, ours)
  _assert_same(_table(cpg.gait('wave')), integrated['wave'])
  _assert_same(
      _read_without_integrating(monkeypatch, cpg.gait('wave')),
      integrated['wave'],
  )


def test_a_fifo_at_the_path_does_not_block(integrated, cache):
  _table(_SWITCHING)
  path = _only_file(cache)
  path.unlink()
  os.mkfifo(path)

  def unblock():  # Opens the other end if a reader is stuck on it.
    time.sleep(3)
    try:
      os.close(os.open(path, os.O_WRONLY | os.O_NONBLOCK))
    except OSError:
      pass  # Nobody reading: as it should be.

  threading.Thread(target=unblock, daemon=True).start()
  began = time.monotonic()
  _assert_same(_table(_SWITCHING), integrated['switching'])
  assert time.monotonic() - began < 2


@pytest.mark.parametrize('unwritable', ['under a file', 'read-only'])
def test_an_unwritable_cache_folder_only_costs_time(
    integrated, tmp_path, monkeypatch, unwritable
):
  if unwritable == 'under a file':
    (tmp_path / 'a file').write_text('')
    folder = tmp_path / 'a file' / 'cache'
  else:
    if os.geteuid() == 0:
      pytest.skip('root writes into read-only folders')
    folder = tmp_path / 'cache'
    folder.mkdir()
    folder.chmod(0o555)
  monkeypatch.setenv(rhythm_cache.CACHE_VARIABLE, str(folder))
  _assert_same(_table(_SWITCHING), integrated['switching'])
  assert not folder.exists() or not list(folder.iterdir())


def test_the_key_holds_numpy_and_the_cpu_it_dispatches_on(cache, monkeypatch):
  machine = rhythm_cache._numpy_machine()
  assert np.__version__ in machine and platform.machine() in machine
  enabled = [f for f, on in _multiarray_umath.__cpu_features__.items() if on]
  assert enabled and all(f in machine.split() for f in enabled)
  # Another machine's table is another file, and not read here.
  _table(cpg.gait('wave'))
  theirs = _only_file(cache)
  monkeypatch.setattr(
      rhythm_cache, '_numpy_machine', lambda: machine.replace(enabled[-1], '')
  )
  with monkeypatch.context() as patch:
    patch.setattr(cpg, 'step', None)
    with pytest.raises(TypeError):
      _table(cpg.gait('wave'))
  _table(cpg.gait('wave'))
  assert len(list(cache.iterdir())) == 2 and theirs.exists()
