"""Many episodes at once: the suite's task on one `mujoco.batch.Batch`.

`BatchedWalk` steps n simulations of a task together: MuJoCo advances them
with the GIL released, and numpy computes the observation, the CPG and
inverse kinematics, the reward terms and the termination of all of them at
once with the very functions the Composer task uses (`observations`, `cpg`,
`wrappers.joint_targets`, `rewards`, `terrain.heightfield_height`).
Each episode starts from the Composer environment's own reset (terrain and
placement from its seed), copied into the batch, so both engines start from
the same state and, given the same actions, follow the same trajectory.

`BatchedBackend` runs an ARS iteration's rollouts (`rollouts.RolloutSpec`)
and an evaluation's episodes on such engines, one per worker process; any
other job goes to local worker processes.
"""

import copy
import dataclasses
import os
import time
from typing import Any, Callable, Optional, Sequence

import mujoco
from mujoco import batch as mujoco_batch
import numpy as np

from agents import episodes
from agents import normalizer
from agents import policies
from agents import rollouts
from hexapod_suite import cpg
from hexapod_suite import observations
from hexapod_suite import rewards
from hexapod_suite import suite
from hexapod_suite import tasks
from hexapod_suite import terrain
from hexapod_suite import wrappers

# Evaluation episodes walked together: each has its own copy of the model
# (3.3 MB of heightfield on the rugged default).
EPISODES_PER_BATCH = 32
# Engines a worker keeps (each holds a model copy per simulation: ~105 MB on
# the 641 x 641 terrains); a sweep over terrain families meets more.
_ENGINES_KEPT = 4
_NONE = int(rewards.Termination.NONE)
_TIME_LIMIT = int(rewards.Termination.TIME_LIMIT)


