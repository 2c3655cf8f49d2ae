r"""The soak test: random and adversarial actions everywhere, and what broke.

    python -m agents.soak --episodes=1000
    python -m agents.soak --episodes=100 --steps=100 --output_json=soak.json

Every task, action space, gait and the hardest terrain of each family, with
uniform, +-1e6, alternating-extreme and NaN actions (`measuring.soak`), then
the vector environment on each terrain. Prints the episodes and steps run,
exceptions, non-finite observations or rewards, NaN actions refused, MuJoCo
warnings, termination reasons and memory growth per 100 episodes; exits 1 if
anything broke.
"""

import sys

from absl import app
from absl import flags

from agents.cli import output_flags
from agents.measuring import soak

_EPISODES = flags.DEFINE_integer(
    'episodes', 1000, 'Episodes (Composer).', lower_bound=1
)
_STEPS = flags.DEFINE_integer(
    'steps', 200, 'Control steps per episode at ' 'most.', lower_bound=1
)
_SEED = flags.DEFINE_integer('seed', 0, 'Seed of terrains and actions.')
_VECTOR_ENVS = flags.DEFINE_integer(
    'vector_envs',
    4,
    'Rows of the vector ' 'environment per terrain (0: none).',
    lower_bound=0,
)


def main(argv):
  del argv  # Unused.
  output_flags.check('agents.soak')
  report = soak.soak(
      _EPISODES.value, _STEPS.value, _SEED.value, _VECTOR_ENVS.value
  ).as_dict()
  for key, value in report.items():
    print(f'{key}: {value}')
  output_flags.write('agents.soak', report)
  broken = (
      report['exceptions']
      or report['non_finite_steps']
      or report['nan_actions_accepted']
  )
  sys.exit(1 if broken else 0)


if __name__ == '__main__':
  app.run(main)
