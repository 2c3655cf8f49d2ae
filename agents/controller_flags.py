"""The flags that choose a controller, shared by `record` and `explore`
(with `terrain_flags`).

Defined on import; import it only from a binary (absl flags are global).
"""

import sys

from absl import flags

from agents import episodes
from agents import policies
from agents import terrain_flags
from hexapod_suite import cpg
from hexapod_suite import suite

CONTROLLER = flags.DEFINE_string(
    'controller', 'rl_cpg', "'cpg' (the pure CPG gait), a shipped policy "
    f'({sorted(policies.SHIPPED)}), or a policy file.')
TASK = flags.DEFINE_enum('task', 'rough_walk',
                         sorted(t for _, t in suite.ALL_TASKS), 'Task.')
GAIT = flags.DEFINE_enum('gait', 'tripod', sorted(cpg.GAITS),
                         "Gait of --controller=cpg (a trained policy walks "
                         'its own).')


def controller(program: str) -> policies.LinearPolicy:
  """The chosen controller; exits with `program`'s message if there is no
  such policy or it does not fit the task."""
  try:
    return episodes.controller(CONTROLLER.value,
                               terrain_flags.task(TASK.value), GAIT.value,
                               terrain_flags.task_kwargs())
  except ValueError as error:
    sys.exit(f'{program}: --controller: {error}')