class BatchedWalk:
  """n episodes of one task, action space and gait, stepped together.

  `reset(seeds)` starts one episode per terrain seed; `step(actions)`
  advances the episodes that are still running (`running`); an episode ends
  as the Composer task would end it (`termination`).
  """

  def __init__(self, task: str, action_space: str, gait: str,
               episode_length: int, nthread: int = 0,
               phase_observation: bool = False,
               task_kwargs: tuple[tuple[str, Any], ...] = ()):
    self._env = suite.load(suite.DOMAIN, task, task_kwargs={
        **dict(task_kwargs), 'action_space': action_space, 'gait': gait,
        'phase_observation': phase_observation,
        'time_limit': episode_length * tasks.CONTROL_TIMESTEP})
    self._cpg = action_space == 'cpg'
    self._nthread = nthread
    self._env.reset()  # Composer builds its final Physics on the first one.
    physics, walk = self._env.physics, self._env.task
    walker = walk.walker
    self._task, self._walker = walk, walker
    self._model = physics.model.ptr
    self._substeps = walk.physics_steps_per_control_step
    self._step_limit = walk.step_limit
    self._limits, self._reward_config = walk.limits, walk.reward_config
    self._layout = walker.layout(physics)
    self._standing_feet = walker.standing_feet  # A copy per call otherwise.
    self._servo = tuple(np.array(p) for p in walker.servo_parameters(physics))
    self.mass = float(physics.bind(walker.root_body).subtreemass)
    spec = walker.action_spec
    self._joint_limits = (spec.minimum, spec.maximum)
    arena = walk.arena
    self._heightfield = isinstance(arena, terrain.Heightfield)
    if self._heightfield:
      hfield = physics.bind(arena.mjcf_model.find('hfield', 'terrain'))
      self._hfield = slice(hfield.adr, hfield.adr + hfield.nrow * hfield.ncol)
    self._half_size = arena.half_extents if self._heightfield else 1.0
    if self._cpg:
      wrapper = self._env
      self._gait, self._hopf = wrapper.gait, wrapper.hopf
      self._mapping = wrapper.mapping
      self._phase_observation = wrapper.phase_observation
      self._rhythm = cpg.rhythm(self._gait, self._hopf,
                                self.control_timestep).states(
                                    self._step_limit)
    self._batch = None
    # Wall time spent since construction: resetting, stepping, and of the
    # stepping in MuJoCo (what `agents.speed` reports of a lane).
    self.seconds = {'reset': 0.0, 'step': 0.0, 'physics': 0.0}

  @property
  def n(self) -> int:
    """How many episodes the last `reset` started."""
    return 0 if self._batch is None else self._batch.nsim

  @property
  def control_timestep(self) -> float:
    return self._env.control_timestep()

  def _make_batch(self, n: int) -> None:
    if self._batch is None or self._batch.nsim != n:
      self._batch = mujoco_batch.Batch(self._model, n, nthread=self._nthread,
                                       persistent=True)
      # The heightfield is asset data, shared unless each simulation has a
      # model of its own.
      self._models = ([copy.copy(self._model) for _ in range(n)]
                      if self._heightfield else None)
      # Flat ground is a heightfield of zeros as far as heights go.
      self._heights = np.zeros((n,) + (self._task.arena.heights.shape
                                       if self._heightfield else (2, 2)))
      self._state = {name: self._batch.bind(name) for name in (
          'qpos', 'qvel', 'act', 'ctrl', 'qacc_warmstart', 'time')}

  def reset(self, seeds: Sequence[int],
            difficulties: Optional[Sequence[Optional[float]]] = None
            ) -> dict[str, np.ndarray]:
    """Starts one episode per seed; returns the first observations (n, ...).

    `difficulties` sets each episode's terrain difficulty (None: the
    task's own). A seed and difficulty fix the whole reset, so a pair met
    again (the two signs of an ARS direction share a terrain) is copied from
    its first episode rather than reset again.
    """
    began = time.perf_counter()
    self._make_batch(len(seeds))
    walk = self._task
    first = []
    self._start = np.zeros((self.n, 2))
    first_of = {}
    if difficulties is None:
      difficulties = [None] * len(seeds)
    for i, (seed, difficulty) in enumerate(zip(seeds, difficulties)):
      if (seed, difficulty) in first_of:
        source = first_of[seed, difficulty]
        first.append(first[source])
        for rows in self._state.values():
          rows[i] = rows[source]
        if self._heightfield:
          self._models[i].hfield_data[self._hfield] = (
              self._models[source].hfield_data[self._hfield])
          self._heights[i] = self._heights[source]
        self._start[i] = self._start[source]
        continue
      first_of[seed, difficulty] = i
      walk.arena.difficulty = difficulty
      self._env.random_state.seed(seed)
      first.append(self._env.reset().observation)
      physics = self._env.physics
      for name, rows in self._state.items():
        rows[i] = getattr(physics.data, name)
      if self._heightfield:
        self._models[i].hfield_data[self._hfield] = (
            physics.model.hfield_data[self._hfield])
        self._heights[i] = walk.arena.heights
      self._start[i] = walk.start_position
    # No ground of the batch is higher.
    self._top = float(self._heights.max(axis=(1, 2)).max())
    if self._heightfield:
      self._batch.set_models(self._models)  # Again after every edit.
    self._batch.forward()
    self.termination = np.full(self.n, _NONE)
    self.steps = np.zeros(self.n, int)
    self._taken = 0  # Steps since the reset, of every running episode.
    self.diverged = np.zeros(self.n, bool)
    self._running = np.arange(self.n)
    observation = {key: np.stack([o[key] for o in first]) for key in first[0]}
    self.seconds['reset'] += time.perf_counter() - began
    return observation

  @property
  def running(self) -> np.ndarray:
    """Indices of the episodes that have not ended.

    An episode whose simulation MuJoCo refused to advance (`diverged`) has
    ended too, as a failure, as `rollouts.run_rollout` ends it.
    """
    return self._running

  @property
  def failed(self) -> np.ndarray:
    """(n,) whether each episode ended by a failure (or diverged)."""
    return self.diverged | np.array([rewards.Termination(int(c)).is_failure
                                     for c in self.termination])

  @property
  def forward_distances(self) -> np.ndarray:
    """(n,) torso displacement along +y since each episode's start, m."""
    return self.torso_positions[:, 1] - self._start[:, 1]

  @property
  def torso_positions(self) -> np.ndarray:
    """(n, 3) torso positions in the world, m."""
    return self._batch.bind('xpos')[:, self._layout.torso]

  def joint_targets(self, actions: np.ndarray) -> np.ndarray:
    """The 18 joint targets of the running episodes for their actions."""
    if not self._cpg:
      return np.asarray(actions, float)
    # Every running episode has taken the same number of steps: one row of
    # the rhythm serves them all.
    x, y = cpg.outputs(self._rhythm[0][self._taken],
                       self._rhythm[1][self._taken], self._hopf)
    return wrappers.joint_targets(actions, x, y, self._standing_feet,
                                  self._walker.leg_geometry, self._mapping)

  def step(self, actions: np.ndarray) -> dict[str, Any]:
    """Advances the running episodes by one control step.

    Args:
      actions: (len(running), action size), one row per running episode in
        order.

    Returns:
      For the episodes that were running (`ids`): their observations,
      rewards, reward terms and termination codes after the step.
    """
    began = time.perf_counter()
    ids = self.running
    # While every episode runs (most steps), whole rows: views, not copies.
    rows = _rows(ids, self.n)
    low, high = self._joint_limits
    targets = np.minimum(np.maximum(self.joint_targets(actions), low),
                         high)
    layout = self._layout
    self._state['ctrl'][_cells(rows, layout.actuators)] = targets
    physics_began = time.perf_counter()
    try:
      self._batch.step(None if isinstance(rows, slice) else ids,
                       nstep=self._substeps,
                       stage=mujoco.mjtStage.mjSTAGE_VEL)
    except mujoco_batch.SimulationError as error:
      self.diverged[np.asarray(error.ids)] = True
    self.seconds['physics'] += time.perf_counter() - physics_began
    # A copy: the batch rewrites its outputs at its next call.
    sensors = np.array(self._batch.bind('sensordata')[rows])
    read = {name: sensors[:, getattr(layout, name)] for name in (
        'quaternion', 'gyro', 'velocimeter', 'world_velocity', 'foot_touch',
        'joint_velocities', 'self_contact')}
    read['torques'] = observations.servo_torques(
        targets, self._state['qpos'][_cells(rows, layout.servo_angles)],
        read['joint_velocities'], *self._servo)
    attitude = observations.attitude_from_quaternion(read['quaternion'])
    positions = self.torso_positions
    position = positions[rows]
    start = self._start[rows]
    # Every simulation's ground, then the running ones' (indexing the
    # terrains first would copy them).
    limits = self._limits
    height_above_ground = rewards.height_above_ground(
        limits, position[:, 2], self._top,
        lambda: terrain.heightfield_height(self._heights, self._half_size,
                                           positions[:, :2])[rows])
    terms = rewards.reward_terms(
        self._reward_config, attitude=attitude,
        angular_velocity=read['gyro'],
        forward_velocity=read['world_velocity'][:, 1],
        forward_distance=position[:, 1] - start[:, 1],
        joint_torques=read['torques'],
        joint_velocities=read['joint_velocities'])
    code = rewards.termination(
        limits, attitude=attitude,
        height_above_ground=height_above_ground,
        travelled_distance=rewards.travelled_distance(position[:, :2], start),
        self_collision=rewards.self_collision(read['self_contact'][:, 0]))
    self._taken += 1
    self.steps[rows] = self._taken
    if self._taken >= self._step_limit:
      code = np.where(code == _NONE, _TIME_LIMIT, code)
    self.termination[rows] = code
    self._running = ids[(code == _NONE) & ~self.diverged[rows]]
    observation = {
        'walker/angular_velocity': read['gyro'],
        'walker/attitude': attitude,
        'walker/foot_contacts': observations.foot_contacts(read['foot_touch']),
        'walker/joint_torques': read['torques'],
        'walker/joint_velocities': read['joint_velocities'],
        'walker/linear_velocity': read['velocimeter'],
    }
    if self._cpg and self._phase_observation:
      phases = cpg.phase_observation(self._rhythm[0][self._taken],
                                     self._rhythm[1][self._taken])
      observation[wrappers.PHASE_OBSERVATION] = np.tile(phases, (len(ids), 1))
    result = {'ids': ids, 'observation': observation,
              'reward': rewards.total_reward(self._reward_config, terms),
              'terms': terms, 'termination': code}
    self.seconds['step'] += time.perf_counter() - began
    return result

  def close(self) -> None:
    self._env.close()
    self._batch = None


