"""A study: one configuration trained over seeds, each seed measured.

A study directory holds a folder per configuration and, in it, one per seed:

    <study>/<config>/seed_<k>/    the training run (agents.train's logdir)
        evaluation_<setting>.csv  its policy on the evaluation terrains
    <study>/<config>/curves.csv   every seed's validation curve
    <study>/<config>/results.csv  every seed's episodes, every setting

Each step is kept as soon as it is done: the training checkpoint after every
iteration, an evaluation when its episodes are done. Stopped anywhere and
started again with the same arguments, a study goes on where it was, losing
at most the iteration or the evaluation in flight; a seed's run stays
bit-identical to one that was never stopped (`training.train`'s resume).
"""

import csv
import dataclasses
import json
import os
from typing import Callable, Optional, Sequence

from agents.ars import training
from agents.ars import validation
from agents.measuring import episodes
from agents.measuring import evaluation
from agents.ppo import config as ppo_config
from agents.recording import training_curves
from agents.studies import configs
from hexapod_suite import atomic_files

CURVES = 'curves.csv'
RESULTS = 'results.csv'
# The figures of a validation row in curves.csv, after its run's columns.
CURVE_COLUMNS = (
    'config',
    'seed',
    'setting',
    'iteration',
    'env_steps',
    'wall_time_s',
    'distance_mean',
    'falls',
)
# 'controller' is the configuration's name, or with '_last' its last
# iterate where the run selected another; 'seed' is the terrain's.
RESULT_COLUMNS = (
    'config',
    'training_seed',
    'setting',
    *episodes.EPISODE_COLUMNS,
)
EPISODE_STEPS = 5000  # The evaluation's 50 s, as Table 2's.
NUM_TERRAINS = 100


@dataclasses.dataclass(frozen=True)
class Plan:
  """What a study measures: its settings, terrains and episode length."""

  settings: Sequence[str] = tuple(configs.SETTINGS)
  num_terrains: int = NUM_TERRAINS
  steps: int = EPISODE_STEPS
  terrain_seed: int = 0  # Of `evaluation.terrain_seeds`: Table 2's terrains.
  # The pure CPG's walk on the validation terrains, the learners' line.
  cpg_validation: validation.ValidationConfig = validation.ValidationConfig()

  def __post_init__(self):
    for name in self.settings:
      if name not in configs.SETTINGS:
        raise ValueError(
            f'Unknown setting {name!r}; valid: ' f'{list(configs.SETTINGS)}.'
        )


def seed_directory(study: str, config: configs.StudyConfig, seed: int) -> str:
  return os.path.join(study, config.name, f'seed_{seed}')


def run(
    study: str,
    config: configs.StudyConfig,
    seeds: Sequence[int],
    backend,
    plan: Plan = Plan(),
    report: Optional[Callable[[str], None]] = None,
    train_report: Optional[Callable[[dict], None]] = None,
) -> None:
  """Trains and measures `config` for each of `seeds`, going on from what
  `study` already holds, then rewrites the configuration's tables.

  The configuration's folder is held by this process throughout
  (`atomic_files.exclusive_directory`; another study of it is refused).
  Every learner calls `train_report` with the same figures: `iteration`
  (the last one done, from 0), `iterations`, and where it has them
  `return_mean` and `validation_distance`.
  """
  seeds = [0] if not config.trains else list(seeds)
  folder = os.path.join(study, config.name)
  with atomic_files.exclusive_directory(folder):
    for seed in seeds:
      directory = seed_directory(study, config, seed)
      if config.trains:
        _train(
            config.train_config(seed), directory, backend, report, train_report
        )
      else:
        os.makedirs(directory, exist_ok=True)
        for setting in plan.settings:
          _validate_pure_cpg(config, setting, directory, backend, plan, report)
      for setting in plan.settings:
        _evaluate(config, seed, setting, directory, backend, plan, report)
      # After every seed: a report can read what is done so far.
      write_tables(study, config, plan)


def _say(report, line: str) -> None:
  if report is not None:
    report(line)


def learner(train_config):
  """The training module of a run's configuration: ARS's, or for a
  `PPOConfig` PPO's (which needs the [examples] extra)."""
  if isinstance(train_config, ppo_config.PPOConfig):
    from agents.ppo import training as ppo_training  # noqa: PLC0415

    return ppo_training
  return training


def _train(train_config, directory: str, backend, report, train_report) -> None:
  """The seed's run: started, resumed, or (with its policy written) kept."""
  module = learner(train_config)
  if os.path.exists(os.path.join(directory, module.POLICY)):
    _say(report, f'{directory}: trained')
    return
  resume = os.path.exists(os.path.join(directory, module.CHECKPOINT))
  _say(report, f"{directory}: {'resuming' if resume else 'training'}")
  # ARS writes its curves for the Rerun viewer; PPO's learner has none.
  options = {'curves': training_curves.write} if module is training else {}
  module.train(
      train_config,
      directory,
      backend,
      resume=resume,
      report=train_report,
      **options,
  )


