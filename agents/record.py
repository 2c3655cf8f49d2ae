r"""Records one episode for the Rerun viewer.

    python -m agents.record --controller=rl_cpg --seed=3 --output=episode.rrd
    rerun episode.rrd
    python -m agents.record --controller=cpg --gait=wave --spawn
    python -m agents.record --controller=cpg --task=flat_walk \
        --gait_diagram=tripod.png
    python -m agents.record --controller=rl_cpg --seed=3 --steps=1500 \
        --video=episode.mp4                        # pip install '.[video]'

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
from agents.cli import interrupts
from agents.measuring import figures
from agents.recording import recorder
from agents.recording import rerun_log
from agents.recording import video
from hexapod_suite import atomic_files

_SEED = flags.DEFINE_integer('seed', 0, 'Terrain seed.', lower_bound=0)
_STEPS = flags.DEFINE_integer(
    'steps', 1000, 'Control steps at most.', lower_bound=1
)
_OUTPUT = flags.DEFINE_string('output', 'episode.rrd', 'The .rrd to write.')
_GAIT_DIAGRAM = flags.DEFINE_string(
    'gait_diagram',
    None,
    "Also write the episode's gait diagram (stance "
    'per leg from the foot contacts) to this PNG.',
)
_VIDEO = flags.DEFINE_string(
    'video',
    None,
    'Also render the episode offscreen from the tracking '
    'camera to this .mp4 (needs the [video] extra).',
)
_VIDEO_FPS = flags.DEFINE_integer(
    'video_fps',
    50,
    'Frames per second of --video: the control rate (100) '
    'divided by a whole number.',
    lower_bound=1,
    upper_bound=100,
)
_SPAWN = flags.DEFINE_bool(
    'spawn',
    False,
    'Stream to a new Rerun viewer ' 'instead of writing --output.',
)
_RENDER = flags.DEFINE_bool(
    'render', False, 'Also record offscreen camera frames.'
)
_RENDER_EVERY = flags.DEFINE_integer(
    'render_every', 5, 'Steps between camera frames.', lower_bound=1
)


def _video_every(control_timestep: float) -> int:
  """Control steps per video frame; exits if --video_fps does not divide
  the control rate."""
  every = 1 / (control_timestep * _VIDEO_FPS.value)
  if abs(every - round(every)) > 1e-9:
    sys.exit(
        f'agents.record: --video_fps={_VIDEO_FPS.value} does not divide '
        f'the control rate of {1 / control_timestep:g} steps/s.'
    )
  return int(round(every))


def _write_gait_diagram(policy, contacts) -> None:
  """Three cycles of the policy's gait after the first second."""
  try:
    with atomic_files.atomic_path(_GAIT_DIAGRAM.value) as temporary:
      figures.gait_diagram(
          temporary,
          contacts,
          policy.control_timestep,
          f'{controller_flags.CONTROLLER.value}, {policy.gait} gait, '
          f'{policy.task}, seed {_SEED.value}',
          seconds=figures.gait_diagram_seconds(policy.gait),
      )
  except OSError as error:
    sys.exit(
        f'agents.record: cannot write --gait_diagram='
        f'{_GAIT_DIAGRAM.value}: {error.strerror}.'
    )


def main(argv):
  del argv  # Unused.
  with interrupts.stopped_cleanly(
      'agents.record',
      'what was at --output, --video and --gait_diagram is ' 'as it was.',
  ):
    _record()


def _record() -> None:
  policy = controller_flags.controller('agents.record')
  start = time.perf_counter()
  with contextlib.ExitStack() as stack:
    path = None
    if not _SPAWN.value:  # Renamed to --output only when complete.
      try:
        path = stack.enter_context(atomic_files.atomic_path(_OUTPUT.value))
      except OSError as error:
        sys.exit(
            f'agents.record: cannot write --output={_OUTPUT.value}: '
            f'{error.strerror}.'
        )
    frames, every = None, 1
    if _VIDEO.value:
      every = _video_every(policy.control_timestep)
      try:
        frames = stack.enter_context(
            video.writer(
                _VIDEO.value,
                recorder.VIDEO_SIZE,
                1 / (every * policy.control_timestep),
            )
        )
      except (ImportError, OSError) as error:
        sys.exit(f'agents.record: {error}')
    with rerun_log.RunLog(
        'hexapod_suite_episode',
        path,
        timeline='step',
        spawn=_SPAWN.value,
        blueprint=recorder.blueprint(policy),
    ) as log:
      result = recorder.record(
          policy,
          _SEED.value,
          _STEPS.value,
          log,
          render=_RENDER.value,
          render_every=_RENDER_EVERY.value,
          video=frames,
          video_every=every,
      )
  if _GAIT_DIAGRAM.value:
    _write_gait_diagram(policy, result['foot_contacts'])
  if frames is not None:
    print(
        f'{frames.frames} video frames at {_VIDEO_FPS.value} fps in '
        f'{_VIDEO.value}'
    )
  print(
      f"{result['steps']} steps ({result['termination']}), return "
      f"{result['return']:.1f}, recorded in "
      f'{time.perf_counter() - start:.1f} s'
      + ('' if _SPAWN.value else f'; rerun {_OUTPUT.value}')
  )


if __name__ == '__main__':
  app.run(main)
