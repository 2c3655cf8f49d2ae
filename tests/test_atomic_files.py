"""Atomic writes: a reader sees the old file or the new one, never part."""

import json
import os
import stat
import subprocess
import sys

import processes
import pytest

from hexapod_suite import atomic_files


def test_the_file_appears_whole_with_the_usual_permissions(tmp_path):
  path = tmp_path / 'policy.npz'
  with atomic_files.atomic_path(str(path)) as temporary:
    assert temporary.endswith('.npz') and temporary != str(path)
    with open(temporary, 'w') as f:
      f.write('new')
    assert not path.exists()
  assert path.read_text() == 'new'
  assert os.listdir(tmp_path) == ['policy.npz']
  mask = os.umask(0)
  os.umask(mask)
  assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~mask


def test_an_error_keeps_the_old_file_and_leaves_nothing_else(tmp_path):
  path = tmp_path / 'curves.rrd'
  path.write_text('old')
  with pytest.raises(KeyboardInterrupt):
    with atomic_files.atomic_path(str(path)) as temporary:
      with open(temporary, 'w') as f:
        f.write('half')
      raise KeyboardInterrupt
  assert path.read_text() == 'old'
  assert os.listdir(tmp_path) == ['curves.rrd']


def test_an_unwritable_folder_fails_on_entry(tmp_path):
  with pytest.raises(OSError):
    with atomic_files.atomic_path(str(tmp_path / 'missing' / 'file.csv')):
      pass


def test_no_umask_is_read_so_no_thread_sees_it_changed(tmp_path, monkeypatch):
  """Reading the umask means setting it for a moment, which another thread's
  open() would then use; the kernel applies it instead."""

  def umask(mask):
    raise AssertionError(f'os.umask({mask:o}) called')

  monkeypatch.setattr(os, 'umask', umask)
  with atomic_files.atomic_path(str(tmp_path / 'a.json')) as temporary:
    with open(temporary, 'w') as f:
      f.write('{}')
  assert (tmp_path / 'a.json').read_text() == '{}'


def test_the_rename_is_synced_in_its_folder(tmp_path, monkeypatch):
  synced = []
  fsync = os.fsync

  def recording_fsync(handle):
    synced.append(
        (
            stat.S_ISDIR(os.fstat(handle).st_mode),
            os.path.exists(tmp_path / 'b.csv'),
        )
    )
    fsync(handle)

  monkeypatch.setattr(os, 'fsync', recording_fsync)
  atomic_files.write_text(str(tmp_path / 'b.csv'), 'x')
  # The file before the rename, then its folder after it.
  assert synced == [(False, False), (True, True)]


def test_write_json_is_whole_and_leaves_no_temporary(tmp_path):
  atomic_files.write_json(str(tmp_path / 'c.json'), {'a': [1, 2]})
  assert json.loads((tmp_path / 'c.json').read_text()) == {'a': [1, 2]}
  assert os.listdir(tmp_path) == ['c.json']


def test_a_second_process_is_refused_naming_the_holder(tmp_path):
  directory = tmp_path / 'run'
  holder = processes.hold_directory(directory)
  try:
    second = subprocess.run(
        [sys.executable, '-c', processes.HOLD_DIRECTORY, str(directory)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert second.returncode != 0
    last = second.stderr.strip().splitlines()[-1]
    assert last.startswith('hexapod_suite.atomic_files.DirectoryInUse:')
    assert f'in use by process {holder.pid}' in last
    assert str(directory) in last
    with pytest.raises(atomic_files.DirectoryInUse, match=str(holder.pid)):
      with atomic_files.exclusive_directory(str(directory)):
        pass
  finally:
    holder.kill()
    holder.wait()
  # A killed holder holds nothing: its lock ended with it.
  with atomic_files.exclusive_directory(str(directory)):
    assert os.listdir(directory) == [atomic_files.LOCK_FILE]
  assert os.listdir(directory) == []


def test_holds_in_turn_leave_the_folder_as_they_found_it(tmp_path):
  for _ in range(2):
    with atomic_files.exclusive_directory(str(tmp_path / 'new' / 'run')):
      pass
  assert os.listdir(tmp_path / 'new' / 'run') == []


def test_a_folder_that_cannot_be_made_is_a_value_error(tmp_path):
  (tmp_path / 'file').write_text('')
  with pytest.raises(ValueError, match='Cannot lock the folder'):
    with atomic_files.exclusive_directory(str(tmp_path / 'file' / 'run')):
      pass


def test_only_a_folder_of_ones_own_passes_as_private(tmp_path):
  folder = tmp_path / 'model'
  folder.mkdir(mode=0o700)
  atomic_files.check_private(str(folder))
  os.chmod(folder, 0o777)  # As a /tmp-like folder is.
  with pytest.raises(ValueError, match='writable by other users'):
    atomic_files.check_private(str(folder))


@pytest.mark.skipif(os.getuid() != 0, reason='Giving a file away needs root.')
def test_a_file_another_user_owns_is_not_private(tmp_path):
  path = tmp_path / 'normalizer.pkl'
  path.write_bytes(b'')
  os.chown(path, 12345, -1)
  with pytest.raises(ValueError, match='owned by user 12345, not you'):
    atomic_files.check_private(str(path))


@pytest.mark.parametrize(
    'start',
    [
        atomic_files.check_writable,
        lambda path: atomic_files.atomic_path(path).__enter__(),
    ],
)
def test_a_folder_at_the_path_fails_before_anything_is_written(tmp_path, start):
  (tmp_path / 'episode.rrd').mkdir()
  with pytest.raises(atomic_files.WriteFailed, match='Is a directory'):
    start(str(tmp_path / 'episode.rrd'))
  assert os.listdir(tmp_path) == ['episode.rrd']
