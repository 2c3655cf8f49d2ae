"""hexapod_suite: a blind hexapod walking over rugged ground, in dm_control."""

import os

__version__ = '0.1.0'

# dm_control renders through GLFW unless told otherwise; on a machine with no
# display, offscreen EGL is the working default.
if not os.environ.get('DISPLAY'):
  os.environ.setdefault('MUJOCO_GL', 'egl')
