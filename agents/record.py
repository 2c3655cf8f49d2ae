r"""Records one episode for the Rerun viewer.

    python -m agents.record --controller=rl_cpg --seed=3 --output=episode.rrd
    rerun episode.rrd
    python -m agents.record --controller=cpg --gait=wave --spawn
    python -m agents.record --controller=cpg --task=flat_walk \
        --gait_diagram=tripod.png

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
from agents.measuring import figures
from agents.recording import recorder
from agents.recording import rerun_log
from hexapod_suite import atomic_files
from hexapod_suite import cpg
from hexapod_suite import rhythm

_SEED = flags.DEFINE_integer('seed', 0, 'Terrain seed.', lower_bound=0)
_STEPS = flags.DEFINE_integer('steps', 1000, 'Control steps at most.',
                              lower_bound=1)
_OUTPUT = flags.DEFINE_string('output', 'episode.rrd', 'The .rrd to write.')
_GAIT_DIAGRAM = flags.DEFINE_string(
    'gait_diagram', None, 'Also write the episode\'s gait diagram (stance '
    'per leg from the foot contacts) to this PNG.')
_SPAWN = flags.DEFINE_bool('spawn', False, 'Stream to a new Rerun viewer '
                           'instead of writing --output.')
_RENDER = flags.DEFINE_bool('render', False,
                            'Also record offscreen camera frames.')
_RENDER_EVERY = flags.DEFINE_integer('render_every', 5,
                                     'Steps between camera frames.',
                                     lower_bound=1)


def _write_gait_diagram(policy, contacts) -> None:
  """Three cycles of the policy's gait after the first second."""
  gait = cpg.gait(policy.gait)
  seconds = 3 * rhythm.cycle_period(gait, cpg.HopfParameters())
  try:
    with atomic_files.atomic_path(_GAIT_DIAGRAM.value) as temporary:
      figures.gait_diagram(
          temporary, contacts, policy.control_timestep,
          f'{controller_flags.CONTROLLER.value}, {policy.gait} gait, '
          f'{policy.task}, seed {_SEED.value}', seconds=seconds)
  except OSError as error:
    sys.exit(f'agents.record: cannot write --gait_diagram='
             f'{_GAIT_DIAGRAM.value}: {error.strerror}.')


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
  if _GAIT_DIAGRAM.value:
    _write_gait_diagram(policy, result['foot_contacts'])
  print(f"{result['steps']} steps ({result['termination']}), return "
        f"{result['return']:.1f}, recorded in "
        f'{time.perf_counter() - start:.1f} s'
        + ('' if _SPAWN.value else f'; rerun {_OUTPUT.value}'))


if __name__ == '__main__':
  app.run(main)
