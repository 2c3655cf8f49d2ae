"""The viewer's loader and agents.explore, headless."""

import os
import subprocess
import sys

import numpy as np

from agents.measuring import episodes
from agents.recording import viewer



def _run(module, *flags, env):
  return subprocess.run([sys.executable, '-m', module, *flags],
                        capture_output=True, text=True, timeout=300, env=env)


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
  environment = {k: v for k, v in os.environ.items()
                 if k not in ('DISPLAY', 'WAYLAND_DISPLAY')}
  result = _run('agents.explore', '--controller=cpg', env=environment)
  assert result.returncode != 0
  assert 'no display' in result.stderr
  assert 'Traceback' not in result.stderr
