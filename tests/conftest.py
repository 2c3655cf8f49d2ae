"""Test-wide setup that must precede every import of dm_control."""

import os

# Offscreen rendering without a display; dm_control picks its OpenGL backend
# once, at its first import, which may come before hexapod_suite's own default.
if not os.environ.get('DISPLAY'):
  os.environ.setdefault('MUJOCO_GL', 'egl')
