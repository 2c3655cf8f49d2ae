r"""Table 2 of the paper: RL-CPG vs CPG vs joint-space RL on random terrains.

Every controller walks the same terrains (seeds that no training run uses)
from the same start; writes results.csv, summary.json, table.md, figures and
evaluation.rrd to --output_dir.

    python -m agents.evaluate --output_dir=/tmp/evaluation
    python -m agents.evaluate --num_terrains=2 --steps=100 \
        --policy=rl_cpg=runs/default/policy.npz --output_dir=/tmp/tiny
    python -m agents.evaluate --terrain=steps --difficulty=0.6 \
        --controllers=rl_cpg_curriculum,cpg,rl --output_dir=/tmp/steps
    python -m agents.evaluate --sweep --num_terrains=50 --output_dir=/tmp/sweep
    python -m agents.evaluate --robustness --num_terrains=50 --steps=3000 \
        --output_dir=/tmp/robustness

A learned controller is a shipped policy (agents/trained/NAME.npz) by
default; --policy=NAME=PATH walks another policy in its place.
--terrain walks a family of `terrain_walk` at --difficulty; --sweep walks
every family x --sweep_difficulties x controller (default: the pure
tripod, tetrapod and wave CPGs and the shipped RL-CPG) and writes
difficulty_sweep.csv / .png / .json. --robustness walks every controller
with each damage of --conditions and intact, at each of --settings, and
writes robustness.csv / .md / .png / .json: the share of its own intact
distance each keeps.
"""

import contextlib
import sys
import time

from absl import app
from absl import flags
import numpy as np

from agents.ars import validation
from agents.cli import backend_flags
from agents.cli import environment_flags
from agents.cli import interrupts
from agents.measuring import evaluation
from agents.measuring import robustness
from agents.measuring import settings
from agents.measuring import sweep
from hexapod_suite import atomic_files
from hexapod_suite import tasks
from hexapod_suite import terrain

_CONTROLLERS = flags.DEFINE_list(
    'controllers', list(evaluation.CONTROLLERS), 'Controllers to compare.'
)
_POLICY = flags.DEFINE_multi_string(
    'policy',
    [],
    'NAME=PATH: the learned controller NAME walks the policy '
    'PATH (a file or a shipped name) instead of the shipped NAME.',
)
# Table 2's two learned controllers, by the flags the documented commands
# use: --rl_cpg_policy=PATH is --policy=rl_cpg=PATH.
_POLICY_ALIASES = {
    name: flags.DEFINE_string(
        f'{name}_policy', None, f'The same as --policy={name}=PATH.'
    )
    for name in ('rl_cpg', 'rl')
}
_SWEEP = flags.DEFINE_bool(
    'sweep', False, 'Every family x difficulty x ' 'controller.'
)
_SWEEP_DIFFICULTIES = flags.DEFINE_list(
    'sweep_difficulties',
    [str(d) for d in sweep.DIFFICULTIES],
    'Difficulties of --sweep.',
)
_FAMILIES = flags.DEFINE_list(
    'families', list(sweep.FAMILIES), 'Terrain families of --sweep.'
)
_ROBUSTNESS = flags.DEFINE_bool(
    'robustness',
    False,
    'Every controller damaged (--conditions) at every --settings, against '
    'itself intact, on the same terrains; writes robustness.csv / .md / '
    '.png / .json (default controllers: the pure gaits and the shipped '
    'RL-CPGs).',
)
_CONDITIONS = flags.DEFINE_list(
    'conditions',
    list(robustness.CONDITIONS),
    'Conditions of --robustness: damage and randomisation (intact is always '
    'walked).',
)
_SETTINGS = flags.DEFINE_list(
    'settings',
    list(settings.SETTINGS),
    "Settings of --robustness: the paper's ground, the hard ladder.",
)
_NUM_TERRAINS = flags.DEFINE_integer(
    'num_terrains', 100, 'Random terrains.', lower_bound=1
)
_STEPS = flags.DEFINE_integer(
    'steps', 5000, 'Control steps per episode.', lower_bound=1
)
_SEED = flags.DEFINE_integer(
    'seed', 0, 'Seed of the terrain seeds and the ' 'bootstrap.', lower_bound=0
)
_OUTPUT_DIR = flags.DEFINE_string(
    'output_dir', 'evaluation', 'Where the results go.'
)
_VALIDATION_TERRAINS = flags.DEFINE_bool(
    'validation_terrains',
    False,
    "Walk --num_terrains of training's validation terrains "
    "(agents.ars.validation.terrain_seeds) instead of the evaluation's: "
    'for choosing between controllers, so '
    "that the evaluation's terrains stay unseen until a choice is measured.",
)
_SCENES = flags.DEFINE_bool(
    'scenes',
    True,
    "Walk each controller again on Figure 8's terrain (0) "
    'and record it in 3D into evaluation.rrd.',
)

