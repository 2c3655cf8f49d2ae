r"""Trains a configuration over seeds and measures every seed.

    python -m agents.study --config=rl_cpg --seeds=0-4
    python -m agents.study --config=cpg          # the baseline, no training
    python -m agents.study --config=ars_joints --seeds=0-2
    python -m agents.study --report --output_dir=docs

Each seed is the configuration's training run (`agents/studies/configs.py`
says which command each equals), validated on fixed terrains as it trains,
then measured on the evaluation's 100 terrains at the paper's setting and
the ladder's hard one. Everything goes under --study_dir/<config>/; stopped
at any point, the same command goes on from there. Each seed measured is
copied to --archive_dir (`docs/study_runs`, committed), and a seed held
there is not trained again. `--report` reads every configuration the record
and the study hold and writes the cross-seed statistics
(rliable), the learning curves and the performance profiles to
--output_dir.
"""

import os
import sys

# A study never renders. With MuJoCo's EGL loaded, PPO's PyTorch would crash
# (agents/ppo/training.py); without a renderer it cannot.
os.environ['MUJOCO_GL'] = 'disabled'

from absl import app
from absl import flags
from absl import logging

from agents.cli import backend_flags
from agents.cli import interrupts
from agents.studies import archive
from agents.studies import configs
from agents.studies import report
from agents.studies import runner

_CONFIG = flags.DEFINE_enum(
    'config',
    'rl_cpg',
    list(configs.CONFIGS),
    'The configuration to train over seeds.',
)
_SEEDS = flags.DEFINE_string(
    'seeds', '0-4', "Training seeds: 'A-B' (both included) or " "'A,B,...'."
)
_STUDY_DIR = flags.DEFINE_string(
    'study_dir', 'studies', 'Where the runs and their tables go.'
)
_SETTINGS = flags.DEFINE_list(
    'settings', list(configs.SETTINGS), 'Where each seed is measured.'
)
_NUM_TERRAINS = flags.DEFINE_integer(
    'num_terrains',
    runner.NUM_TERRAINS,
    'Evaluation terrains per setting.',
    lower_bound=1,
)
_ARCHIVE_DIR = flags.DEFINE_string(
    'archive_dir',
    archive.ARCHIVE_DIR,
    "The studies' record: each finished seed's tables, committed. A seed "
    'it holds is not trained again; --report reads it beside --study_dir. '
    'Only the default measurement (every setting, 100 terrains, 50 s) is '
    "recorded; '' records and reads none.",
)
_REPORT = flags.DEFINE_bool(
    'report',
    False,
    'Write the cross-seed statistics of every configuration '
    'the study holds to --output_dir, and train nothing.',
)
_OUTPUT_DIR = flags.DEFINE_string(
    'output_dir', 'docs', 'Where --report writes.'
)
_STEPS = flags.DEFINE_integer(
    'steps',
    runner.EPISODE_STEPS,
    'Control steps per evaluation episode.',
    lower_bound=1,
)


def parse_seeds(text: str) -> list[int]:
  """'0-4' -> [0, 1, 2, 3, 4]; '1,5' -> [1, 5]; ValueError otherwise."""
  seeds = []
  for part in text.split(','):
    low, dash, high = part.strip().partition('-')
    try:
      first = int(low)
      last = int(high) if dash else first
    except ValueError:
      raise ValueError(
          f'--seeds: {part!r} is not a seed or a range ' 'A-B.'
      ) from None
    if first < 0 or last < first:
      raise ValueError(f'--seeds: {part!r} is not a range of seeds >= 0.')
    seeds += range(first, last + 1)
  if len(set(seeds)) != len(seeds):
    raise ValueError(f'--seeds: {text!r} names a seed twice.')
  return seeds


def _print_iteration(figures: dict) -> None:
  done = figures['iteration'] + 1
  if done % 10 and done != figures['iterations']:
    return
  parts = []
  if 'return_mean' in figures:
    parts.append(f"return {figures['return_mean']:.1f}")
  if 'validation_distance' in figures:
    parts.append(f"validation {figures['validation_distance']:.3f} m")
  print(
      f"  iteration {done}/{figures['iterations']}: {', '.join(parts)}",
      flush=True,
  )


def _report() -> None:
  logging.set_verbosity(logging.WARNING)  # rliable logs every estimate.
  try:
    report.write(
        [f for f in (_ARCHIVE_DIR.value, _STUDY_DIR.value) if f],
        _OUTPUT_DIR.value,
    )
  except ValueError as error:
    sys.exit(f'agents.study: {error}')
  with open(f'{_OUTPUT_DIR.value}/{report.MARKDOWN_FILE}') as f:
    print(f.read())
  print(f'{", ".join(report.OUTPUT_FILES)} written to {_OUTPUT_DIR.value}')


def main(argv):
  del argv  # Unused.
  if _REPORT.value:
    with interrupts.stopped_cleanly('agents.study', 'nothing was written.'):
      _report()
    return
  try:
    seeds = parse_seeds(_SEEDS.value)
    plan = runner.Plan(
        settings=tuple(_SETTINGS.value),
        num_terrains=_NUM_TERRAINS.value,
        steps=_STEPS.value,
    )
  except ValueError as error:
    sys.exit(f'agents.study: {error}')
  config = configs.config(_CONFIG.value)
  backend_flags.compile_ahead_of_workers()
  backend = backend_flags.make_backend()
  with interrupts.stopped_cleanly(
      'agents.study',
      'run the same command again to go on (each seed '
      'resumes from its last complete iteration or evaluation).',
  ):
    options = dict(
        report=lambda line: print(line, flush=True),
        train_report=_print_iteration,
    )
    try:
      if _ARCHIVE_DIR.value and plan == runner.Plan():
        archive.run(
            _ARCHIVE_DIR.value,
            _STUDY_DIR.value,
            config,
            seeds,
            backend,
            plan,
            **options,
        )
      else:
        runner.run(_STUDY_DIR.value, config, seeds, backend, plan, **options)
    except ValueError as error:
      sys.exit(f'agents.study: {error}')
    finally:
      backend.close()
  print(f'tables in {_STUDY_DIR.value}/{config.name}/')


if __name__ == '__main__':
  app.run(main)
