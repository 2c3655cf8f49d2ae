r"""Trains a linear policy with ARS on a hexapod task.

With no flags: the paper's RL-CPG tripod policy on `rough_walk` (8
directions, step 0.015, noise 0.05), in worker processes on every core.

    python -m agents.train --logdir=runs/rl_cpg
    python -m agents.train --action_space=joints --logdir=runs/rl
    python -m agents.train --backend=ray --ray_address=auto --num_workers=64
    python -m agents.train --logdir=runs/rl_cpg --resume
    python -m agents.train --terrain=mixed --curriculum --iterations=700 \
        --logdir=runs/rl_cpg_curriculum
    python -m agents.train --terrain=steps --difficulty=0.6
    python -m agents.train --second_terrain=mixed --second_difficulty=0.5
    python -m agents.train --damage_reflex \
        --train_damage='{"kinds": ["lost", "passive"], "probability": 0.5}'
    python -m agents.train --damage_reflex --intact_policy=rl_cpg \
        --train_damage='{"kinds": ["lost", "passive", "locked"], \
        "probability": 1, "at": [0, 8]}' --logdir=runs/rl_cpg_robust

--terrain picks a family of the `terrain_walk` task (and that task);
--curriculum walks each direction at a level that rises with its progress,
--uniform_difficulty at a random difficulty (agents/curriculum.py).
--second_terrain sends --second_share of the directions to a family of the
ladder, so that one policy of the task learns both grounds.
--train_damage damages the training episodes only; --damage_reflex is saved
with the policy, which walks with it wherever it is loaded. --intact_policy
also writes switched_policy.npz: that policy until the reflex finds a leg,
the trained one from then on (`policies.switched_on_damage`).
"""

import dataclasses
import json
import os
import sys

from absl import app
from absl import flags

from agents.ars import policies
from agents.ars import training
from agents.ars import validation
from agents.cli import backend_flags
from agents.cli import environment_flags
from agents.cli import interrupts
from agents.recording import training_curves
from hexapod_suite import suite
from hexapod_suite import terrain_families

