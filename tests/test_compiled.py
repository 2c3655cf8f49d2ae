"""Compiled formulas match their source in every process.

Each test works on a copy of the package, so that it can edit a formula and
start with an empty cache; its processes import the copy.
"""

import glob
import json
import os
import shutil
import subprocess
import sys

import pytest

import hexapod_suite
from hexapod_suite import rhythm_cache

_STEPS = 20
# A Composer episode and a batched one from one seed and actions; their
# per-step rewards, and how many signatures numba loaded from its disk cache
# and compiled in the whole run (callees compiled within a caller count, but
# the cache holds their code in the caller's). Joint actions: the CPG's
# formulas would double the compile time.
_EPISODES = f"""
import json, sys
import numba
import numpy as np
import hexapod_suite
from hexapod_suite import batched, suite
assert hexapod_suite.__file__.startswith(sys.argv[1]), hexapod_suite.__file__
kwargs = {{'time_limit': {_STEPS} * 0.01, 'action_space': 'joints'}}
env = suite.load('hexapod', 'rough_walk', task_kwargs={{'random': 3, **kwargs}})
env.reset()
actions = env.task.walker.standing_joint_angles + np.random.default_rng(
    0).uniform(-0.2, 0.2, size=({_STEPS}, 18))
composer = [env.step(action).reward for action in actions]
engine = batched.BatchedWalk('rough_walk', kwargs, nthread=1)
engine.reset([3])
batch = [float(engine.step(action[None]).reward[0]) for action in actions]
engine.close()
stats = [value.stats for module in list(sys.modules.values())
         if module.__name__.startswith('hexapod_suite.')
         for value in vars(module).values()
         if isinstance(value, numba.core.dispatcher.Dispatcher)]
print(json.dumps({{
    'composer': composer, 'batched': batch,
    'loaded': sum(sum(s.cache_hits.values()) for s in stats),
    'compiled': sum(sum(s.cache_misses.values()) for s in stats)}}))
"""
# `total_reward`, called by `transition._step_arrays` in another module.
_SUM = '0.0\n      + weights.balance * terms.balance'
_SUM_PLUS_1000 = '1000.0\n      + weights.balance * terms.balance'


def _copy_package(tmp_path, with_cache=False):
  """A folder holding a copy of hexapod_suite, with no compiled code, or
  (`with_cache`) with this package's most recently used formula cache,
  which is the copy's own while the sources are the same: it saves the
  test a compilation."""
  root = tmp_path / 'copy'
  package = os.path.dirname(hexapod_suite.__file__)
  shutil.copytree(
      package,
      root / 'hexapod_suite',
      ignore=shutil.ignore_patterns('__pycache__'),
  )
  cache = os.path.join(package, '__pycache__')
  folders = sorted(
      glob.glob(os.path.join(cache, 'formulas-*')), key=os.path.getmtime
  )
  if with_cache and folders:
    shutil.copytree(
        folders[-1],
        root / 'hexapod_suite' / '__pycache__' / os.path.basename(folders[-1]),
    )
  return root


def _environment(root):
  """The environment of a process importing the copy under `root`, with
  numba's settings (NUMBA_CACHE_DIR, say) at their defaults."""
  env = {
      key: value
      for key, value in os.environ.items()
      if not key.startswith('NUMBA_')
  }
  env['PYTHONPATH'] = str(root)
  return env


def _run(root, rhythm_folder):
  """The episodes' results, in a new process importing the copy under
  `root`."""
  env = {**_environment(root), rhythm_cache.CACHE_VARIABLE: rhythm_folder}
  done = subprocess.run(
      [sys.executable, '-c', _EPISODES, str(root)],
      env=env,
      cwd=root,
      capture_output=True,
      text=True,
      timeout=600,
  )
  assert done.returncode == 0, done.stderr
  return json.loads(done.stdout.splitlines()[-1])


@pytest.mark.slow  # Compiles every formula afresh, twice.
def test_an_edited_formula_in_another_module_is_compiled_afresh(tmp_path):
  root = _copy_package(tmp_path, with_cache=True)
  rhythm_folder = str(tmp_path / 'rhythm')
  first = _run(root, rhythm_folder)  # Compiled, or loaded where it was.
  assert first['composer'] == first['batched']

  again = _run(root, rhythm_folder)
  # The same numbers, every signature from the cache.
  assert again['composer'] == again['batched'] == first['composer']
  assert again['compiled'] == 0 and again['loaded'] > 0

  rewards = root / 'hexapod_suite' / 'rewards.py'
  source = rewards.read_text()
  assert source.count(_SUM) == 1
  rewards.write_text(source.replace(_SUM, _SUM_PLUS_1000))
  edited = _run(root, rhythm_folder)
  assert edited['compiled'] > 0
  assert edited['composer'] == edited['batched']
  assert edited['composer'] == pytest.approx(
      [reward + 1000.0 for reward in first['composer']], rel=1e-12, abs=1e-9
  )


def test_a_cache_folder_per_version_of_the_sources(tmp_path):
  root = _copy_package(tmp_path)
  package, env = root / 'hexapod_suite', _environment(root)

  def folders():
    subprocess.run(
        [sys.executable, '-c', 'import hexapod_suite.transition'],
        env=env,
        cwd=root,
        check=True,
        timeout=120,
    )
    return sorted(
        entry.name
        for entry in os.scandir(package / '__pycache__')
        if entry.name.startswith('formulas-')
    )

  created = folders()
  for version in range(5):
    with open(package / 'cpg.py', 'a') as f:
      f.write(f'# Version {version}.\n')
    before, after = set(created[-4:]), set(folders())
    assert len(after - before) == 1  # A new folder for a new version.
    created.append((after - before).pop())
    # The four most recent are kept.
    assert after == set(created[-4:])


_UNDER_A_FILE_SIZE_LIMIT = """
import resource, signal
signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # Writes then fail: EFBIG.
resource.setrlimit(resource.RLIMIT_FSIZE, (1, 1))
from hexapod_suite import rewards
print(rewards.total_reward(rewards.RewardTerms(1.0, 2.0, 3.0, 4.0),
                           rewards.RewardTerms(1.0, 1.0, 1.0, 1.0)))
"""


def test_a_cache_that_cannot_be_written_only_costs_time(tmp_path):
  """A full disk or a size limit must not stop a formula from running."""
  result = subprocess.run(
      [sys.executable, '-c', _UNDER_A_FILE_SIZE_LIMIT],
      capture_output=True,
      text=True,
      timeout=300,
      env=dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / 'empty_cache')),
  )
  assert result.returncode == 0, result.stderr
  assert float(result.stdout) == 10.0