def _rows(ids: np.ndarray, n: int) -> np.ndarray | slice:
  """`ids` of n episodes as an index: all of them as a slice, so that
  reading their rows is a view and writing them needs no gather."""
  return slice(None) if len(ids) == n else ids


def _cells(rows: np.ndarray | slice, columns: slice | np.ndarray):
  """The index of `columns` (a `walker.DataLayout` entry) in each of `rows`."""
  if isinstance(columns, slice) or isinstance(rows, slice):
    return rows, columns
  return rows[:, None], columns


class _Stats:
  """`normalizer.RunningStats` of many rollouts at once, pushed with the same
  `welford_push`, so the merged statistics are the same."""

  def __init__(self, n: int, size: int):
    self.count = np.zeros(n)
    self.mean = np.zeros((n, size))
    self.m2 = np.zeros((n, size))

  def push(self, ids: np.ndarray | slice, x: np.ndarray) -> None:
    count, self.mean[ids], self.m2[ids] = normalizer.welford_push(
        self.count[ids, None], self.mean[ids], self.m2[ids], x)
    self.count[ids] = count[:, 0]

  def of(self, i: int) -> normalizer.RunningStats:
    return normalizer.RunningStats(float(self.count[i]), self.mean[i].copy(),
                                   self.m2[i].copy())


