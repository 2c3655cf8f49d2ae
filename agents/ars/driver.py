"""The one episode loop: a linear policy walking episodes on an engine.

Every episode the agents walk (an ARS rollout, an evaluation's walk, a
recording, a benchmark's) is `walk`: the policy acts on the flattened
observation, its actions are low-passed (`actions.ActionFilter`), and the
engine steps. The engine is the suite's batched one
(`hexapod_suite.batched.BatchedWalk`: many episodes) or one Composer
environment behind the same interface (`ComposerEngine`), and a row of a
batch gets the very numbers it would get alone (tests/test_batched.py).
"""

from typing import Optional, Sequence

from dm_control import composer
from dm_control.rl import control
import dm_env
import numpy as np

from agents.ars import policies
from agents.backends import worker_cache
from hexapod_suite import batched
from hexapod_suite import rewards
from hexapod_suite import tasks
from hexapod_suite import wrappers

_NONE = int(rewards.Termination.NONE)
# Engines a worker keeps (each holds a model copy per simulation: ~105 MB on
# the 641 x 641 terrains); a sweep over terrain families meets more.
_ENGINES_KEPT = 4


class Observer:
  """Sees the episodes that are walking, around each step (both do nothing
  unless overridden)."""

  def before_step(self, ids: np.ndarray, observations: np.ndarray) -> None:
    """`observations`: the flattened observations the policy acts on."""

  def after_step(
      self, ids: np.ndarray, actions: np.ndarray, result: batched.Step
  ) -> None:
    """`actions`: the filtered actions the engine took."""


class ComposerEngine:
  """One Composer environment with the batched engine's interface (n = 1).

  A simulation that diverges (the task's `diverged` termination, or a
  `PhysicsError` from an environment built to raise one), or a start that
  cannot be placed, ends the episode as a failure, as MuJoCo's refusal ends
  a batched one.
  """

  n = 1

  def __init__(self, env: dm_env.Environment):
    self._env = env
    self._torso = None
    self._running = np.arange(0)
    self.steps = np.zeros(1, int)
    self.diverged = np.zeros(1, bool)
    self.termination = np.full(1, _NONE)

  @property
  def env(self) -> dm_env.Environment:
    return self._env

  @property
  def control_timestep(self) -> float:
    return self._env.control_timestep()

  @property
  def mass(self) -> float:
    return float(self._torso.subtreemass)

  def reset(
      self,
      seeds: Sequence[int],
      difficulties: Optional[Sequence[Optional[float]]] = None,
  ) -> dict[str, np.ndarray]:
    """Starts the episode of terrain seed `seeds[0]` (a sequence of one)."""
    (seed,) = seeds
    (difficulty,) = difficulties or (None,)
    self._env.task.arena.difficulty = difficulty
    self._env.random_state.seed(seed)
    self.steps[0], self.diverged[0], self.termination[0] = 0, False, _NONE
    try:
      time_step = self._env.reset()
    except composer.EpisodeInitializationError:
      self.diverged[0] = True
      self._running = np.arange(0)
      return {
          key: np.zeros((1,) + spec.shape)
          for key, spec in self._env.observation_spec().items()
      }
    self._torso = self._env.physics.bind(self._env.task.walker.root_body)
    self._running = np.arange(1)
    return _one_row(time_step.observation)

  @property
  def running(self) -> np.ndarray:
    return self._running

  def set_gait(self, name: str, ids: Optional[Sequence[int]] = None) -> None:
    """As `BatchedWalk.set_gait`, for the one episode."""
    if ids is None or len(ids):
      self._env.set_gait(name)

  @property
  def failed(self) -> np.ndarray:
    return self.diverged | self._env.task.termination.is_failure

  @property
  def torso_positions(self) -> np.ndarray:
    return np.array(self._torso.xpos)[None]

  @property
  def forward_distances(self) -> np.ndarray:
    start = self._env.task.start_position
    return self.torso_positions[:, 1] - start[1]

  def step(self, actions: np.ndarray) -> batched.Step:
    """One control step (actions (1, A)); a diverged step has no rows."""
    try:
      time_step = self._env.step(actions[0])
    except control.PhysicsError:
      self.diverged[0] = True
      self._running = np.arange(0)
      return batched.Step(
          np.arange(0),
          {},
          np.zeros(0),
          dict.fromkeys(rewards.TERM_NAMES, np.zeros(0)),
          np.zeros(0, int),
      )
    task = self._env.task
    self.steps[0] += 1
    self.termination[0] = int(task.termination)
    self.diverged[0] = task.termination == rewards.Termination.DIVERGED
    if time_step.last():
      self._running = np.arange(0)
    return batched.Step(
        np.arange(1),
        _one_row(time_step.observation),
        np.array([time_step.reward]),
        {name: np.array([value]) for name, value in task.reward_terms.items()},
        self.termination.copy(),
    )