_DEFAULTS = training.TrainConfig()
_ACTION_SPACE = flags.DEFINE_enum(
    'action_space',
    _DEFAULTS.action_space,
    list(suite.ACTION_SPACES),
    'RL-CPG (cpg) or joint targets (joints).',
)
_ITERATIONS = flags.DEFINE_integer(
    'iterations', _DEFAULTS.iterations, 'ARS iterations.', lower_bound=0
)
_NUM_DIRECTIONS = flags.DEFINE_integer(
    'num_directions',
    _DEFAULTS.hyperparameters.num_directions,
    'Directions per iteration.',
    lower_bound=1,
)
_TOP_DIRECTIONS = flags.DEFINE_integer(
    'top_directions',
    _DEFAULTS.hyperparameters.top_directions,
    'Best directions used in the update (<= num_directions).',
    lower_bound=1,
)
_STEP_SIZE = flags.DEFINE_float(
    'step_size',
    _DEFAULTS.hyperparameters.step_size,
    'ARS step size.',
    lower_bound=0,
)
_NOISE = flags.DEFINE_float(
    'noise',
    _DEFAULTS.hyperparameters.noise,
    'Exploration noise std.',
    lower_bound=0,
)
_EPISODE_LENGTH = flags.DEFINE_integer(
    'episode_length',
    _DEFAULTS.episode_length,
    'Control steps per training episode.',
    lower_bound=1,
)
_SEED = flags.DEFINE_integer(
    'seed', _DEFAULTS.seed, 'Seed of the run.', lower_bound=0
)
_CURRICULUM = flags.DEFINE_bool(
    'curriculum', False, 'Difficulty by curriculum (with --terrain).'
)
_UNIFORM = flags.DEFINE_bool(
    'uniform_difficulty',
    False,
    'Difficulty drawn uniformly per direction (with --terrain).',
)
_SECOND_TERRAIN = flags.DEFINE_enum(
    'second_terrain',
    None,
    sorted(terrain_families.FAMILIES),
    'A terrain family that --second_share of the directions walk instead of '
    "the task's ground (the policy is still the task's).",
)
_SECOND_DIFFICULTY = flags.DEFINE_float(
    'second_difficulty',
    _DEFAULTS.second_difficulty,
    'Difficulty of --second_terrain.',
    lower_bound=0,
    upper_bound=1,
)
_SECOND_SHARE = flags.DEFINE_float(
    'second_share',
    _DEFAULTS.second_share,
    'Share of the directions on --second_terrain.',
    lower_bound=0,
    upper_bound=1,
)
_VALIDATE_EVERY = flags.DEFINE_integer(
    'validate_every',
    validation.DEFAULT_RUN.every,
    'Iterations between walks of the policy on the validation terrains '
    '(0: none).',
    lower_bound=0,
)
_VALIDATION_TERRAINS = flags.DEFINE_integer(
    'validation_terrains',
    _DEFAULTS.validation.terrains,
    'Validation terrains (their own seeds, apart from training and '
    'evaluation).',
    lower_bound=1,
)
_VALIDATION_STEPS = flags.DEFINE_integer(
    'validation_steps',
    _DEFAULTS.validation.steps,
    'Control steps per validation episode.',
    lower_bound=1,
)
_SELECT = flags.DEFINE_bool(
    'select_by_validation',
    validation.DEFAULT_RUN.select,
    'policy.npz is the iterate that walked farthest on the validation '
    'terrains (the last one goes to final_policy.npz).',
)
_REFLEX_OBSERVATION = flags.DEFINE_bool(
    'reflex_observation',
    _DEFAULTS.reflex_observation,
    'With --damage_reflex, the policy observes the legs the reflex found.',
)
_TRAIN_DAMAGE = flags.DEFINE_string(
    'train_damage',
    None,
    'Damage that the training episodes (and validations) walk and the '
    "saved policy's environment does not, as the task's damage keyword in "
    'JSON, e.g. \'{"kinds": ["lost", "passive"], "probability": 0.5, '
    '"at": [0, 20]}\'.',
)
_TRAIN_RANDOMIZATION = flags.DEFINE_string(
    'train_randomization',
    None,
    "Dynamics drawn per training episode (and validation), as the task's "
    'randomization keyword in JSON, e.g. \'{"friction": [0.3, 1.25], '
    '"latency": [0, 0.04]}\'.',
)
_INTACT_POLICY = flags.DEFINE_string(
    'intact_policy',
    None,
    'With --damage_reflex: a shipped policy or file that walks until the '
    'reflex finds a leg; the run trains the policy that walks from then '
    'on, and writes both as one, switched_policy.npz.',
)
_LOGDIR = flags.DEFINE_string('logdir', 'runs/rl_cpg', 'Run directory.')
SWITCHED_POLICY = 'switched_policy.npz'

_RESUME = flags.DEFINE_bool(
    'resume', False, 'Continue the run in --logdir from its checkpoint.'
)

flags.register_multi_flags_validator(
    ['curriculum', 'uniform_difficulty', 'terrain'],
    lambda values: (
        not (values['curriculum'] and values['uniform_difficulty'])
        and (
            values['terrain'] is not None
            or not (values['curriculum'] or values['uniform_difficulty'])
        )
    ),
    message='--curriculum and --uniform_difficulty exclude each other and '
    'need --terrain.',
)
flags.register_validator(
    'top_directions',
    lambda _: _TOP_DIRECTIONS.value <= _NUM_DIRECTIONS.value,
    message='--top_directions must not exceed --num_directions.',
)


def _print_progress(figures: dict) -> None:
  done = figures['iteration'] + 1
  remaining = (figures['iterations'] - done) * figures['wall_time_s']
  level = (
      f", difficulty {figures['difficulty_mean']:.2f}"
      if 'difficulty_mean' in figures
      else ''
  )
  if figures['diverged']:
    level += f", {figures['diverged']} diverged"
  if 'validation_distance' in figures:
    level += f", validation {figures['validation_distance']:.3f} m"
  print(
      f"iteration {done}/{figures['iterations']}: return "
      f"{figures['return_mean']:.1f} (max {figures['return_max']:.1f}), "
      f"forward {figures['forward_distance_mean']:.2f} m, falls "
      f"{figures['falls']}{level}, {figures['env_steps_per_second']:.0f} "
      f'env steps/s, ETA {remaining / 60:.1f} min',
      flush=True,
  )


