"""Where a controller is measured: the paper's ground and the ladder's hard
setting, each a task, its keyword arguments and the episodes' difficulty."""

import dataclasses
from typing import Mapping, Optional


@dataclasses.dataclass(frozen=True)
class Setting:
  """Where a policy is measured: a task, its keyword arguments, and the
  terrain difficulty of each episode (None: the task's own)."""

  task: str
  task_kwargs: Mapping[str, object]
  difficulty: Optional[float]


SETTINGS = {
    'paper': Setting('rough_walk', {}, None),
    'hard': Setting('terrain_walk', {'terrain': 'mixed'}, 0.5),
}
