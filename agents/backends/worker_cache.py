"""What a worker process keeps between jobs: environments, engines and noise
tables, made on first use (`cached`)."""

from typing import Callable, Optional

_WORKER_CACHE = {}  # Per process.


def cached(key, make: Callable, keep: Optional[int] = None):
  """This process's object for `key`, made on first use and kept.

  With `keep`, at most that many objects of this key's kind (`key[0]`) stay:
  the least recently used is closed and dropped.
  """
  if key in _WORKER_CACHE:
    _WORKER_CACHE[key] = _WORKER_CACHE.pop(key)  # The most recent now.
    return _WORKER_CACHE[key]
  if keep is not None:
    same_kind = [k for k in _WORKER_CACHE if k[0] == key[0]]
    for old in same_kind[: max(0, len(same_kind) - keep + 1)]:
      dropped = _WORKER_CACHE.pop(old)
      if hasattr(dropped, 'close'):
        dropped.close()
  _WORKER_CACHE[key] = make()
  return _WORKER_CACHE[key]
