"""Atomic writes: a reader sees the old file or the new one, never part."""

import os
import stat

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
