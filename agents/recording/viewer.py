"""The dm_control viewer on the suite, and whether it can open here."""

import os
import sys
from typing import Callable, Optional

import dm_env

from agents.ars import policies

_ERR_NO_DISPLAY = (
    'no display: the viewer opens a window, and neither DISPLAY nor '
    'WAYLAND_DISPLAY is set. Record the episode instead and open it with '
    'Rerun: python -m agents.record --controller={controller} '
    '--output=episode.rrd && rerun episode.rrd')
_ERR_GLFW = ('the viewer needs GLFW, which could not start here ({error}). '
             'Record the episode instead: python -m agents.record')
_ERR_OFFSCREEN_GL = (
    'MUJOCO_GL={backend} renders offscreen only; the viewer needs a window '
    '(unset MUJOCO_GL or set it to glfw).')


def display_problem(controller: str) -> Optional[str]:
  """Why the viewer cannot open here, or None if it can."""
  if sys.platform.startswith('linux') and not (
      os.environ.get('DISPLAY') or os.environ.get('WAYLAND_DISPLAY')):
    return _ERR_NO_DISPLAY.format(controller=controller)
  backend = os.environ.get('MUJOCO_GL', 'glfw')
  if backend not in ('glfw', ''):
    return _ERR_OFFSCREEN_GL.format(backend=backend)
  try:
    import glfw  # pylint: disable=g-import-not-at-top
    if not glfw.init():
      return _ERR_GLFW.format(error='glfw.init() failed')
  except Exception as error:  # pylint: disable=broad-except
    return _ERR_GLFW.format(error=error)
  return None


def environment_loader(policy: policies.LinearPolicy,
                       seed: Optional[int]) -> Callable[[], dm_env.Environment]:
  """What `viewer.launch` calls (again on every restart) for a new episode:
  the policy's environment, on terrain `seed` (a new one each restart if
  None)."""
  return lambda: policy.make_environment(random=seed)


def launch(policy: policies.LinearPolicy, seed: Optional[int]) -> None:
  """Opens the viewer with `policy` acting; returns when it is closed."""
  from dm_control import viewer  # pylint: disable=g-import-not-at-top
  viewer.launch(environment_loader(policy, seed), policy=policy)
