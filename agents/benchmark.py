r"""Measures how fast the suite runs, against MuJoCo's own limit.

The limit is raw `mujoco.mj_step` on the task's compiled model (same
terrain, robot holding its stance), in control steps per second per core
(raw physics steps / substeps), sampled throughout the run (median). Measured
in one run on this machine:

- each task's environments: control steps/s of the joint-space one and of
  the CPG one walking, and of the batched engine walking 16 CPG episodes on
  one thread, and their overhead over the raw physics they contain;
- the vector environment (`gymnasium.make_vec`) on one core, and on every
  core (MuJoCo's threads) with 16 to 64 environments, against raw `mj_step`
  on as many;
- the Composer environment against dm_control's own quadruped in the same
  run, in steady state and in a fresh process's first CPG episode (with the
  rhythm cache empty and filled);
- where a Composer control step goes: its cost as Composer, the observables,
  the reward and termination, the action checks and the CPG wrapper are
  added one by one;
- where a training lane's control step goes: MuJoCo, the batched engine
  outside MuJoCo, the policy and statistics, the resets;
- ARS training env steps/s (the default run's settings) with 1 worker and
  with every core, and the scaling between them; memory per worker;
- evaluation episodes per minute on every core;
- how training throughput grows with the number of directions and with the
  episode length;
- every rate as a fraction of the limit (times the cores it used), and of
  raw physics stepped on as many cores at once (what this machine's cores
  give together, which can be less than the cores times one core's);
- what recording an episode for Rerun costs over not recording it.

    python -m agents.benchmark --output_json=benchmark.json
"""

import os
import tempfile

from absl import app
from absl import flags
import mujoco
import numba
import numpy as np

from agents.cli import output_flags
from agents.measuring import speed
from agents.measuring import tables

_TASKS = flags.DEFINE_list('tasks', ['rough_walk', 'flat_walk'],
                           'Tasks to measure; the first is the limit.')
_STEPS = flags.DEFINE_integer('steps', 2000, 'Control steps per repeat.',
                              lower_bound=1)
_REPEATS = flags.DEFINE_integer('repeats', 5, 'Repeats; the median is kept.',
                                lower_bound=1)
_TRAINING_ITERATIONS = flags.DEFINE_integer(
    'training_iterations', 6,
    'ARS iterations of the default run timed with 1 worker and with every '
    'core (the first is start-up and not counted); 0 skips training.',
    lower_bound=0)
_TRAINING_EPISODE_LENGTH = flags.DEFINE_integer(
    'training_episode_length', 1000,
    "Episode length of those training iterations (the default run's).",
    lower_bound=1)
_BACKENDS = flags.DEFINE_list('backends', ['local', 'batched'],
                              'Training backends to time.')
_EVALUATION_EPISODES = flags.DEFINE_integer(
    'evaluation_episodes', 32,
    'Pure-CPG evaluation episodes timed on every core; 0 skips them.',
    lower_bound=0)
_EVALUATION_STEPS = flags.DEFINE_integer('evaluation_steps', 1000,
                                         'Control steps per evaluation '
                                         'episode.', lower_bound=1)
_DIRECTIONS = flags.DEFINE_list('directions', ['8', '32', '128'],
                                'Directions per iteration of the scaling '
                                'sweep; empty skips it.')
_EPISODE_LENGTHS = flags.DEFINE_list('episode_lengths', ['100', '1000'],
                                     'Episode lengths of the scaling sweep.')
_SWEEP_EPISODE_LENGTH = flags.DEFINE_integer(
    'sweep_episode_length', 1000, 'Episode length of the directions sweep.',
    lower_bound=1)
_RECORDING_STEPS = flags.DEFINE_list(
    'recording_steps', ['1000', '5000'],
    'Episode lengths at which a recorded rl_cpg episode (agents.record) is '
    'timed against the same episode unrecorded; empty skips it.')
_LANE_ROLLOUTS = flags.DEFINE_integer(
    'lane_rollouts', 8,
    "Rollouts of the training lane timed part by part (the default run's "
    'share of one of 2 workers); 0 skips it.', lower_bound=0)

