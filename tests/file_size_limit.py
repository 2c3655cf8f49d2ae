"""Runs a binary as a full disk would stop it: under a file size limit.

With SIGXFSZ ignored, a write past RLIMIT_FSIZE fails with EFBIG, as one on
a full disk fails with ENOSPC: the same OSError path, without a tiny
filesystem to mount.
"""

import os
import subprocess
import sys

_WITH_LIMIT = """
import resource, runpy, signal, sys
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
resource.setrlimit(resource.RLIMIT_FSIZE, (int(sys.argv[1]),) * 2)
sys.argv = sys.argv[2:]
runpy.run_module(sys.argv[0], run_name='__main__', alter_sys=True)
"""


def run_module(
    module: str, flags, limit_bytes: int, timeout: float = 600
) -> subprocess.CompletedProcess:
  """`python -m module *flags` with files limited to `limit_bytes`."""
  return subprocess.run(
      [sys.executable, '-c', _WITH_LIMIT, str(limit_bytes), module, *flags],
      capture_output=True,
      text=True,
      timeout=timeout,
      env=dict(os.environ, MUJOCO_GL='egl'),
  )
