"""The flags that choose a controller, shared by `record` and `explore`
(with `environment_flags`).

Defined on import; import it only from a binary (absl flags are global).
"""

import sys

from absl import flags

from agents.ars import policies
from agents.cli import environment_flags
from agents.measuring import episodes

CONTROLLER = flags.DEFINE_string(
    'controller',
    'rl_cpg',
    "'cpg' (the pure CPG gait), a shipped policy "
    f'({sorted(policies.SHIPPED)}), or a policy file.',
)


def controller(program: str) -> policies.LinearPolicy:
  """The chosen controller; exits with `program`'s message if there is no
  such policy or it does not fit the task."""
  try:
    return episodes.controller(
        CONTROLLER.value,
        environment_flags.task(),
        environment_flags.GAIT.value,
        environment_flags.task_kwargs(),
    )
  except ValueError as error:
    sys.exit(f'{program}: --controller: {error}')