_ENVIRONMENT_COLUMNS = (
    ('task', 'task', ''),
    ('raw physics steps/s', 'raw_physics_steps_per_second', '.0f'),
    ('raw limit ctrl steps/s', 'raw_limit_control_steps_per_second', '.0f'),
    ('joints env ctrl steps/s', 'joints_env_control_steps_per_second', '.0f'),
    ('cpg env ctrl steps/s', 'cpg_env_control_steps_per_second', '.0f'),
    ('overhead joints', 'joints_env_overhead_vs_raw_physics', '.2f'),
    ('overhead cpg', 'cpg_env_overhead_vs_raw_physics', '.2f'),
    ('batched cpg ctrl steps/s (1 thread)',
     'batched_cpg_control_steps_per_second', '.0f'),
    ('overhead batched cpg', 'batched_cpg_overhead_vs_raw_physics', '.2f'),
)
_ANCHOR_COLUMNS = (
    ('env', 'env', ''),
    ('ctrl steps/s', 'env_control_steps_per_second', '.0f'),
    ('raw ctrl steps/s', 'raw_control_steps_per_second', '.0f'),
    ('overhead vs raw physics', 'overhead_vs_raw_physics', '.2f'),
)
_RECORDING_COLUMNS = (
    ('recorded episode steps', 'steps', 'd'),
    ('unrecorded s (fastest)', 'unrecorded_episode_s', '.3f'),
    ('recorded s (fastest)', 'recorded_episode_s', '.3f'),
    ('recording overhead', 'recording_overhead', '.2f'),
    ('unrecorded s (median)', 'unrecorded_median_s', '.3f'),
    ('recorded s (median)', 'recorded_median_s', '.3f'),
)
_RATE_COLUMNS = (
    ('what', 'what', ''),
    ('cores', 'cores', 'd'),
    ('env steps/s', 'env_steps_per_second', '.0f'),
    ('fraction of the limit', 'fraction_of_limit', '.3f'),
    ('of raw on its cores at once', 'fraction_of_raw_on_its_cores', '.3f'),
)
_STAGE_COLUMNS = (
    ('stage', 'stage', ''),
    ('us per ctrl step (fastest)', 'microseconds_per_control_step', '.0f'),
    ('added us', 'added_microseconds', '.0f'),
    ('over raw physics', 'overhead_vs_raw_physics', '.2f'),
)
_LANE_COLUMNS = (
    ('rollouts', 'rollouts', 'd'),
    ('env steps/s', 'env_steps_per_second', '.0f'),
    ('fraction of the limit', 'fraction_of_limit', '.2f'),
    ('MuJoCo us/step', 'physics_us_per_control_step', '.0f'),
    ('per simulation', 'physics_us_per_simulation_step', '.1f'),
    ('limit us/step', 'limit_us_per_control_step', '.1f'),
    ('engine outside MuJoCo us/step',
     'engine_outside_mujoco_us_per_control_step', '.0f'),
    ('policy+statistics us/step',
     'policy_and_statistics_us_per_control_step', '.0f'),
    ('resets s', 'resets_s', '.3f'),
)
_SWEEP_COLUMNS = (
    ('directions', 'num_directions', 'd'),
    ('episode length', 'episode_length', 'd'),
    ('env steps/s', 'env_steps_per_second', '.0f'),
    ('s per iteration', 'seconds_per_iteration', '.2f'),
    ('MiB per worker', 'worker_memory_mib', '.0f'),
)


def _rate(what: str, cores: int, env_steps_per_second: float,
          limit: float, raw_on_cores: dict[int, float]) -> dict:
  return {'what': what, 'cores': cores,
          'env_steps_per_second': env_steps_per_second,
          'fraction_of_limit': env_steps_per_second / (limit * cores),
          'fraction_of_raw_on_its_cores':
              env_steps_per_second / raw_on_cores[cores]}


