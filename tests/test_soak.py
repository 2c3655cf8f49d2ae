"""A small soak: every setting's first episodes break nothing."""

import subprocess
import sys

import pytest

from agents.measuring import soak

# Real processes, training runs or long episodes: not in `-m "not slow"`.
pytestmark = pytest.mark.slow


def test_a_small_soak_breaks_nothing():
  report = soak.soak(episodes=len(soak.SETTINGS), steps=30, vector_envs=2)
  figures = report.as_dict()
  assert figures['exceptions'] == 0, figures['exception_examples']
  assert figures['non_finite_steps'] == 0
  assert figures['nan_actions_accepted'] == 0
  # Every NaN episode and every vector terrain refused its NaN action.
  assert figures['nan_actions_refused'] > 0
  assert figures['episodes'] >= len(soak.SETTINGS)
  assert sum(figures['terminations'].values()) == figures['episodes']


def test_the_soak_binary_says_what_broke_and_exits_0_when_nothing_did():
  result = subprocess.run(
      [
          sys.executable,
          '-m',
          'agents.soak',
          '--episodes=8',
          '--steps=20',
          '--vector_envs=0',
      ],
      capture_output=True,
      text=True,
      timeout=300,
  )
  assert result.returncode == 0, result.stdout + result.stderr
  assert 'exceptions: 0' in result.stdout