def _walk(engine: BatchedWalk, policy: policies.LinearPolicy,
          weights: Sequence[np.ndarray], observation: dict[str, np.ndarray],
          max_steps: float = np.inf,
          before_step: Optional[Callable] = None,
          after_step: Optional[Callable] = None):
  """Drives `engine`'s episodes with `policy` (weights per episode), from
  their first `observation`, until each ends or has taken `max_steps`.

  The arithmetic of `run_rollout` and `record_episode`: `policy.act` and
  the action filter, batched, give each episode the numbers it would get
  alone. `before_step(ids, observations)` and `after_step(ids, result)` see
  the running episodes. Returns the return and the summed reward terms of
  each episode.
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
    rows = _rows(ids, n)
    if before_step is not None:
      before_step(ids, flat[rows])
    result = engine.step(smooth(policy.act(flat[rows], weights[rows]), rows))
    total[rows] += result['reward']
    for row, name in enumerate(rewards.TERM_NAMES):
      terms[row, rows] += result['terms'][name]
    flat[rows] = policy.flatten(result['observation'], batch_dims=1)
    if after_step is not None:
      after_step(ids, result)
    ids = walking()
  return total, dict(zip(rewards.TERM_NAMES, terms))


def run_rollouts(engine: BatchedWalk,
                 specs: Sequence[rollouts.RolloutSpec]
                 ) -> list[rollouts.RolloutResult]:
  """What `rollouts.run_rollout` returns for each spec, all run at once."""
  policy = specs[0].policy
  collect = np.array([spec.collect_stats for spec in specs])
  collect_all = bool(collect.all())  # The usual case: whole rows.
  stats = _Stats(len(specs), policy.observation_size)

  def push(ids, observations):
    if collect_all:
      stats.push(_rows(ids, len(specs)), observations)
    else:
      stats.push(ids[collect[ids]], observations[collect[ids]])

  total, terms = _walk(
      engine, policy, [rollouts.perturbed_weights(spec) for spec in specs],
      engine.reset([spec.terrain_seed for spec in specs],
                   [spec.difficulty for spec in specs]), before_step=push)
  forward = engine.forward_distances
  failed = engine.failed
  return [rollouts.RolloutResult(
      total_reward=float(total[i]), steps=int(engine.steps[i]),
      failed=bool(failed[i]),
      reward_terms={name: float(terms[name][i])
                    for name in rewards.TERM_NAMES},
      forward_distance=float(forward[i]),
      stats=stats.of(i) if collect[i] else None) for i in range(len(specs))]


def record_episodes(engine: BatchedWalk, policy: policies.LinearPolicy,
                    seeds: Sequence[int], steps: int,
                    difficulties: Optional[Sequence[Optional[float]]] = None
                    ) -> list[episodes.Trajectory]:
  """What `episodes.record_episode` returns for each seed (and terrain
  difficulty), all run at once.

  `engine` must run `policy`'s task, action space and gait with an episode
  length of `episodes.episode_length(steps)`.
  """
  start = time.perf_counter()
  n = len(seeds)
  observation = engine.reset(seeds, difficulties)
  # Running episodes are all at the same step: rows are steps, columns
  # episodes.
  positions = np.empty((steps + 1, n, 3))
  positions[0] = engine.torso_positions
  attitudes = np.empty((steps, n, 3))
  contacts = np.empty((steps, n, observation['walker/foot_contacts'].shape[1]))
  power = np.empty((steps, n))

  def record(ids, result):
    step = engine.steps[ids[0]]
    seen = result['observation']
    positions[step, ids] = engine.torso_positions[ids]
    attitudes[step - 1, ids] = seen['walker/attitude']
    contacts[step - 1, ids] = seen['walker/foot_contacts']
    power[step - 1, ids] = -result['terms']['energy']

  total, terms = _walk(engine, policy, [policy.weights] * n, observation,
                       max_steps=steps, after_step=record)
  elapsed = time.perf_counter() - start
  failed = engine.failed
  all_steps = max(int(engine.steps.sum()), 1)
  trajectories = []
  for i in range(n):
    taken = int(engine.steps[i])
    trajectories.append(episodes.Trajectory(
        positions=positions[:taken + 1, i].copy(),
        attitudes=attitudes[:taken, i].copy(),
        contacts=contacts[:taken, i].copy(), power=power[:taken, i].copy(),
        reward_terms={name: float(terms[name][i])
                      for name in rewards.TERM_NAMES},
        total_reward=float(total[i]),
        termination=(rewards.Termination(int(engine.termination[i])).name
                     .lower() if engine.termination[i] != _NONE
                     else 'step budget'),
        failed=bool(failed[i]), control_timestep=engine.control_timestep,
        mass=engine.mass, elapsed=elapsed * taken / all_steps))
  return trajectories


@dataclasses.dataclass(frozen=True)
class LaneJob:
  """A share of an iteration's rollouts (`rollouts.RolloutSpec`s) or of an
  evaluation's episodes of one controller (`episodes.EpisodeJob`s), walked
  together by one `BatchedWalk` of `engine`'s (task, action space, gait,
  episode length, phase observation, task keyword arguments)."""
  engine: tuple[str, str, str, int, bool, tuple]
  items: tuple

  def describe(self) -> str:
    return (f'{len(self.items)} episodes walked together, the first '
            f'{self.items[0].describe()}')


def run_lane(job: LaneJob) -> list:
  """The results of a lane's items, in this process (whose engines stay
  between calls, as a local worker's environments do)."""
  task, action_space, gait, length, phases, task_kwargs = job.engine
  engine = rollouts.cached(
      ('batched', job.engine),
      lambda: BatchedWalk(task, action_space, gait, length, nthread=1,
                          phase_observation=phases, task_kwargs=task_kwargs),
      keep=_ENGINES_KEPT)
  first = job.items[0]
  if isinstance(first, rollouts.RolloutSpec):
    return run_rollouts(engine, job.items)
  trajectories = record_episodes(engine, first.policy,
                                 [item.seed for item in job.items],
                                 first.steps,
                                 [item.difficulty for item in job.items])
  return [episodes.measure(item, trajectory)
          for item, trajectory in zip(job.items, trajectories)]


