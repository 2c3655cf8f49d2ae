"""How the suite's per-step formulas run: compiled by numba, cached on disk.

A control step evaluates the observation, the CPG mapping and inverse
kinematics, the reward terms and the termination: over a hundred small array
operations, too many to dispatch one by one from numpy next to a batch's
physics (docs/decisions/compiled-formulas.md). A compiled formula is one
call for one robot (the Composer task) or for a batch (the batched engine)
alike, and it is still the one implementation both use.

Compiled formulas take arrays and numbers, not lists; their arithmetic is
IEEE's, operation by operation as written (no fast-math), and their
transcendental functions are the C library's.

The disk cache is keyed by the source of every module a formula may call.
Numba's own cache is stamped by the formula's file alone, and compiled code
holds the code of the formulas it calls in other modules: after an edit of
`rewards.total_reward`, `transition._step_arrays` would load the old sum.
Here each formula's cache lives in a folder named by a hash of every `.py`
file of this package and of the formula's own folder, so that any edit (or
an upgrade in place) compiles afresh, and code compiled from other sources
is never read.
"""

import contextlib
import functools
import glob
import hashlib
import os
import shutil
from typing import Callable, Optional

import numba
from numba.core import caching
from numba.core import dispatcher

_PACKAGE_DIRECTORY = os.path.dirname(os.path.abspath(__file__))
# A cache folder is this prefix and the first hex digits of its sources' hash.
_FOLDER_PREFIX = 'formulas-'
_FOLDER_HASH_DIGITS = 16
# Cache folders kept per parent folder: the current sources' and those of the
# last few other versions (a branch checked out and back); older ones go.
_KEPT_FOLDERS = 4


@functools.cache
def _sources_hash(directory: str) -> str:
  """SHA-256 of the names and contents of the package's `.py` files and of
  those in `directory` (a formula's folder), once per process and folder.

  Names are relative to the package, so that a tree moved elsewhere with its
  `__pycache__` keeps its cache.
  """
  paths = set(
      glob.glob(os.path.join(_PACKAGE_DIRECTORY, '**', '*.py'), recursive=True)
  )
  paths.update(glob.glob(os.path.join(directory, '*.py')))
  digest = hashlib.sha256()
  for name in sorted(
      os.path.relpath(path, _PACKAGE_DIRECTORY) for path in paths
  ):
    with open(os.path.join(_PACKAGE_DIRECTORY, name), 'rb') as f:
      content = f.read()
    for part in (name.encode(), content):
      digest.update(len(part).to_bytes(8, 'little'))
      digest.update(part)
  return digest.hexdigest()


@functools.cache
def _prune(parent: str, current: str) -> None:
  """Removes the cache folders in `parent` but `current` and the most
  recently used others (`_KEPT_FOLDERS` in all), once per process."""
  try:
    os.utime(os.path.join(parent, current))  # Used now.
    others = [
        (entry.stat().st_mtime, entry.path)
        for entry in os.scandir(parent)
        if entry.is_dir()
        and entry.name.startswith(_FOLDER_PREFIX)
        and entry.name != current
    ]
  except OSError:  # Another process pruned at once: it keeps the recent.
    return
  for _, path in sorted(others, reverse=True)[_KEPT_FOLDERS - 1 :]:
    # A process reading it finds no cache and compiles.
    shutil.rmtree(path, ignore_errors=True)


class _SourceKeyedLocator:
  """Puts a numba locator's cache in a folder named by `_sources_hash`, and
  stamps its index with the whole hash.

  A mixin, put before one of numba's locators in a class's bases: that
  locator sets `_py_file` and has the `get_cache_path` extended here.
  """

  _py_file: str  # The formula's source file.

  def get_source_stamp(self) -> str:
    return _sources_hash(os.path.dirname(os.path.abspath(self._py_file)))

  def get_cache_path(self) -> str:
    # Numba's locator after this mixin has it; mypy cannot see past a mixin.
    numba_path = super().get_cache_path()  # type: ignore[misc]
    return os.path.join(
        numba_path,
        _FOLDER_PREFIX + self.get_source_stamp()[:_FOLDER_HASH_DIGITS],
    )

  @classmethod
  def from_function(cls, py_func, py_file):
    locator = super().from_function(py_func, py_file)
    if locator is not None:  # Its folder exists and is writable.
      _prune(*os.path.split(locator.get_cache_path()))
    return locator


# Numba's chain for files on disk, in its order: NUMBA_CACHE_DIR if the user
# set it, else `__pycache__` beside the source if writable, else the user-wide
# cache folder.
class _UserProvidedLocator(
    _SourceKeyedLocator, caching.UserProvidedCacheLocator
):
  pass


class _InTreeLocator(_SourceKeyedLocator, caching.InTreeCacheLocator):
  pass


class _UserWideLocator(_SourceKeyedLocator, caching.UserWideCacheLocator):
  pass


class _SourceKeyedCacheImpl(caching.CompileResultCacheImpl):
  _locator_classes = [_UserProvidedLocator, _InTreeLocator, _UserWideLocator]


class _SourceKeyedCache(caching.FunctionCache):
  """Numba's cache of compile results, in the source-keyed folders."""

  _impl_class = _SourceKeyedCacheImpl

  def save_overload(self, sig, data):
    # A cache that cannot be written (a full disk, a file size limit, a
    # folder another process pruned) is only slower: the next process
    # compiles again. Numba writes its files whole, then renames them.
    with contextlib.suppress(OSError):
      super().save_overload(sig, data)


def cache_folder(compiled_formula: Callable) -> Optional[str]:
  """The folder holding `compiled_formula`'s compiled code (`formula`'s
  result), or None where nothing is compiled (NUMBA_DISABLE_JIT)."""
  if not isinstance(compiled_formula, dispatcher.Dispatcher):
    return None
  # Numba keeps its cache's folder private; `formula` set the cache.
  return compiled_formula._cache._cache_path  # type: ignore[attr-defined]  # noqa: SLF001


def formula(function: Callable) -> Callable:
  """Compiles `function` (numpy code on arrays of any leading shape).

  Each argument type is compiled once per machine and version of the
  sources and kept in `__pycache__` (or numba's user cache), so a new
  process loads it instead of compiling. Division by zero gives inf or nan,
  as in numpy.
  """
  compiled = numba.njit(error_model='numpy')(function)
  if isinstance(compiled, dispatcher.Dispatcher):  # Not NUMBA_DISABLE_JIT.
    # What `cache=True` does (`Dispatcher.enable_caching`), in keyed folders.
    # Numba keeps `_cache` private, and its stubs leave it out.
    compiled._cache = _SourceKeyedCache(function)  # type: ignore[attr-defined]  # noqa: SLF001
  return compiled
