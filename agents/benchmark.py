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
    python -m agents.benchmark --quick  # The headline rows, ~2 min.
"""

from absl import app
from absl import flags

from agents.cli import output_flags
from agents.measuring import speed_report

_DEFAULTS = speed_report.Settings()
_TASKS = flags.DEFINE_list(
    'tasks', list(_DEFAULTS.tasks), 'Tasks to measure; the first is the limit.'
)
_STEPS = flags.DEFINE_integer(
    'steps', _DEFAULTS.steps, 'Control steps per repeat.', lower_bound=1
)
_REPEATS = flags.DEFINE_integer(
    'repeats', _DEFAULTS.repeats, 'Repeats; the median is kept.', lower_bound=1
)
_TRAINING_ITERATIONS = flags.DEFINE_integer(
    'training_iterations',
    _DEFAULTS.training_iterations,
    'ARS iterations of the default run timed with 1 worker and with every '
    'core (the first is start-up and not counted); 0 skips training.',
    lower_bound=0,
)
_TRAINING_EPISODE_LENGTH = flags.DEFINE_integer(
    'training_episode_length',
    _DEFAULTS.training_episode_length,
    "Episode length of those training iterations (the default run's).",
    lower_bound=1,
)
_BACKENDS = flags.DEFINE_list(
    'backends', list(_DEFAULTS.backends), 'Training backends to time.'
)
_EVALUATION_EPISODES = flags.DEFINE_integer(
    'evaluation_episodes',
    _DEFAULTS.evaluation_episodes,
    'Pure-CPG evaluation episodes timed on every core; 0 skips them.',
    lower_bound=0,
)
_EVALUATION_STEPS = flags.DEFINE_integer(
    'evaluation_steps',
    _DEFAULTS.evaluation_steps,
    'Control steps per evaluation episode.',
    lower_bound=1,
)
_DIRECTIONS = flags.DEFINE_list(
    'directions',
    [str(d) for d in _DEFAULTS.directions],
    'Directions per iteration of the scaling sweep; empty skips it.',
)
_EPISODE_LENGTHS = flags.DEFINE_list(
    'episode_lengths',
    [str(n) for n in _DEFAULTS.episode_lengths],
    'Episode lengths of the scaling sweep.',
)
_SWEEP_EPISODE_LENGTH = flags.DEFINE_integer(
    'sweep_episode_length',
    _DEFAULTS.sweep_episode_length,
    'Episode length of the directions sweep.',
    lower_bound=1,
)
_RECORDING_STEPS = flags.DEFINE_list(
    'recording_steps',
    [str(n) for n in _DEFAULTS.recording_steps],
    'Episode lengths at which a recorded rl_cpg episode (agents.record) is '
    'timed against the same episode unrecorded; empty skips it.',
)
_LANE_ROLLOUTS = flags.DEFINE_integer(
    'lane_rollouts',
    _DEFAULTS.lane_rollouts,
    "Rollouts of the training lane timed part by part (the default run's "
    'share of one of 2 workers); 0 skips it.',
    lower_bound=0,
)
_VECTOR_ENVS = flags.DEFINE_list(
    'vector_envs',
    [str(n) for n in _DEFAULTS.vector_envs],
    'Environments of the vector env timed on every core; empty skips it.',
)
_QUICK = flags.DEFINE_bool(
    'quick',
    False,
    'The headline rows only, shorter (`speed_report.QUICK`: about 2 min '
    'on 2 cores); the flags given beside it still apply.',
)


def _integers(texts):
  return [int(text) for text in texts]


# Each field of `speed_report.Settings`: its flag, and how its value reads.
_FIELDS = {
    'tasks': (_TASKS, list),
    'steps': (_STEPS, int),
    'repeats': (_REPEATS, int),
    'training_iterations': (_TRAINING_ITERATIONS, int),
    'training_episode_length': (_TRAINING_EPISODE_LENGTH, int),
    'backends': (_BACKENDS, list),
    'evaluation_episodes': (_EVALUATION_EPISODES, int),
    'evaluation_steps': (_EVALUATION_STEPS, int),
    'directions': (_DIRECTIONS, _integers),
    'episode_lengths': (_EPISODE_LENGTHS, _integers),
    'sweep_episode_length': (_SWEEP_EPISODE_LENGTH, int),
    'recording_steps': (_RECORDING_STEPS, _integers),
    'lane_rollouts': (_LANE_ROLLOUTS, int),
    'vector_envs': (_VECTOR_ENVS, _integers),
}


def main(argv):
  del argv  # Unused.
  output_flags.check('agents.benchmark')
  report = speed_report.run(
      speed_report.chosen_settings(
          _QUICK.value,
          {
              name: read(holder.value)
              for name, (holder, read) in _FIELDS.items()
              if holder.present
          },
      )
  )
  output_flags.write('agents.benchmark', report)


if __name__ == '__main__':
  app.run(main)