def episode_length(steps: int) -> int:
  """The task's step limit for a walk of `steps`: the suite's default
  episode, or longer; a shorter walk ends by its step budget."""
  return max(steps, tasks.EPISODE_STEPS)


def walk_environment(
    policy: policies.LinearPolicy, seed: int, steps: int
) -> dm_env.Environment:
  """`policy`'s environment on terrain `seed`, for a walk of `steps`."""
  return policy.make_environment(
      random=seed, time_limit=episode_length(steps) * tasks.CONTROL_TIMESTEP
  )


def engine_key(policy: policies.LinearPolicy, episode_length: int) -> tuple:
  """What a batched engine for `policy`'s episodes of `episode_length`
  control steps is made of: episodes of one key can walk together."""
  return (
      policy.task,
      policy.action_space,
      policy.gait,
      episode_length,
      wrappers.PHASE_OBSERVATION in policy.observation_keys,
      policy.task_kwargs,
  )


def batched_engine(
    policy: policies.LinearPolicy, episode_length: int
) -> batched.BatchedWalk:
  """This process's batched engine of `engine_key(policy, episode_length)`,
  kept between calls (as a worker's environments are)."""
  key = engine_key(policy, episode_length)
  task, action_space, gait, length, phases, task_kwargs = key
  return worker_cache.cached(
      ('batched', key),
      lambda: batched.BatchedWalk(
          task,
          {
              **dict(task_kwargs),
              'action_space': action_space,
              'gait': gait,
              'phase_observation': phases,
              'time_limit': length * tasks.CONTROL_TIMESTEP,
          },
          nthread=1,
      ),
      keep=_ENGINES_KEPT,
  )


def _one_row(observation) -> dict[str, np.ndarray]:
  return {key: np.asarray(value)[None] for key, value in observation.items()}


def walk(
    engine,
    policy: policies.LinearPolicy,
    weights: Sequence[np.ndarray],
    observation: dict[str, np.ndarray],
    max_steps: float = np.inf,
    observer: Optional[Observer] = None,
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
  """Drives `engine`'s episodes with `policy` (weights per episode), from
  their first `observation`, until each ends or has taken `max_steps`.

  Returns the return (n,) and the summed reward terms {name: (n,)} of each.
  """
  n = engine.n
  flat = policy.flatten(observation, batch_dims=1)
  weights = np.stack(weights)
  smooth = policy.action_filter(n)
  total = np.zeros(n)
  terms = np.zeros((len(rewards.TERM_NAMES), n))

  def walking():
    running = engine.running
    if max_steps == np.inf:
      return running
    return running[engine.steps[running] < max_steps]

  ids = walking()
  while len(ids):
    # While every episode walks (most steps), whole rows: views, not copies.
    rows = batched.rows_index(ids, n)
    if observer is not None:
      observer.before_step(ids, flat[rows])
    actions = smooth(policy.act(flat[rows], weights[rows]), rows)
    result = engine.step(actions)
    stepped = batched.rows_index(result.ids, n)
    total[stepped] += result.reward
    for row, name in enumerate(rewards.TERM_NAMES):
      terms[row, stepped] += result.terms[name]
    if len(result.ids):
      flat[stepped] = policy.flatten(result.observation, batch_dims=1)
    if observer is not None:
      observer.after_step(result.ids, actions, result)
    ids = walking()
  return total, dict(zip(rewards.TERM_NAMES, terms))
