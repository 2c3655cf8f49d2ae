r"""Gait changes (`measuring.gait_changes`).

The rhythm (--switch_points): every ordered pair of gaits switched at points
spread over the old cycle and followed for 15 s: the longest time until the
lags are within 10 deg and until every leg is placed, how far two
neighbours are lifted together, and the fastest foot target against steady
walking.

Transitions in the simulator: pure-CPG episodes that switch gait every
--every seconds,
through every ordered pair of gaits, on flat and rugged ground. Prints, per
task, the episodes that ended early and, per ordered pair, how long the
oscillators took to come within 10 deg of the new gait and to be placed,
the duty factor's largest error after that (from the feet's contacts), and
the distance lost against the steady gait on the same terrains.

Selection (--selector_difficulties): the sense-driven `gait_selector`
against each fixed gait on a ladder family (--selector_terrain).

    python -m agents.gait_report --episodes=50 --output_json=gaits.json
    python -m agents.gait_report --tasks= \
        --selector_difficulties=0,0.2,0.4,0.6,0.8,1 --selector_seeds=20
"""

import dataclasses

from absl import app
from absl import flags

from agents.cli import finite_flags
from agents.cli import output_flags
from agents.measuring import gait_changes
from agents.measuring import tables
from hexapod_suite import suite
from hexapod_suite import terrain_families

_SWITCH_POINTS = flags.DEFINE_integer(
    'switch_points',
    20,
    'Switch points per ordered pair for the rhythm ' 'table (0: none).',
    lower_bound=0,
)
_TASKS = flags.DEFINE_list(
    'tasks', ['flat_walk', 'rough_walk'], 'Tasks to measure.'
)
_EPISODES = flags.DEFINE_integer(
    'episodes', 50, 'Episodes per task.', lower_bound=1
)
_FIRST_SEED = flags.DEFINE_integer(
    'first_seed', 70_000, 'Terrain seed of the first episode.'
)
_SECONDS = finite_flags.define(
    'seconds', 50.0, 'Episode length, s.', lower_bound=1.0
)
_EVERY = finite_flags.define(
    'every',
    gait_changes.SWITCH_EVERY_S,
    'Seconds between gait switches.',
    lower_bound=0.5,
)
_THREADS = flags.DEFINE_integer(
    'threads', 0, 'MuJoCo threads (0: every ' 'core).', lower_bound=0
)
_SELECTOR_DIFFICULTIES = flags.DEFINE_list(
    'selector_difficulties',
    [],
    'Difficulties at which to compare the gait '
    'selector with each fixed gait (none: no comparison).',
)
_SELECTOR_TERRAIN = flags.DEFINE_enum(
    'selector_terrain',
    'rugged',
    sorted(terrain_families.FAMILIES),
    'Ladder family of the selector comparison.',
)
_SELECTOR_SEEDS = flags.DEFINE_integer(
    'selector_seeds',
    20,
    'Episodes per ' 'difficulty and controller.',
    lower_bound=1,
)
_SELECTOR_FIRST_SEED = flags.DEFINE_integer(
    'selector_first_seed',
    90_000,
    'Terrain seed of the first selector ' 'episode.',
)
_STEPS = flags.DEFINE_integer(
    'selector_steps',
    5000,
    'Control steps per ' 'selector episode.',
    lower_bound=1,
)

flags.register_validator(
    'tasks',
    lambda names: set(names) <= {t for _, t in suite.ALL_TASKS},
    message=f'--tasks must name tasks among '
    f'{sorted(t for _, t in suite.ALL_TASKS)}.',
)

_TABLE = (
    ('from', 'before', ''),
    ('to', 'after', ''),
    ('transitions', 'transitions', 'd'),
    ('not settled', 'unsettled', 'd'),
    ('lags within 10 deg by s', 'settling_s_max', '.2f'),
    ('not finished', 'unfinished', 'd'),
    ('placed by s', 'transition_s_max', '.2f'),
    ('max |duty - eps| after', 'duty_factor_error_max', '.3f'),
    ('mean |duty - eps|', 'duty_factor_error_mean', '.3f'),
    ('max |duty - steady duty|', 'duty_factor_vs_steady_max', '.3f'),
    ('lost m', 'lost_m_mean', '.3f'),
    ('steady walks m', 'steady_m_mean', '.3f'),
)
_RHYTHM_TABLE = (
    ('from', 'before', ''),
    ('to', 'after', ''),
    ('switches', 'switches', 'd'),
    ('not settled', 'unsettled', 'd'),
    ('lags within 10 deg by s', 'settling_s_max', '.2f'),
    ('placed by s', 'placed_s_max', '.2f'),
    ('neighbours lifted together mm', 'neighbours_lifted_mm_max', '.1f'),
    ('steady gaits mm', 'steady_lifted_mm_max', '.1f'),
    ('fastest foot / steady', 'foot_speed_over_steady_max', '.4f'),
)
_SELECTOR_TABLE = (
    ('difficulty', 'difficulty', '.1f'),
    ('controller', 'controller', ''),
    ('d_y m', 'd_y', '.3f'),
    ('success', lambda row: f"{row['success']}/{row['episodes']}", ''),
    ('died', lambda row: f"{row['died']}/{row['episodes']}", ''),
    ('energy J', 'energy_j', '.0f'),
    ('gait changes', 'gait_changes', '.1f'),
)


def main(argv):
  del argv  # Unused.
  output_flags.check('agents.gait_report')
  seeds = list(range(_FIRST_SEED.value, _FIRST_SEED.value + _EPISODES.value))
  report = {}
  if _SWITCH_POINTS.value:
    rows = gait_changes.transition_table(_SWITCH_POINTS.value)
    print('the rhythm, each switch followed for 15 s:')
    print(tables.format_table(rows, _RHYTHM_TABLE))
    report['rhythm'] = rows
  for task in _TASKS.value:
    trajectories, segments = gait_changes.measure(
        task, seeds, _SECONDS.value, _EVERY.value, _THREADS.value
    )
    summary = gait_changes.summarise(trajectories, segments)
    print(
        f'{task}: {summary["ended_early"]} of {summary["episodes"]} '
        f'episodes ended early ({", ".join(summary["terminations"])})'
    )
    print(tables.format_table(summary['pairs'], _TABLE))
    report[task] = {
        'summary': summary,
        'segments': [dataclasses.asdict(s) for s in segments],
    }
  if _SELECTOR_DIFFICULTIES.value:
    seeds = list(
        range(
            _SELECTOR_FIRST_SEED.value,
            _SELECTOR_FIRST_SEED.value + _SELECTOR_SEEDS.value,
        )
    )
    rows = gait_changes.compare_selector(
        'terrain_walk',
        {'terrain': _SELECTOR_TERRAIN.value},
        [float(d) for d in _SELECTOR_DIFFICULTIES.value],
        seeds,
        _STEPS.value,
        _THREADS.value,
    )
    summary = gait_changes.summarise_selector(rows)
    print(f'selector against fixed gaits, {_SELECTOR_TERRAIN.value}:')
    print(tables.format_table(summary, _SELECTOR_TABLE))
    report['selector'] = {'summary': summary, 'episodes': rows}
  output_flags.write('agents.gait_report', report)


if __name__ == '__main__':
  app.run(main)