def validation_setting(config: training.TrainConfig) -> str:
  """The setting a run validates at: its training ground, or for the
  ladder at the run's difficulty."""
  if config.terrain is None:
    return 'paper' if config.task == 'rough_walk' else config.task
  for name, setting in configs.SETTINGS.items():
    if (
        setting.task_kwargs.get('terrain') == config.terrain
        and setting.difficulty == config.difficulty
    ):
      return name
  return f'{config.terrain}@{config.difficulty:g}'


def _validation_path(directory: str, setting: str) -> str:
  return os.path.join(directory, f'validation_{setting}.json')


def _validate_pure_cpg(
    config: configs.StudyConfig,
    setting_name: str,
    directory: str,
    backend,
    plan: Plan,
    report,
) -> None:
  """The pure CPG on the validation terrains: the line a learner's
  validation curve is read against."""
  path = _validation_path(directory, setting_name)
  if os.path.exists(path):
    return
  _say(report, f'{path}: measuring')
  setting = configs.SETTINGS[setting_name]
  policy = episodes.controller(
      'cpg', setting.task, config.gait, setting.task_kwargs
  )
  results = backend.run(
      validation.specs(policy, plan.cpg_validation, setting.difficulty)
  )
  row = dict(validation.summary(0, results), env_steps=0, wall_time_s=0.0)
  atomic_files.write_json(path, row)


def _evaluation_path(directory: str, setting: str) -> str:
  return os.path.join(directory, f'evaluation_{setting}.csv')


def _evaluate(
    config: configs.StudyConfig,
    seed: int,
    setting_name: str,
    directory: str,
    backend,
    plan: Plan,
    report,
) -> None:
  """The seed's policies (or the pure CPG) on the setting's terrains."""
  path = _evaluation_path(directory, setting_name)
  if os.path.exists(path):
    _say(report, f'{path}: measured')
    return
  _say(report, f'{path}: measuring')
  setting = configs.SETTINGS[setting_name]
  controllers = {}
  module = learner(config.train_config(seed)) if config.trains else training
  for file, suffix in (
      ((module.POLICY, ''), (module.FINAL_POLICY, '_last'))
      if config.trains
      else (('cpg', ''),)
  ):
    source = os.path.join(directory, file) if config.trains else 'cpg'
    if config.trains and not os.path.exists(source):
      continue
    policy = episodes.controller(
        source,
        setting.task,
        config.gait,
        setting.task_kwargs,
        module.load_policy,
    )
    controllers[config.name + suffix] = policy
  seeds = evaluation.terrain_seeds(plan.terrain_seed, plan.num_terrains)
  results = evaluation.evaluate(
      controllers, seeds, plan.steps, backend, difficulty=setting.difficulty
  )
  rows = [
      dict(
          config=config.name,
          training_seed=seed,
          setting=setting_name,
          **result.row,
      )
      for result in results
  ]
  _write_csv(path, RESULT_COLUMNS, rows)


def _write_csv(path: str, columns: Sequence[str], rows) -> None:
  with atomic_files.atomic_path(path) as temporary:
    with open(temporary, 'w', newline='') as f:
      writer = csv.DictWriter(f, fieldnames=columns)
      writer.writeheader()
      writer.writerows(rows)


def curve_rows(
    config: configs.StudyConfig, seed: int, directory: str
) -> list[dict]:
  """The seed's validation rows as curves.csv holds them (those written so
  far): its run's, or the pure CPG's one row per setting."""
  if not config.trains:
    rows = []
    for setting in configs.SETTINGS:
      path = _validation_path(directory, setting)
      if os.path.exists(path):
        with open(path) as f:
          rows.append(dict(json.load(f), setting=setting))
  else:
    rows = learner(config.train_config(seed)).validations(directory)
    setting = validation_setting(config.train_config(seed))
    rows = [dict(row, setting=setting) for row in rows]
  return [
      dict(
          config=config.name,
          seed=seed,
          **{k: row[k] for k in CURVE_COLUMNS[2:]},
      )
      for row in rows
  ]


def seeds_in(study: str, config: configs.StudyConfig) -> list[int]:
  """The seeds the study holds a folder of, in order."""
  folder = os.path.join(study, config.name)
  if not os.path.isdir(folder):
    return []
  return sorted(
      int(name[len('seed_') :])
      for name in os.listdir(folder)
      if name.startswith('seed_') and name[len('seed_') :].isdigit()
  )


def write_tables(study: str, config: configs.StudyConfig, plan: Plan) -> None:
  """curves.csv and results.csv of the configuration, from every seed's
  folder in the study (what each holds so far)."""
  curves, results = [], []
  for seed in seeds_in(study, config):
    directory = seed_directory(study, config, seed)
    curves += curve_rows(config, seed, directory)
    for setting in plan.settings:
      path = _evaluation_path(directory, setting)
      if os.path.exists(path):
        with open(path, newline='') as f:
          results += list(csv.DictReader(f))
  folder = os.path.join(study, config.name)
  _write_csv(os.path.join(folder, CURVES), CURVE_COLUMNS, curves)
  _write_csv(os.path.join(folder, RESULTS), RESULT_COLUMNS, results)
