"""The process tree, read from /proc, for the tests that end a trainer and
look for what it left behind."""

import os
import subprocess
import sys
import time


def _stat(pid) -> list[str]:
  """The fields of /proc/pid/stat after the command name (state, parent,
  ...)."""
  with open(f'/proc/{pid}/stat') as f:
    return f.read().rsplit(')', 1)[1].split()


def children(pid: int) -> list[int]:
  """Live (not zombie) processes whose parent is `pid`."""
  found = []
  for entry in os.listdir('/proc'):
    if not entry.isdigit():
      continue
    try:
      state, parent = _stat(entry)[:2]
    except OSError:
      continue
    if int(parent) == pid and state != 'Z':
      found.append(int(entry))
  return found


def descendants(pid: int) -> list[int]:
  """Live children of `pid`, their children, and so on."""
  found, parents = [], [pid]
  while parents:
    found_now = [child for parent in parents for child in children(parent)]
    found.extend(found_now)
    parents = found_now
  return found


def alive(pids: list[int]) -> list[int]:
  living = []
  for pid in pids:
    try:
      if _stat(pid)[0] != 'Z':
        living.append(pid)
    except OSError:
      pass
  return living


def command(pid: int) -> str:
  try:
    with open(f'/proc/{pid}/cmdline', 'rb') as f:
      return f.read().replace(b'\0', b' ').decode()
  except OSError:
    return ''


def wait_until_gone(pids: list[int], timeout_s: float) -> list[int]:
  """The processes of `pids` still alive after up to `timeout_s`."""
  deadline = time.time() + timeout_s
  while alive(pids) and time.time() < deadline:
    time.sleep(0.2)
  return alive(pids)


def start_trainer(logdir, backend: str, ready, stdout=subprocess.DEVNULL):
  """A long training run with two workers, once `ready(its pid)` is true."""
  trainer = subprocess.Popen(
      [
          sys.executable,
          '-m',
          'agents.train',
          f'--logdir={logdir}',
          '--iterations=1000',
          '--episode_length=200',
          f'--backend={backend}',
          '--num_workers=2',
          '--validate_every=0',
      ],
      stdout=stdout,
      stderr=subprocess.DEVNULL,
  )
  deadline = time.time() + 120
  while time.time() < deadline:
    if ready(trainer.pid):
      return trainer
    time.sleep(0.2)
  trainer.kill()
  raise AssertionError('the workers did not start')


# Holds the folder argv[1] (atomic_files.exclusive_directory) until killed.
HOLD_DIRECTORY = """
import sys, time
from hexapod_suite import atomic_files
with atomic_files.exclusive_directory(sys.argv[1]):
  print('held', flush=True)
  time.sleep(600)
"""


def hold_directory(directory) -> subprocess.Popen:
  """A process that holds `directory` until killed, once it holds it."""
  process = subprocess.Popen(
      [sys.executable, '-c', HOLD_DIRECTORY, str(directory)],
      stdout=subprocess.PIPE,
      text=True,
  )
  assert process.stdout.readline() == 'held\n'
  return process
