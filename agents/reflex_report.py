r"""The damage reflex's delay and false alarms, as tables and CSVs.

    python -m agents.reflex_report --num_terrains=20 --output_dir=/tmp/reflex

Each controller walks with `damage_reflex=True`: every leg lost, passive or
locked at reset and 10.37 s in, on the paper's ground (the delay to the
first find and whether the right leg was found), and intact on every family
of the ladder at difficulties 0-1 (the share of episodes with any find: a false
alarm). Writes reflex_delays.csv, reflex_false_alarms.csv and reflex.md.
"""

import os

from absl import app
from absl import flags

from agents.cli import interrupts
from agents.measuring import evaluation
from agents.measuring import reflex_checks
from agents.measuring import sweep
from hexapod_suite import atomic_files

_CONTROLLERS = flags.DEFINE_list(
    'controllers', ['cpg_tripod', 'rl_cpg'], 'Controllers to walk.'
)
_NUM_TERRAINS = flags.DEFINE_integer(
    'num_terrains', 20, 'Terrains per cell.', lower_bound=1
)
_STEPS = flags.DEFINE_integer(
    'steps', 3000, 'Control steps per episode.', lower_bound=1
)
_FAMILIES = flags.DEFINE_list(
    'families', list(sweep.FAMILIES), 'Families of the false-alarm walk.'
)
_SEED = flags.DEFINE_integer('seed', 0, 'Seed of the terrain seeds.')
_OUTPUT_DIR = flags.DEFINE_string('output_dir', 'reflex', 'Where they go.')

DELAYS_FILE = 'reflex_delays.csv'
FALSE_ALARMS_FILE = 'reflex_false_alarms.csv'
MARKDOWN_FILE = 'reflex.md'


def _markdown(delays, alarms) -> str:
  lines = [
      '| controller | leg | kind | at s | found | right leg | delay mean '
      's | delay max s |',
      '| --- | --- | --- | --- | --- | --- | --- | --- |',
  ]
  for r in delays:
    found = r['episodes'] - r['missed']
    lines.append(
        f"| {r['controller']} | {r['leg']} | {r['kind']} | {r['at']:g} | "
        f"{found}/{r['episodes']} | {r['right_leg']} | "
        f"{r['delay_mean_s']:.2f} | {r['delay_max_s']:.2f} |"
    )
  lines += [
      '',
      '| controller | family | difficulty | intact episodes with a false '
      'alarm [95%] |',
      '| --- | --- | --- | --- |',
  ]
  for r in alarms:
    lines.append(
        f"| {r['controller']} | {r['family']} | {r['difficulty']:g} | "
        f"{r['fired']}/{r['episodes']} [{r['fired_low']:.2f}, "
        f"{r['fired_high']:.2f}] |"
    )
  return '\n'.join(lines) + '\n'


def main(argv):
  del argv  # Unused.
  seeds = evaluation.terrain_seeds(_SEED.value, _NUM_TERRAINS.value)
  with interrupts.stopped_cleanly(
      'agents.reflex_report', f'nothing was written to {_OUTPUT_DIR.value}.'
  ):
    delays, alarms = [], []
    for name in _CONTROLLERS.value:
      delays += reflex_checks.delays(name, seeds, _STEPS.value)
      alarms += reflex_checks.false_alarms(
          name, _FAMILIES.value, seeds, _STEPS.value
      )
    os.makedirs(_OUTPUT_DIR.value, exist_ok=True)
    names = (DELAYS_FILE, FALSE_ALARMS_FILE, MARKDOWN_FILE)
    with atomic_files.atomic_paths(
        [os.path.join(_OUTPUT_DIR.value, name) for name in names]
    ) as (delays_path, alarms_path, markdown_path):
      evaluation.write_table(delays_path, list(delays[0]), delays)
      evaluation.write_table(alarms_path, list(alarms[0]), alarms)
      with open(markdown_path, 'w') as f:
        f.write(_markdown(delays, alarms))
    print(_markdown(delays, alarms))


if __name__ == '__main__':
  app.run(main)