_ERR_POLICY = (
    'agents.evaluate: --policy={override}: expected NAME=PATH, '
    'NAME one of the learned controllers {valid}.'
)
_ERR_POLICY_TWICE = (
    "agents.evaluate: --policy: the {name!r} controller's "
    'policy is given twice.'
)

flags.register_validator(
    'controllers',
    lambda names: bool(names)
    and {n.removesuffix('+' + robustness.REFLEX) for n in names}
    <= set(evaluation.ALL_CONTROLLERS),
    message=f'--controllers must name controllers among '
    f'{list(evaluation.ALL_CONTROLLERS)} (with --robustness, each also '
    f'+{robustness.REFLEX}).',
)

flags.register_validator(
    'conditions',
    lambda names: set(names) <= set(robustness.CONDITIONS),
    message=f'--conditions must name conditions among '
    f'{list(robustness.CONDITIONS)}.',
)
flags.register_validator(
    'settings',
    lambda names: bool(names) and set(names) <= set(settings.SETTINGS),
    message=f'--settings must name settings among {list(settings.SETTINGS)}.',
)
flags.register_validator(
    'families',
    lambda names: set(names) <= set(sweep.FAMILIES),
    message=f'--families must name families among {list(sweep.FAMILIES)}.',
)


class _Progress:
  """Prints one line every few seconds: episodes done, rate and ETA."""

  def __init__(self, interval: float = 5.0):
    self._start = self._last = time.perf_counter()
    self._interval = interval

  def __call__(self, done: int, total: int) -> None:
    now = time.perf_counter()
    if now - self._last < self._interval and done < total:
      return
    self._last = now
    rate = done / (now - self._start)
    print(
        f'episodes {done}/{total}, {60 * rate:.1f}/min, '
        f'ETA {(total - done) / rate / 60:.1f} min',
        flush=True,
    )


def _policy_paths() -> dict[str, str]:
  """The policy of each controller --policy (or an alias) names; exits
  where one is not NAME=PATH of a learned controller, or names it twice."""
  overrides = [override.partition('=') for override in _POLICY.value] + [
      (name, '=', alias.value)
      for name, alias in _POLICY_ALIASES.items()
      if alias.value is not None
  ]
  paths = {}
  for name, equals, path in overrides:
    if not equals or not path or name not in evaluation.ACTION_SPACES:
      sys.exit(
          _ERR_POLICY.format(
              override=f'{name}{equals}{path}',
              valid=list(evaluation.ACTION_SPACES),
          )
      )
    if name in paths:
      sys.exit(_ERR_POLICY_TWICE.format(name=name))
    paths[name] = path
  return paths


def _hold_output_dir(stack: contextlib.ExitStack) -> None:
  """Before the first episode: --output_dir is made and held for this
  process alone, or the evaluation stops here."""
  try:
    stack.enter_context(atomic_files.exclusive_directory(_OUTPUT_DIR.value))
  except ValueError as error:
    sys.exit(f'agents.evaluate: --output_dir: {error}')


def _walk(stack: contextlib.ExitStack, run) -> tuple[list, float]:
  """`run(backend)`'s rows on the flags' backend, with --output_dir held
  first, and the minutes it took; exits on a ValueError."""
  _hold_output_dir(stack)
  backend_flags.compile_ahead_of_workers()
  backend = backend_flags.make_backend()
  start = time.perf_counter()
  try:
    rows = run(backend)
  except ValueError as error:
    sys.exit(f'agents.evaluate: {error}')
  finally:
    backend.close()
  return rows, (time.perf_counter() - start) / 60


def _config(names, seeds, minutes: float, **more) -> dict:
  """What a sweep or a robustness table was run with, for its JSON."""
  return {
      'controllers': list(names),
      **more,
      'num_terrains': len(seeds),
      'steps': _STEPS.value,
      'seed': _SEED.value,
      'terrain_seeds': [int(s) for s in seeds],
      'wall_minutes': minutes,
  }


def _run_sweep(seeds, stack: contextlib.ExitStack) -> None:
  names = (
      _CONTROLLERS.value if _CONTROLLERS.present else list(sweep.CALIBRATION)
  )
  try:
    difficulties = [
        terrain.check_difficulty(float(d)) for d in _SWEEP_DIFFICULTIES.value
    ]
  except ValueError as error:
    sys.exit(f'agents.evaluate: --sweep_difficulties: {error}')
  policy_paths = _policy_paths()
  rows, minutes = _walk(
      stack,
      lambda backend: sweep.run(
          names,
          _FAMILIES.value,
          difficulties,
          seeds,
          _STEPS.value,
          backend,
          policy_paths,
          progress=_Progress(),
      ),
  )
  summary = sweep.summarise(rows, np.random.RandomState(_SEED.value))
  config = _config(
      names,
      seeds,
      minutes,
      families=_FAMILIES.value,
      difficulties=difficulties,
  )
  sweep.write_outputs(_OUTPUT_DIR.value, rows, summary, config)
  print(sweep.markdown(summary, names))
  print(
      f'{len(rows)} episodes in {minutes:.1f} min; results in '
      f'{_OUTPUT_DIR.value}'
  )