def _engine_key(policy: policies.LinearPolicy, episode_length: int) -> tuple:
  return (policy.task, policy.action_space, policy.gait, episode_length,
          wrappers.PHASE_OBSERVATION in policy.observation_keys,
          policy.task_kwargs)


class BatchedBackend:
  """ARS rollouts and evaluation episodes on `BatchedWalk`s, one lane per
  core.

  The jobs are grouped by engine (an iteration's rollouts; an evaluation's
  episodes of one controller) and each group split into lanes
  (`LaneJob`), at least one per worker and at most `EPISODES_PER_BATCH`
  episodes each. With one worker the lanes run in this process; with more,
  in worker processes (`rollouts.LocalBackend`, which also replaces a worker
  that dies): a lane alternates its physics and its numpy on one core, and
  processes share no GIL. Any other job goes to local processes. The results
  equal `rollouts.LocalBackend`'s whatever the lanes: every simulation's
  arithmetic is the same in any batch.
  """

  def __init__(self, num_workers: int):
    self._num_workers = max(1, num_workers)
    self._workers = (rollouts.LocalBackend(self._num_workers)
                     if self._num_workers > 1 else None)
    self._other = None  # Local processes for jobs that are not episodes.
    self.restarts = 0

  def run(self, specs: Sequence[Any], function: Optional[Callable] = None,
          progress: Optional[Callable[[int, int], None]] = None) -> list:
    if function is episodes.run_episode:
      keys = [(_engine_key(job.policy, episodes.episode_length(job.steps)),
               job.controller, job.steps) for job in specs]
    elif function in (None, rollouts.run_rollout):
      keys = [(_engine_key(spec.policy, spec.episode_length),)
              for spec in specs]
    else:
      if self._other is None:
        self._other = rollouts.LocalBackend(self._num_workers)
      return self._other.run(specs, function, progress)
    groups = {}
    for index, key in enumerate(keys):
      groups.setdefault(key, []).append(index)
    lanes, members = [], []
    for key, indices in groups.items():
      count = self._num_workers * int(np.ceil(
          len(indices) / (self._num_workers * EPISODES_PER_BATCH)))
      for lane in np.array_split(np.array(indices), min(count, len(indices))):
        lanes.append(LaneJob(key[0], tuple(specs[i] for i in lane)))
        members.append(lane)

    def lane_progress(done, total):
      if progress is not None:
        progress(sum(len(m) for m in members[:done]), len(specs))

    if self._workers is None:
      parts = []
      for lane in lanes:
        parts.append(run_lane(lane))
        lane_progress(len(parts), len(lanes))
    else:
      parts = self._workers.run(lanes, run_lane, lane_progress)
      self.restarts = self._workers.restarts
    results = [None] * len(specs)
    for lane, part in zip(members, parts):
      for index, result in zip(lane, part):
        results[index] = result
    return results

  def worker_pids(self) -> list[int]:
    """The worker processes, or this one when it runs the lanes itself."""
    if self._workers is None:
      return [os.getpid()]
    return self._workers.worker_pids()

  def close(self) -> None:
    for backend in (self._workers, self._other):
      if backend is not None:
        backend.close()