def _conditions() -> dict:
  """--train_damage and --train_randomization as `TrainConfig.conditions`."""
  conditions = {}
  for name, flag in (
      ('damage', _TRAIN_DAMAGE),
      ('randomization', _TRAIN_RANDOMIZATION),
  ):
    if flag.value is None:
      continue
    try:
      conditions[name] = json.loads(flag.value)
    except json.JSONDecodeError as error:
      raise ValueError(f'--{flag.name} is not JSON: {error}.') from None
  return conditions


def main(argv):
  del argv  # Unused.
  if environment_flags.DAMAGE.value is not None:
    sys.exit(
        'agents.train: --damage is for walking (record, evaluate, explore); '
        "training's damage is --train_damage, which the saved policy does "
        'not keep.'
    )
  if environment_flags.GAIT_SCHEDULE.value:
    sys.exit(
        'agents.train: --gait_schedule is for walking (record, explore, '
        'demo); a policy trains on one --gait.'
    )
  try:
    schedule = (
        'curriculum'
        if _CURRICULUM.value
        else 'uniform'
        if _UNIFORM.value
        else 'fixed'
    )
    config = training.TrainConfig(
        task=environment_flags.task(),
        terrain=environment_flags.TERRAIN.value,
        difficulty=environment_flags.DIFFICULTY.value,
        schedule=schedule,
        second_terrain=_SECOND_TERRAIN.value,
        second_difficulty=_SECOND_DIFFICULTY.value,
        second_share=_SECOND_SHARE.value,
        gait=environment_flags.GAIT.value,
        action_space=_ACTION_SPACE.value,
        iterations=_ITERATIONS.value,
        episode_length=_EPISODE_LENGTH.value,
        seed=_SEED.value,
        hyperparameters=dataclasses.replace(
            _DEFAULTS.hyperparameters,
            num_directions=_NUM_DIRECTIONS.value,
            top_directions=_TOP_DIRECTIONS.value,
            step_size=_STEP_SIZE.value,
            noise=_NOISE.value,
        ),
        validation=validation.ValidationConfig(
            every=_VALIDATE_EVERY.value,
            terrains=_VALIDATION_TERRAINS.value,
            steps=_VALIDATION_STEPS.value,
            # Selection is on by default, but not without validations
            # unless asked for (ValidationConfig then refuses it).
            select=_SELECT.value
            and (_VALIDATE_EVERY.value > 0 or _SELECT.present),
        ),
        damage_reflex=environment_flags.DAMAGE_REFLEX.value,
        reflex_observation=_REFLEX_OBSERVATION.value,
        conditions=_conditions(),
    )
    intact = (
        None
        if _INTACT_POLICY.value is None
        else policies.load(_INTACT_POLICY.value)
    )
    if intact is not None and not config.damage_reflex:
      raise ValueError('--intact_policy needs --damage_reflex.')
  except (ValueError, TypeError) as error:
    sys.exit(f'agents.train: {error}')
  backend_flags.compile_ahead_of_workers([config.action_space])
  backend = backend_flags.make_backend()
  # The checkpoint is replaced whole after each iteration: a resume goes on
  # from the last complete one, after Ctrl-C or a write that failed.
  with interrupts.stopped_cleanly(
      'agents.train',
      'resume with the same flags and --resume (the '
      f'checkpoint in {_LOGDIR.value} is the last complete iteration; '
      'without one, start again).',
  ):
    try:
      training.train(
          config,
          _LOGDIR.value,
          backend,
          resume=_RESUME.value,
          report=_print_progress,
          curves=training_curves.write,
      )
    except ValueError as error:
      sys.exit(f'agents.train: {error}')
    finally:
      backend.close()
  print(f'policy written to {os.path.join(_LOGDIR.value, training.POLICY)}')
  if intact is not None:
    path = os.path.join(_LOGDIR.value, SWITCHED_POLICY)
    try:
      policies.switched_on_damage(
          intact, policies.read(os.path.join(_LOGDIR.value, training.POLICY))
      ).save(path)
    except ValueError as error:
      sys.exit(f'agents.train: {error}')
    print(f'{_INTACT_POLICY.value} until the reflex finds a leg: {path}')


if __name__ == '__main__':
  app.run(main)
