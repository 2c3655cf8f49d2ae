"""What determines a PPO run's result; importable without PyTorch.

The hyperparameters are `examples/sb3_ppo.py`'s (measured there): 16
environments of the batched vector env, rollouts of 256 steps each, 10
epochs of minibatches of 1024, learning rate 3e-4, gamma 0.99, tanh
networks of 64 x 64 for actor and critic, observations and rewards
normalised by `VecNormalize`, and actions low-passed by the environment as
ARS's are (`actions.ACTION_TIME_CONSTANT`). Training episodes are 10 s: the
paper's forward reward holds the distance since the start, which the
observation does not, so longer episodes leave more of the return to
chance for the critic. On the joints the action is normalised
(`gym_envs.LearnerActions`: 0 stands, +-1 is `JOINT_ACTION_SCALE`).
"""

import dataclasses
from typing import Optional

from agents.ars import validation
from hexapod_suite import arguments
from hexapod_suite import cpg
from hexapod_suite import suite

# Training terrains come from this range, as ARS's (`update.TRAINING_SEEDS`).
TRAINING_SEED_BASE = 1_000_000_000


@dataclasses.dataclass(frozen=True)
class PPOConfig:
  """A PPO run. An iteration is one rollout of `num_envs` x `n_steps`
  env steps and its update; `validation.every` counts iterations."""

  task: str = 'rough_walk'
  action_space: str = 'cpg'
  gait: str = 'tripod'
  seed: int = 0
  iterations: int = 977  # 4 M env steps, examples/sb3_ppo.py's budget.
  num_envs: int = 16
  n_steps: int = 256
  batch_size: int = 1024
  n_epochs: int = 10
  learning_rate: float = 3e-4
  gamma: float = 0.99
  gae_lambda: float = 0.95
  clip_range: float = 0.2
  log_std_init: float = -1.5
  time_limit: float = 10.0  # s, of a training episode.
  hidden: tuple[int, ...] = (64, 64)
  validation: 'validation.ValidationConfig' = validation.ValidationConfig(
      every=100, select=True
  )
  # The ladder's family; None on the other tasks (as `TrainConfig`).
  terrain: Optional[str] = None
  difficulty: float = 0.5

  def __post_init__(self):
    for name, low in (
        ('seed', 0),
        ('iterations', 1),
        ('num_envs', 1),
        ('n_steps', 2),
        ('batch_size', 2),
        ('n_epochs', 1),
    ):
      object.__setattr__(
          self, name, arguments.checked_integer(getattr(self, name), name, low)
      )
    for name in (
        'learning_rate',
        'gamma',
        'gae_lambda',
        'clip_range',
        'time_limit',
    ):
      object.__setattr__(
          self,
          name,
          arguments.checked_real(
              getattr(self, name), name, 'positive', lambda value: value > 0
          ),
      )
    object.__setattr__(
        self,
        'log_std_init',
        arguments.checked_real(
            self.log_std_init, 'log_std_init', 'finite', lambda value: True
        ),
    )
    if (suite.DOMAIN, self.task) not in suite.ALL_TASKS:
      raise ValueError(f'Unknown task {self.task!r}.')
    if self.action_space not in suite.ACTION_SPACES:
      raise ValueError(
          f'Unknown action_space {self.action_space!r}; valid: '
          f'{list(suite.ACTION_SPACES)}.'
      )
    cpg.gait(self.gait)
    if (self.terrain is None) != (self.task != 'terrain_walk'):
      raise ValueError(
          'A terrain family goes with the terrain_walk task, and '
          'only with it.'
      )
    if (self.num_envs * self.n_steps) % self.batch_size:
      raise ValueError('batch_size must divide num_envs x n_steps.')

  @property
  def steps_per_iteration(self) -> int:
    return self.num_envs * self.n_steps

  @property
  def normalized_actions(self) -> bool:
    return self.action_space == 'joints'

  @property
  def task_kwargs(self) -> dict:
    """The task's keyword arguments beyond action space and gait."""
    if self.terrain is None:
      return {}
    return {'terrain': self.terrain, 'difficulty': self.difficulty}

  def to_json(self) -> dict:
    return dataclasses.asdict(self)
