"""Flags and arguments that take a number refuse NaN and infinities: absl's
bounds compare, and NaN compares false with everything."""

import math
import subprocess
import sys

import pytest

from agents.backends import factory

# Real processes, training runs or long episodes: not in `-m "not slow"`.
pytestmark = pytest.mark.slow


@pytest.mark.parametrize(
    'program, flag',
    [
        ('agents.evaluate', '--terrain=rugged --difficulty=nan'),
        ('agents.evaluate', '--job_timeout=nan'),
        ('agents.evaluate', '--job_timeout=inf'),
        ('agents.gait_report', '--seconds=nan'),
        ('agents.gait_report', '--every=inf'),
    ],
)
def test_a_non_finite_float_flag_is_refused_in_one_line(
    program, flag, tmp_path
):
  result = subprocess.run(
      [
          sys.executable,
          '-m',
          program,
          *flag.split(),
          f'--output_dir={tmp_path}/out',
      ]
      if program == 'agents.evaluate'
      else [sys.executable, '-m', program, *flag.split()],
      capture_output=True,
      text=True,
      timeout=120,
  )
  assert result.returncode != 0
  assert 'Traceback' not in result.stderr
  name = flag.split()[-1].split('=')[0]
  assert f'{name} must be a finite number' in result.stderr
  assert not (tmp_path / 'out').exists()


@pytest.mark.parametrize('timeout', [math.nan, math.inf, 0.0, -5.0, '300'])
def test_a_backend_refuses_a_timeout_that_is_not_a_positive_number(timeout):
  with pytest.raises(ValueError, match='job_timeout_s must be a finite'):
    factory.make_backend('local', 1, job_timeout_s=timeout)