def _run_robustness(seeds, stack: contextlib.ExitStack) -> None:
  names = (
      _CONTROLLERS.value
      if _CONTROLLERS.present
      else list(robustness.CONTROLLERS)
  )
  policy_paths = _policy_paths()
  conditions = robustness.check_conditions(_CONDITIONS.value)
  rows, minutes = _walk(
      stack,
      lambda backend: robustness.run(
          names,
          conditions,
          _SETTINGS.value,
          seeds,
          _STEPS.value,
          backend,
          policy_paths,
          progress=_Progress(),
      ),
  )
  summary = robustness.summarise(rows, np.random.RandomState(_SEED.value))
  config = _config(
      names, seeds, minutes, conditions=conditions, settings=_SETTINGS.value
  )
  robustness.write_outputs(_OUTPUT_DIR.value, rows, summary, config, names)
  print(robustness.markdown(summary, names))
  print(
      f'{len(rows)} episodes in {minutes:.1f} min; results in '
      f'{_OUTPUT_DIR.value}'
  )


def main(argv):
  del argv  # Unused.
  # The outputs are written all at once at the end (all or none).
  with (
      interrupts.stopped_cleanly(
          'agents.evaluate', f'nothing was written to {_OUTPUT_DIR.value}.'
      ),
      contextlib.ExitStack() as stack,
  ):
    _evaluate(stack)


def _evaluate(stack: contextlib.ExitStack) -> None:
  if environment_flags.GAIT_SCHEDULE.value:
    sys.exit(
        'agents.evaluate: --gait_schedule is not evaluated; '
        'python -m agents.gait_report measures gait changes.'
    )
  if environment_flags.DAMAGE.value or environment_flags.DAMAGE_REFLEX.value:
    sys.exit(
        'agents.evaluate: --damage and --damage_reflex are not evaluated '
        'alone; --robustness walks every damage against intact, and '
        '--controllers=NAME+reflex adds the reflex there.'
    )
  seeds = (
      validation.terrain_seeds(_NUM_TERRAINS.value)
      if _VALIDATION_TERRAINS.value
      else evaluation.terrain_seeds(_SEED.value, _NUM_TERRAINS.value)
  )
  if _SWEEP.value:
    _run_sweep(seeds, stack)
    return
  if _ROBUSTNESS.value:
    _run_robustness(seeds, stack)
    return
  task = environment_flags.task()
  # The difficulty goes with each episode, not the environment, so that
  # one engine per family serves every difficulty.
  task_kwargs = (
      {'terrain': environment_flags.TERRAIN.value}
      if (environment_flags.TERRAIN.value)
      else {}
  )
  difficulty = environment_flags.difficulty()
  try:
    controllers = evaluation.make_controllers(
        _CONTROLLERS.value,
        task,
        environment_flags.GAIT.value,
        _policy_paths(),
        task_kwargs,
    )
  except ValueError as error:
    sys.exit(f'agents.evaluate: {error}')
  _hold_output_dir(stack)
  backend_flags.compile_ahead_of_workers()
  backend = backend_flags.make_backend()
  start = time.perf_counter()
  try:
    results = evaluation.evaluate(
        controllers,
        seeds,
        _STEPS.value,
        backend,
        progress=_Progress(),
        difficulty=difficulty,
    )
  finally:
    backend.close()
  minutes = (time.perf_counter() - start) / 60
  summary = evaluation.summarise(results, np.random.RandomState(_SEED.value))
  config = {
      'controllers': list(controllers),
      'task': task,
      'terrain': environment_flags.TERRAIN.value,
      'difficulty': difficulty,
      'gait': environment_flags.GAIT.value,
      'num_terrains': _NUM_TERRAINS.value,
      'steps': _STEPS.value,
      'seed': _SEED.value,
      'terrain_seeds': [int(s) for s in seeds],
      'policies': {
          name: policy.metadata for name, policy in controllers.items()
      },
      'backend': backend_flags.BACKEND.value,
      'num_workers': backend_flags.NUM_WORKERS.value,
      'wall_minutes': minutes,
  }
  evaluation.write_outputs(
      _OUTPUT_DIR.value,
      results,
      summary,
      config,
      tasks.CONTROL_TIMESTEP,
      scenes=controllers if _SCENES.value else None,
  )
  print(evaluation.table_markdown(summary, _NUM_TERRAINS.value, _STEPS.value))
  print(
      f'{len(results)} episodes in {minutes:.1f} min; results in '
      f'{_OUTPUT_DIR.value}'
  )


if __name__ == '__main__':
  app.run(main)
