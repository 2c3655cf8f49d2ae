"""examples/sb3_ppo.py unpickles its model: never from a folder others can
write. Needs the [examples] extra (Stable-Baselines3, PyTorch)."""

import os
import pathlib
import subprocess
import sys

import pytest

# Real processes, training runs or long episodes: not in `-m "not slow"`.
pytestmark = pytest.mark.slow

pytest.importorskip('stable_baselines3')

_EXAMPLE = pathlib.Path(__file__).parents[1] / 'examples' / 'sb3_ppo.py'


def test_a_model_in_a_folder_others_can_write_is_not_loaded(tmp_path):
  output = tmp_path / 'sb3_ppo'
  output.mkdir()
  marker = tmp_path / 'ran'
  # A pickle that would leave a mark if it were loaded.
  (output / 'vecnormalize.pkl').write_bytes(
      b'cos\nsystem\n(S' + f"'touch {marker}'".encode() + b'\ntR.'
  )
  (output / 'ppo.zip').write_bytes(b'')
  os.chmod(output, 0o777)
  result = subprocess.run(
      [sys.executable, str(_EXAMPLE), '--eval_only', f'--output={output}'],
      capture_output=True,
      text=True,
      timeout=300,
  )
  assert result.returncode == 2
  assert 'writable by other users' in result.stderr
  assert not marker.exists()
