"""Test-wide setup that must precede every import of dm_control."""

import os

# Offscreen rendering without a display; dm_control picks its OpenGL backend
# once, at its first import, which may come before hexapod_suite's own default.
if not os.environ.get('DISPLAY'):
  os.environ.setdefault('MUJOCO_GL', 'egl')

# Where PyTorch is installed (the [examples] extra, for tests/test_ppo.py):
# it must load before dm_control's EGL, or its Triton crashes the process
# (agents/ppo/training.py).
try:
  import torch._dynamo  # noqa: F401
except ImportError:
  pass
