"""The configurations a study trains over seeds, and where it measures them.

A configuration is a learner with every setting fixed but the seed: the
default command (`rl_cpg`), the gaits' and the curriculum's policies, and
the joint-space baselines with the settings the field uses for them. Each
seed's policy is measured at two settings, on the evaluation's terrains:
the paper's (`rough_walk`) and the ladder's hard setting (`terrain_walk`,
mixed families at difficulty 0.5).
"""

import dataclasses
from typing import Callable, Optional

from agents.ars import training
from agents.ars import update
from agents.ars import validation
from agents.measuring import settings
from agents.ppo import config as ppo_config

# The settings every seed is measured at (`measuring/settings.py`).
Setting = settings.Setting
SETTINGS = settings.SETTINGS


@dataclasses.dataclass(frozen=True)
class StudyConfig:
  """A learner with everything fixed but its seed.

  Attributes:
    name: the configuration's name, also its folder in a study.
    description: what it is, in a line, with the command it equals.
    gait: the gait it walks (its pure CPG is its baseline).
    train_config: the run of a seed (ARS's `TrainConfig` or PPO's
      `PPOConfig`); None for the pure CPG, which has
      nothing to train and one "seed".
  """

  name: str
  description: str
  gait: str = 'tripod'
  train_config: Optional[
      Callable[[int], training.TrainConfig | ppo_config.PPOConfig]
  ] = None

  @property
  def trains(self) -> bool:
    return self.train_config is not None


# Every RL-CPG run of a study validates as the default command does (every
# 25 iterations, keeping its best iterate); its last one is measured beside
# it (`runner`), and validating leaves the weights as they are.
RL_CPG_VALIDATION = validation.DEFAULT_RUN


def _default(seed: int, **changes) -> training.TrainConfig:
  """The default command's run (`python -m agents.train --seed=S`), with
  `changes`, validated."""
  return dataclasses.replace(
      training.TrainConfig(seed=seed),
      **{'validation': RL_CPG_VALIDATION, **changes},
  )


# The default run's first hyperparameters: all 8 directions in
# every update (b = N).
V1_HYPERPARAMETERS = update.ARSConfig(top_directions=8)

# ARS on MuJoCo's Ant as its authors and rl-baselines3-zoo ran it: 60
# directions, the best 20, step 0.015, noise 0.025, normalised observations
# (../shared/reference/baselines.md). 150 iterations are at most 18 M env
# steps (60 x 2 x 1000 x 150), which fits 45 min on 2 cores.
ARS_ANT = update.ARSConfig(
    num_directions=60, top_directions=20, step_size=0.015, noise=0.025
)
ARS_ANT_ITERATIONS = 150
# The joint-space learners validate about as often in env steps as the
# default run (every 4 x 120 k steps against its 25 x 16 k), and keep their
# best iterate too.
_JOINT_VALIDATION = validation.ValidationConfig(every=4, select=True)

# PPO gets the env steps of the ARS learner on its action space: the
# default run's 4 M on the CPG action (977 iterations of 16 x 256 steps),
# ARS_ANT's 18 M on the joints (4395). Each validates about as often in env
# steps as its ARS counterpart, and keeps its best iterate.
PPO_CPG = ppo_config.PPOConfig()
PPO_JOINTS = ppo_config.PPOConfig(
    action_space='joints',
    iterations=4395,
    validation=validation.ValidationConfig(every=120, select=True),
)

CONFIGS = {
    config.name: config
    for config in (
        StudyConfig(
            'cpg', 'The pure CPG tripod: the RL-CPG action space at ' 'zero.'
        ),
        StudyConfig('cpg_tetrapod', 'The pure CPG tetrapod.', gait='tetrapod'),
        StudyConfig('cpg_wave', 'The pure CPG wave.', gait='wave'),
        StudyConfig(
            'rl_cpg', 'python -m agents.train --seed=S', train_config=_default
        ),
        StudyConfig(
            'rl_cpg_v1',
            'the same with --top_directions=8: every '
            'direction in the update, the first default (the '
            'shipped rl_cpg_v1)',
            train_config=lambda seed: _default(
                seed, hyperparameters=V1_HYPERPARAMETERS
            ),
        ),
        StudyConfig(
            'rl_cpg_tetrapod',
            'the same with --gait=tetrapod',
            gait='tetrapod',
            train_config=lambda seed: _default(seed, gait='tetrapod'),
        ),
        StudyConfig(
            'rl_cpg_wave',
            'the same with --gait=wave',
            gait='wave',
            train_config=lambda seed: _default(seed, gait='wave'),
        ),
        StudyConfig(
            'rl_cpg_curriculum',
            'the same with --terrain=mixed ' '--curriculum --iterations=700',
            train_config=lambda seed: _default(
                seed,
                task='terrain_walk',
                terrain='mixed',
                schedule='curriculum',
                iterations=700,
            ),
        ),
        StudyConfig(
            'ars_joints',
            "ARS on the joints with the ARS paper's Ant "
            "settings, on the paper's ground",
            train_config=lambda seed: _default(
                seed,
                action_space='joints',
                hyperparameters=ARS_ANT,
                iterations=ARS_ANT_ITERATIONS,
                validation=_JOINT_VALIDATION,
            ),
        ),
        StudyConfig(
            'ars_joints_curriculum',
            'ARS on the joints with the Ant '
            'settings, across the ladder with the curriculum',
            train_config=lambda seed: _default(
                seed,
                action_space='joints',
                hyperparameters=ARS_ANT,
                iterations=ARS_ANT_ITERATIONS,
                task='terrain_walk',
                terrain='mixed',
                schedule='curriculum',
                validation=_JOINT_VALIDATION,
            ),
        ),
        StudyConfig(
            'ppo_cpg',
            'Stable-Baselines3 PPO on the RL-CPG action, on '
            'the vector env (agents.ppo; the [examples] extra)',
            train_config=lambda seed: dataclasses.replace(PPO_CPG, seed=seed),
        ),
        StudyConfig(
            'ppo_joints',
            'Stable-Baselines3 PPO on the joints, '
            'normalised actions, the action filter (agents.ppo)',
            train_config=lambda seed: dataclasses.replace(
                PPO_JOINTS, seed=seed
            ),
        ),
    )
}


def config(name: str) -> StudyConfig:
  """The configuration called `name`; ValueError naming the valid ones."""
  if name not in CONFIGS:
    raise ValueError(
        f'Unknown study configuration {name!r}; valid: ' f'{list(CONFIGS)}.'
    )
  return CONFIGS[name]
