"""Files that readers see whole or not at all.

Policies, checkpoints, recordings, evaluation outputs and the CPG's rhythm
cache are written to a temporary file beside their path, synced, and renamed
over it (`atomic_path`): a crash or Ctrl-C mid-write leaves the old file, or
none, never half of one.
"""

import contextlib
import os
import tempfile
from typing import Iterator


def _umask() -> int:
  mask = os.umask(0)
  os.umask(mask)
  return mask


@contextlib.contextmanager
def atomic_path(path: str) -> Iterator[str]:
  """A temporary path beside `path` to write to; on leaving the block
  without an error it is synced and renamed to `path`, and otherwise
  removed. Entering raises OSError where `path`'s folder cannot be written.
  """
  directory = os.path.dirname(os.path.abspath(path))
  # The extension stays last, for writers that choose a format by it.
  handle, temporary = tempfile.mkstemp(
      prefix=f'.{os.path.basename(path)}.',
      suffix='.partial' + os.path.splitext(path)[1], dir=directory)
  os.close(handle)
  try:
    yield temporary
    with open(temporary, 'rb') as f:
      os.fsync(f.fileno())
    os.chmod(temporary, 0o666 & ~_umask())  # As open() would have made it.
    os.replace(temporary, path)
  except BaseException:
    if os.path.exists(temporary):
      os.remove(temporary)
    raise
