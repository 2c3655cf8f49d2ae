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


def pytest_sessionstart(session):
  """Compiles the numba formulas and fills the rhythm cache once, here,
  before xdist starts its workers.

  On a fresh clone every worker, and every process a test starts, would
  otherwise compile the same formulas at once: about 40 s of CPU each, and
  about 200 s of CI's wall time. The engines' shares compile on both cores
  (`hexapod_suite.compile_ahead`), then the learners' formulas here. Only
  the cache is shared; no test sees this process's objects.
  """
  if hasattr(session.config, 'workerinput'):  # An xdist worker.
    return
  if not session.config.getoption('numprocesses', None):
    return  # One process compiles each formula once anyway.
  # Imported here: after the MUJOCO_GL default above, and not for a run
  # that only collects.
  from agents.ars import policies  # noqa: PLC0415
  from agents.ars import rollouts  # noqa: PLC0415
  from hexapod_suite import compile_ahead  # noqa: PLC0415

  compile_ahead.compile_ahead(list(compile_ahead.SHARES))

  for action_space in ('cpg', 'joints'):
    policy = policies.zero_policy('rough_walk', action_space, 'tripod')
    specs = [
        rollouts.RolloutSpec(
            episode_length=5,
            noise_seed=0,
            policy=policy,
            offset=0,
            sign=sign,
            noise_std=0.02,
            terrain_seed=0,
            collect_stats=True,
        )
        for sign in (1, -1)
    ]
    specs[0].run()  # The Composer environment's step.
    rollouts.RolloutSpec.walk_together(specs)  # The batched engine's.