def main(argv):
  del argv  # Unused.
  output_flags.check('agents.benchmark')
  cores = os.cpu_count()
  environments = [speed.measure_task(task, _STEPS.value, _REPEATS.value)
                  for task in _TASKS.value]
  print(tables.format_table(environments, _ENVIRONMENT_COLUMNS))
  limit_task = environments[0]
  anchors = [speed.quadruped_overhead(_STEPS.value, _REPEATS.value),
             {'env': f"{limit_task['task']} CPG env, steady state",
              'env_control_steps_per_second':
                  limit_task['cpg_env_control_steps_per_second'],
              'raw_control_steps_per_second':
                  limit_task['raw_limit_control_steps_per_second'],
              'overhead_vs_raw_physics':
                  limit_task['cpg_env_overhead_vs_raw_physics']}]
  with tempfile.TemporaryDirectory() as cache:
    for state in ('rhythm cache empty', 'rhythm cache filled'):
      anchors.append(dict(speed.first_episode_overhead(
          limit_task['task'], cache),
                          env=f"{limit_task['task']} CPG env, a fresh "
                          f"process's first episode, {state}"))
  print('\nthe Composer environment against dm_control\'s quadruped '
        '(control steps/s over raw mj_step of the same model)')
  print(tables.format_table(anchors, _ANCHOR_COLUMNS))
  stages = speed.composer_step_costs(limit_task['task'], _STEPS.value // 2,
                                     2 * _REPEATS.value)
  print(f"\nwhere a Composer control step goes ({limit_task['task']})")
  print(tables.format_table(stages, _STAGE_COLUMNS))
  lanes = []
  if _LANE_ROLLOUTS.value:
    lanes.append(speed.lane_step_costs(
        _LANE_ROLLOUTS.value, episode_length=_SWEEP_EPISODE_LENGTH.value))
    print("\nwhere a training lane's control step goes (one worker's "
          'rollouts, shipped rl_cpg perturbed, in this process; median of 3)')
    print(tables.format_table(lanes, _LANE_COLUMNS))
  # This machine's speed drifts by tens of percent from one second to the
  # next: the limit is sampled before every measurement and after the last,
  # and its median is the limit of them all.
  raw = speed.RawPhysics(limit_task['task'])
  limit_samples = list(limit_task['raw_limit_samples'])
  together_samples = []
  # Daemons: an error before close() ends them with this process.
  together = speed.RawOnCores(limit_task['task'], cores) if cores > 1 else None

  def sample_limits():
    limit_samples.append(raw.control_rate(_STEPS.value))
    if together is not None:
      together_samples.append(together.rate(_STEPS.value))

  measured = [  # (what, cores, env steps/s)
      (f"{limit_task['task']} joint-space env", 1,
       limit_task['joints_env_control_steps_per_second']),
      (f"{limit_task['task']} CPG env", 1,
       limit_task['cpg_env_control_steps_per_second']),
      (f"{limit_task['task']} CPG, batched engine "
       f"({limit_task['batched_episodes']} episodes)", 1,
       limit_task['batched_cpg_control_steps_per_second'])]
  if 'vector_env_steps_per_second' in limit_task:
    measured.append((
        f"{limit_task['task']} vector env (make_vec, "
        f"{limit_task['batched_episodes']} envs, num_threads=1)", 1,
        limit_task['vector_env_steps_per_second']))
    for num_envs in (16, 32, 64) if cores > 1 else ():
      sample_limits()
      measured.append((
          f"{limit_task['task']} vector env ({num_envs} envs, "
          f'num_threads={cores})', cores,
          speed.vector_rate_on_cores(limit_task['task'], num_envs, cores,
                                     _STEPS.value // 4)))
  training, sweep = [], []
  if _TRAINING_ITERATIONS.value:
    for backend in _BACKENDS.value:
      for workers in sorted({1, cores}):
        sample_limits()
        training.append(speed.training_rate(
            workers, iterations=_TRAINING_ITERATIONS.value,
            episode_length=_TRAINING_EPISODE_LENGTH.value, backend=backend))
        measured.append((f'training {backend}, workers={workers}', workers,
                         training[-1]['env_steps_per_second']))
  evaluations = []
  for backend in _BACKENDS.value if _EVALUATION_EPISODES.value else ():
    sample_limits()
    evaluations.append(speed.evaluation_rate(
        cores, _EVALUATION_EPISODES.value, _EVALUATION_STEPS.value, backend))
    measured.append((f'evaluation {backend}, workers={cores}', cores,
                     evaluations[-1]['env_steps_per_second']))
  sample_limits()
  if together is not None:
    together.close()
  limit = float(np.median(limit_samples))
  raw_on_cores = {1: limit, cores: (float(np.median(together_samples))
                                    if together_samples else limit)}
  rates = [_rate(what, used, rate, limit, raw_on_cores)
           for what, used, rate in measured]
  print(f'\nlimit: {limit:.0f} control steps/s per core '
        f"({limit_task['task']}, raw mj_step; median of "
        f'{len(limit_samples)} samples, {min(limit_samples):.0f} to '
        f'{max(limit_samples):.0f})')
  if together_samples:
    print(f'raw mj_step on {cores} cores at once: '
          f'{raw_on_cores[cores]:.0f} control steps/s '
          f'({raw_on_cores[cores] / (cores * limit):.2f} of {cores} x the '
          f'limit; median of {len(together_samples)}, '
          f'{min(together_samples):.0f} to {max(together_samples):.0f})')
  print(tables.format_table(rates, _RATE_COLUMNS))
  for backend in _BACKENDS.value:
    one, every = ([t for t in training if t['backend'] == backend
                   and t['num_workers'] == w] for w in (1, cores))
    if one and every and cores > 1:
      scaling = (every[0]['env_steps_per_second']
                 / one[0]['env_steps_per_second'])
      print(f'training scaling ({backend}), {cores} workers over 1: '
            f'{scaling:.2f}x')
  if _TRAINING_ITERATIONS.value and len(_BACKENDS.value) > 1:
    first, last = ([t for t in training if t['backend'] == b
                    and t['num_workers'] == cores][0]
                   for b in (_BACKENDS.value[0], _BACKENDS.value[-1]))
    print(f'training on {cores} cores, {_BACKENDS.value[-1]} over '
          f"{_BACKENDS.value[0]}: "
          f"{last['env_steps_per_second'] / first['env_steps_per_second']:.2f}x")
  for evaluation in evaluations:
    print(f"evaluation ({evaluation['backend']}): "
          f"{evaluation['episodes_per_minute']:.1f} episodes/min of "
          f"{evaluation['steps']} steps, "
          f"{evaluation['episodes_per_minute_at_5000_steps']:.1f}/min at "
          '5000 steps')
  sweep_backend = _BACKENDS.value[-1] if _BACKENDS.value else 'local'
  for directions in _DIRECTIONS.value:
    sweep.append(speed.training_rate(
        cores, iterations=3, episode_length=_SWEEP_EPISODE_LENGTH.value,
        num_directions=int(directions), backend=sweep_backend))
  for length in _EPISODE_LENGTHS.value:
    sweep.append(speed.training_rate(cores, iterations=3,
                                     episode_length=int(length),
                                     backend=sweep_backend))
  if sweep:
    print(f'\ntraining throughput ({sweep_backend}) on {cores} workers, by '
          'directions and episode length (median of 2 timed iterations each)')
    print(tables.format_table(sweep, _SWEEP_COLUMNS))
  recordings = [speed.recording_overhead('rl_cpg', _TASKS.value[0],
                                         int(steps), _REPEATS.value)
                for steps in _RECORDING_STEPS.value]
  if recordings:
    print()
    print(tables.format_table(recordings, _RECORDING_COLUMNS))
  output_flags.write('agents.benchmark', {
      'numpy': np.__version__, 'numba': numba.__version__,
      'mujoco': mujoco.__version__, 'cores': cores,
      'limit_control_steps_per_second_per_core': limit,
      'limit_samples': limit_samples,
      'raw_on_all_cores_control_steps_per_second': raw_on_cores[cores],
      'raw_on_all_cores_samples': together_samples,
      'environments': environments, 'anchors': anchors,
      'composer_step_costs': stages, 'lane_step_costs': lanes,
      'rates': rates, 'training': training, 'evaluation': evaluations,
      'scaling': sweep, 'recording': recordings})


if __name__ == '__main__':
  app.run(main)
