"""Files that readers see whole or not at all, and folders with one writer.

Policies, checkpoints, recordings, evaluation outputs and the CPG's rhythm
cache are written to a temporary file beside their path, synced, renamed
over it and the rename synced (`atomic_path`): a crash, Ctrl-C or power cut
mid-write leaves the old file, or none, never half of one.

A training run or an evaluation holds its folder (`exclusive_directory`):
two processes writing one run's checkpoint would each overwrite the other's
iterations without a word.
"""

import contextlib
import errno
import fcntl
import json
import os
import secrets
import stat
import sys
from typing import Any, Iterator, Sequence

LOCK_FILE = '.lock'

_ERR_IN_USE = (
    '{directory!r} is in use by process {pid} ({command}); wait '
    'for it to end or choose another folder.'
)
_ERR_LOCK = 'Cannot lock the folder {directory!r}: {error}.'
_ERR_NOT_PRIVATE = (
    '{path!r} is {why}: what is loaded from it (a pickle '
    "runs code) could be anyone's; move it to a folder of "
    'your own.'
)


class DirectoryInUse(ValueError):
  """Another process holds the folder (`exclusive_directory`)."""


class WriteFailed(OSError):
  """A file could not be written (a full disk, a size limit, no such
  folder): the message names it, and whatever was there is intact."""

  def __str__(self) -> str:
    return f'Cannot write {self.filename!r}: {self.strerror}.'


def _failed(path: str, error: OSError) -> WriteFailed:
  """`error` as a WriteFailed naming `path` (not its temporary)."""
  return WriteFailed(error.errno, error.strerror or str(error), path)


def _new_temporary(path: str) -> str:
  """Creates an empty file beside `path` with the permissions open() would
  give `path` (0o666 less the umask, applied by the kernel: reading the
  umask would mean setting it, which races with other threads). A folder
  at `path` is IsADirectoryError: it could never be renamed over."""
  if os.path.isdir(path):
    raise IsADirectoryError(errno.EISDIR, os.strerror(errno.EISDIR), path)
  directory, name = os.path.split(os.path.abspath(path))
  # The extension stays last, for writers that choose a format by it.
  extension = os.path.splitext(name)[1]
  while True:
    temporary = os.path.join(
        directory, f'.{name}.{secrets.token_hex(4)}.partial{extension}'
    )
    try:
      os.close(os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666))
      return temporary
    except FileExistsError:
      continue


def check_writable(path: str) -> None:
  """Raises WriteFailed where a file cannot be made at `path` (no folder,
  no permission, a folder in its place), leaving nothing behind."""
  try:
    os.remove(_new_temporary(path))
  except OSError as error:
    raise _failed(path, error) from error


def _fsync_directory(directory: str) -> None:
  """Makes a rename in `directory` durable."""
  handle = os.open(directory, os.O_RDONLY)
  try:
    os.fsync(handle)
  finally:
    os.close(handle)


@contextlib.contextmanager
def atomic_path(path: str) -> Iterator[str]:
  """A temporary path beside `path` to write to; on leaving the block
  without an error it is synced and renamed to `path`, and otherwise
  removed. An OSError on entering (the folder cannot be written), in the
  block or in the sync is raised as WriteFailed naming `path`.
  """
  try:
    temporary = _new_temporary(path)
  except OSError as error:
    raise _failed(path, error) from error
  try:
    yield temporary
    with open(temporary, 'rb') as f:
      os.fsync(f.fileno())
    os.replace(temporary, path)
    _fsync_directory(os.path.dirname(os.path.abspath(path)))
  except BaseException as error:
    with contextlib.suppress(OSError):
      os.remove(temporary)
    if isinstance(error, OSError):
      raise _failed(path, error) from error
    raise


@contextlib.contextmanager
def atomic_paths(paths: Sequence[str]) -> Iterator[list[str]]:
  """`atomic_path` for a set of files written together: all are renamed
  into place only when every one is complete, `paths[0]` last and removed
  first, so where `paths[0]` is new, so is the rest of the set."""
  with contextlib.ExitStack() as stack:
    # Entered first, left last.
    temporaries = [stack.enter_context(atomic_path(path)) for path in paths]
    yield temporaries
    if os.path.exists(paths[0]):
      os.remove(paths[0])


def write_text(path: str, text: str) -> None:
  """Writes `text` to `path` atomically."""
  with atomic_path(path) as temporary:
    with open(temporary, 'w') as f:
      f.write(text)


def write_json(path: str, value: Any) -> None:
  """Writes `value` as indented JSON to `path` atomically."""
  write_text(path, json.dumps(value, indent=2))


def check_private(path: str) -> None:
  """Raises ValueError unless `path` is this user's and nobody else can
  write it: unpickling a file runs code, so a file that another user could
  have put or changed (a world-writable /tmp folder) is refused."""
  info = os.stat(path)
  if info.st_uid != os.getuid():
    raise ValueError(
        _ERR_NOT_PRIVATE.format(
            path=path, why=f'owned by user {info.st_uid}, not you'
        )
    )
  if info.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
    raise ValueError(
        _ERR_NOT_PRIVATE.format(path=path, why='writable by other users')
    )


def _holder(lock_path: str) -> dict:
  try:
    with open(lock_path) as f:
      return json.load(f)
  except (OSError, ValueError):
    return {}


@contextlib.contextmanager
def exclusive_directory(directory: str) -> Iterator[None]:
  """Holds `directory` (made if missing) for this process for the block.

  The hold is an flock on `directory/.lock`, so it ends with the process
  however that ends; the file names the holder, for the message another
  process gets, and is removed on leaving the block. Raises DirectoryInUse
  where another process holds it, ValueError where it cannot be locked.
  """
  lock_path = os.path.join(directory, LOCK_FILE)
  try:
    os.makedirs(directory, exist_ok=True)
    while True:
      handle = os.open(lock_path, os.O_RDWR | os.O_CREAT, 0o666)
      try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
      except OSError as error:
        os.close(handle)
        if error.errno not in (errno.EAGAIN, errno.EACCES):
          raise
        holder = _holder(lock_path)
        raise DirectoryInUse(
            _ERR_IN_USE.format(
                directory=directory,
                pid=holder.get('pid', '?'),
                command=holder.get('command', 'unknown'),
            )
        ) from None
      # A holder that was leaving may have removed the file we locked:
      # then the lock guards nothing, and we take the new file's.
      try:
        same = os.stat(lock_path).st_ino == os.fstat(handle).st_ino
      except FileNotFoundError:
        same = False
      if same:
        break
      os.close(handle)
  except DirectoryInUse:
    raise
  except OSError as error:
    raise ValueError(
        _ERR_LOCK.format(directory=directory, error=error.strerror or error)
    ) from error
  try:
    with contextlib.suppress(OSError):  # The hold needs no name to work.
      os.ftruncate(handle, 0)
      os.write(
          handle,
          json.dumps(
              {'pid': os.getpid(), 'command': ' '.join(sys.argv)}
          ).encode(),
      )
    yield
  finally:
    with contextlib.suppress(OSError):
      os.remove(lock_path)
    os.close(handle)  # Closing releases the lock, after the removal.
