"""The viewer's loader and agents.explore, headless."""

import os
import shutil
import signal
import subprocess
import sys

import numpy as np
import pytest

from agents.measuring import episodes
from agents.recording import viewer


def _run(module, *flags, env):
  return subprocess.run(
      [sys.executable, '-m', module, *flags],
      capture_output=True,
      text=True,
      timeout=300,
      env=env,
  )


def test_the_viewers_loader_and_policy_run_headless():
  policy = episodes.controller('rl_cpg', 'rough_walk', 'tripod')
  env = viewer.environment_loader(policy, seed=2)()
  time_step = env.reset()
  start = np.array(env.physics.bind(env.task.walker.root_body).xpos)
  for _ in range(100):
    time_step = env.step(policy(time_step))
  end = env.physics.bind(env.task.walker.root_body).xpos
  assert end[1] - start[1] > 0.05
  env.close()


def test_explore_without_a_display_says_so(monkeypatch):
  monkeypatch.delenv('DISPLAY', raising=False)
  monkeypatch.delenv('WAYLAND_DISPLAY', raising=False)
  assert 'no display' in viewer.display_problem('cpg')
  environment = {
      k: v
      for k, v in os.environ.items()
      if k not in ('DISPLAY', 'WAYLAND_DISPLAY')
  }
  result = _run('agents.explore', '--controller=cpg', env=environment)
  assert result.returncode != 0
  assert 'no display' in result.stderr
  assert 'Traceback' not in result.stderr


def test_the_viewer_opens_on_the_tracking_camera():
  policy = episodes.controller('cpg', 'flat_walk', 'tripod')
  env = viewer.environment_loader(policy, seed=0)()
  env.reset()
  index = viewer.camera_index(env.physics)
  assert env.physics.model.id2name(index, 'camera') == viewer.TRACKING_CAMERA
  env.close()


def test_explore_runs_under_a_virtual_display(tmp_path):
  xvfb = shutil.which('xvfb-run')
  if xvfb is None:
    pytest.skip('xvfb-run is not installed')
  environment = {k: v for k, v in os.environ.items() if k != 'MUJOCO_GL'}
  log = tmp_path / 'explore.log'
  with open(log, 'w') as output:
    explorer = subprocess.Popen(
        [
            xvfb,
            '-a',
            sys.executable,
            '-m',
            'agents.explore',
            '--controller=cpg',
            '--task=flat_walk',
        ],
        stdout=output,
        stderr=subprocess.STDOUT,
        env=environment,
        start_new_session=True,
    )
    try:
      explorer.wait(timeout=10)
      pytest.fail(f'the viewer ended by itself: {log.read_text()[-2000:]}')
    except subprocess.TimeoutExpired:
      pass  # Still open after 10 s: what a window does.
    finally:
      os.killpg(explorer.pid, signal.SIGKILL)  # xvfb-run, Xvfb, the viewer.
      explorer.wait()
  assert 'Traceback' not in log.read_text()
