"""The flags that choose a controller, shared by `record` and `explore`.

Defined on import; import it only from a binary (absl flags are global).
"""

from absl import flags

from agents import episodes
from agents import policies
from hexapod_suite import cpg
from hexapod_suite import suite

CONTROLLER = flags.DEFINE_string('controller', 'rl_cpg',
                                 episodes.CONTROLLER_HELP + '.')
TASK = flags.DEFINE_enum('task', 'rough_walk',
                         sorted(t for _, t in suite.ALL_TASKS), 'Task.')
GAIT = flags.DEFINE_enum('gait', 'tripod', sorted(cpg.GAITS),
                         "Gait of --controller=cpg (a trained policy walks "
                         'its own).')


def controller() -> policies.LinearPolicy:
  """The chosen controller; ValueError if there is no such policy."""
  return episodes.controller(CONTROLLER.value, TASK.value, GAIT.value)
