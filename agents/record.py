r"""Records one episode for the Rerun viewer.

    python -m agents.record --controller=rl_cpg --seed=3 --output=episode.rrd
    rerun episode.rrd
    python -m agents.record --controller=cpg --gait=wave --spawn

The recording holds the terrain, the robot's geoms moving with the
simulation, feet and contacts, oscillator outputs, actions, joint targets and
angles, reward terms, attitude and velocity (`recording.recorder`).
"""

import contextlib
import sys
import time

from absl import app
from absl import flags

from agents.cli import controller_flags
from agents.recording import recorder
from agents.recording import rerun_log
from hexapod_suite import atomic_files

_SEED = flags.DEFINE_integer('seed', 0, 'Terrain seed.', lower_bound=0)
_STEPS = flags.DEFINE_integer('steps', 1000, 'Control steps at most.',
                              lower_bound=1)
_OUTPUT = flags.DEFINE_string('output', 'episode.rrd', 'The .rrd to write.')
_SPAWN = flags.DEFINE_bool('spawn', False, 'Stream to a new Rerun viewer '
                           'instead of writing --output.')
_RENDER = flags.DEFINE_bool('render', False,
                            'Also record offscreen camera frames.')
_RENDER_EVERY = flags.DEFINE_integer('render_every', 5,
                                     'Steps between camera frames.',
                                     lower_bound=1)


def main(argv):
  del argv  # Unused.
  policy = controller_flags.controller('agents.record')
  start = time.perf_counter()
  with contextlib.ExitStack() as stack:
    path = None
    if not _SPAWN.value:  # Renamed to --output only when complete.
      try:
        path = stack.enter_context(atomic_files.atomic_path(_OUTPUT.value))
      except OSError as error:
        sys.exit(f'agents.record: cannot write --output={_OUTPUT.value}: '
                 f'{error.strerror}.')
    with rerun_log.RunLog('hexapod_suite_episode', path, timeline='step',
                          spawn=_SPAWN.value) as log:
      result = recorder.record(policy, _SEED.value, _STEPS.value, log,
                                render=_RENDER.value,
                                render_every=_RENDER_EVERY.value)
  print(f"{result['steps']} steps ({result['termination']}), return "
        f"{result['return']:.1f}, recorded in "
        f'{time.perf_counter() - start:.1f} s'
        + ('' if _SPAWN.value else f'; rerun {_OUTPUT.value}'))


if __name__ == '__main__':
  app.run(main)
