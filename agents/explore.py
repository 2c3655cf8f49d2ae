r"""Opens the dm_control viewer on a task with a controller acting.

    python -m agents.explore --controller=rl_cpg
    python -m agents.explore --controller=cpg --gait=wave --task=flat_walk

It opens running, on the robot's tracking camera. The keys are: space
pauses or runs, ']' and '[' cycle the cameras (the free camera frames the
terrain), backspace restarts the episode, F1 shows help. Without a display
it says so and exits (record with `agents.record` instead).
"""

import sys

from absl import app
from absl import flags

from agents.cli import controller_flags
from agents.recording import viewer

_SEED = flags.DEFINE_integer(
    'seed',
    None,
    'Terrain seed; a new terrain on ' 'every restart if unset.',
    lower_bound=0,
)


def main(argv):
  del argv  # Unused.
  policy = controller_flags.controller('agents.explore')
  problem = viewer.display_problem(controller_flags.CONTROLLER.value)
  if problem:
    sys.exit(f'agents.explore: {problem}')
  viewer.launch(policy, _SEED.value)


if __name__ == '__main__':
  app.run(main)
