"""The dm_control viewer on the suite, and whether it can open here.

dm_control's viewer opens paused on its free camera, which frames the whole
16 m terrain (the robot is a dot). `launch` opens it running, on the
walker's tracking camera. That reaches into the viewer's application (its
pause flag and camera selector, which dm_control does not expose). If a
dm_control release renames them, the viewer opens as before, and the keys
are: space runs or pauses, ']' and '[' cycle the cameras.
"""

import os
import sys
from typing import Callable, Optional

import dm_env

from agents.ars import policies

_ERR_NO_DISPLAY = (
    'no display: the viewer opens a window, and neither DISPLAY nor '
    'WAYLAND_DISPLAY is set. Record the episode instead and open it with '
    'Rerun: python -m agents.record --controller={controller} '
    '--output=episode.rrd && rerun episode.rrd'
)
_ERR_GLFW = (
    'the viewer needs GLFW, which could not start here ({error}). '
    'Record the episode instead: python -m agents.record'
)
_ERR_OFFSCREEN_GL = (
    'MUJOCO_GL={backend} renders offscreen only; the viewer needs a window '
    '(unset MUJOCO_GL or set it to glfw).'
)


def display_problem(controller: str) -> Optional[str]:
  """Why the viewer cannot open here, or None if it can."""
  if sys.platform.startswith('linux') and not (
      os.environ.get('DISPLAY') or os.environ.get('WAYLAND_DISPLAY')
  ):
    return _ERR_NO_DISPLAY.format(controller=controller)
  backend = os.environ.get('MUJOCO_GL', 'glfw')
  if backend not in ('glfw', ''):
    return _ERR_OFFSCREEN_GL.format(backend=backend)
  try:
    import glfw  # noqa: PLC0415

    if not glfw.init():
      return _ERR_GLFW.format(error='glfw.init() failed')
  except Exception as error:  # noqa: BLE001
    return _ERR_GLFW.format(error=error)
  return None


def environment_loader(
    policy: policies.LinearPolicy, seed: Optional[int]
) -> Callable[[], dm_env.Environment]:
  """What `viewer.launch` calls (again on every restart) for a new episode:
  the policy's environment, on terrain `seed` (a new one each restart if
  None)."""
  return lambda: policy.make_environment(random=seed)


TRACKING_CAMERA = 'walker/tracking'


def camera_index(physics, name: str = TRACKING_CAMERA) -> int:
  """The id of camera `name` in `physics`' model (the viewer's index)."""
  return physics.model.name2id(name, 'camera')


def launch(policy: policies.LinearPolicy, seed: Optional[int]) -> None:
  """Opens the viewer with `policy` acting, running, on the tracking
  camera; returns when it is closed."""
  from dm_control.viewer import application  # noqa: PLC0415

  class OnTheRobot(application.Application):
    """Starts running, and puts every (re)loaded episode on the robot."""

    def __init__(self, *args, **kwargs):
      super().__init__(*args, **kwargs)
      if getattr(self._pause_subject, 'value', True):
        self._pause_subject.toggle()

    def _perform_deferred_reload(self, params):
      super()._perform_deferred_reload(params)
      selector = getattr(self._viewer, '_camera_select', None)
      if selector is not None and hasattr(selector, '_commit_selection'):
        selector._camera_idx = camera_index(self._environment.physics)  # noqa: SLF001
        selector._commit_selection()  # noqa: SLF001

  OnTheRobot(title='hexapod_suite').launch(
      environment_loader(policy, seed), policy=policy
  )
