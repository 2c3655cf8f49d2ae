"""Step rates of the suite's environments against MuJoCo's own limit,
measured (training's and evaluation's: `training_speed`)."""

import multiprocessing
import os
import statistics
import tempfile
import time
from typing import Sequence

from dm_control import composer
import mujoco
import numpy as np

from agents.measuring import episodes
from agents.recording import recorder
from agents.recording import rerun_log
from hexapod_suite import batched as batched_engine
from hexapod_suite import rhythm_cache
from hexapod_suite import suite
from hexapod_suite import tasks
from hexapod_suite import walker as walker_module

_SETTLE_S = 0.3  # s between timed episodes.
# Measuring processes start afresh, as a new worker does: nothing inherited.
_SPAWN = multiprocessing.get_context('spawn')
_ANSWER_TIMEOUT_S = 600  # A child that died would leave a parent waiting.


def raw_control_rate(physics, substeps: int, steps: int) -> float:
  """Control steps/s of raw `mujoco.mj_step` on `physics`'s model from its
  positions and controls (`substeps` physics steps a control step), over
  `steps` control steps measured now: what MuJoCo alone reaches."""
  model = physics.model.ptr
  data = mujoco.MjData(model)
  data.qpos[:] = physics.data.qpos
  data.ctrl[:] = physics.data.ctrl
  start = time.perf_counter()
  mujoco.mj_step(model, data, steps * substeps)
  return steps / (time.perf_counter() - start)


class RawPhysics:
  """The limit: raw `mujoco.mj_step` of a task's compiled model (its start
  terrain, the robot holding its stance), as control steps/s."""

  def __init__(self, task: str, seed: int = 0):
    self._env = suite.load(
        suite.DOMAIN,
        task,
        task_kwargs={'random': seed, 'action_space': 'joints'},
    )
    self._env.reset()
    self.substeps = self._env.task.physics_steps_per_control_step

  def control_rate(self, steps: int) -> float:
    """Measured now, over `steps` control steps from the start state."""
    return raw_control_rate(self._env.physics, self.substeps, steps)


def _spawn(target, *args):
  """Starts `target(*args, answers)` in a fresh process; returns the
  process and `answers`, the queue it answers this one on.

  Daemonic: an error in this process before it joins the child ends both.
  """
  answers = _SPAWN.Queue()
  process = _SPAWN.Process(target=target, args=(*args, answers), daemon=True)
  process.start()
  return process, answers


def _raw_rates_at_once(task: str, seed: int, barrier, requests, rates) -> None:
  """One process of `RawOnCores`: builds once, then for each request of
  `steps` waits for the others and measures; None ends it."""
  raw = RawPhysics(task, seed)
  while (steps := requests.get()) is not None:
    raw.control_rate(steps // 10 + 1)
    barrier.wait()
    rates.put(raw.control_rate(steps))


class RawOnCores:
  """Raw `mj_step` control steps/s of `cores` processes stepping at once,
  summed: what MuJoCo itself reaches on that many cores of this machine.

  Cores of a virtual machine can share a physical core or its cache and
  power budget, so this can fall short of `cores` times the one-core limit;
  a trainer on every core can only come near this. The processes start once
  and measure whenever asked (`rate`), so that sampling the machine often
  costs no process starts.
  """

  def __init__(self, task: str, cores: int, seed: int = 0):
    # Held here: the children open its semaphores after start() returns.
    self._barrier = _SPAWN.Barrier(cores)
    self._requests = [_SPAWN.Queue() for _ in range(cores)]
    self._processes, self._rates = zip(
        *(
            _spawn(_raw_rates_at_once, task, seed, self._barrier, requests)
            for requests in self._requests
        )
    )

  def rate(self, steps: int) -> float:
    for requests in self._requests:
      requests.put(steps)
    return sum(rates.get(timeout=_ANSWER_TIMEOUT_S) for rates in self._rates)

  def close(self) -> None:
    for requests in self._requests:
      requests.put(None)
    for process in self._processes:
      process.join()


def _control_rate(env, action, steps: int) -> float:
  env.reset()
  start = time.perf_counter()
  for _ in range(steps):
    if env.step(action).last():
      env.reset()
  return steps / (time.perf_counter() - start)


def _batched_rate(engine, seeds: Sequence[int], action_size: int) -> float:
  """Control steps/s of `engine` walking every seed's episode to its end."""
  engine.reset(seeds)
  zero = np.zeros((len(seeds), action_size))
  start = time.perf_counter()
  while len(engine.running):
    engine.step(zero[: len(engine.running)])
  return int(engine.steps.sum()) / (time.perf_counter() - start)


def make_vector_env(task: str, num_envs: int, num_threads: int):
  """The suite's Gymnasium vector environment of `task`, or None without
  Gymnasium (the optional [gym] extra)."""
  try:
    import gymnasium  # noqa: PLC0415

    from hexapod_suite import gym_envs  # noqa: PLC0415
  except ImportError:
    return None
  name = next(name for name, t in gym_envs.ENVIRONMENTS.items() if t == task)
  return gymnasium.make_vec(
      f'hexapod_suite.gym_envs:{name}',
      num_envs=num_envs,
      vectorization_mode='vector_entry_point',
      num_threads=num_threads,
  )


def vector_rate(envs, steps: int, seed: int = 0) -> float:
  """Env steps/s of a vector environment walking the pure CPG gait (zero
  actions) for `steps` vector steps, autoresets included."""
  envs.reset(seed=seed)
  zero = np.zeros(envs.action_space.shape, np.float32)
  envs.step(zero)  # Compiles nothing new in the timed steps.
  start = time.perf_counter()
  for _ in range(steps):
    envs.step(zero)
  return envs.num_envs * steps / (time.perf_counter() - start)


def measure_task(
    task: str, steps: int, repeats: int, seed: int = 0, batch: int = 16
) -> dict:
  """Median raw physics and control step rates of one task (steps/s).

  The joint-space environment holds the standing pose; the CPG environment
  walks the pure tripod gait (zero action), and so does the batched engine,
  `batch` episodes at once on one thread: the same task and gait, as a
  trainer or an evaluation steps them.
  """
  raw = RawPhysics(task, seed)
  joints = suite.load(
      suite.DOMAIN, task, task_kwargs={'random': seed, 'action_space': 'joints'}
  )
  walking = suite.load(suite.DOMAIN, task, task_kwargs={'random': seed})
  substeps = raw.substeps
  stand = joints.task.walker.standing_joint_angles
  zero = np.zeros(walking.action_spec().shape)
  engine = batched_engine.BatchedWalk(
      task, {'time_limit': steps * tasks.CONTROL_TIMESTEP}, nthread=1
  )
  vector = make_vector_env(task, batch, num_threads=1)
  limit_rates, joint_rates, cpg_rates, batched_rates = [], [], [], []
  vector_rates = []
  for repeat in range(repeats):
    limit_rates.append(raw.control_rate(steps))
    joint_rates.append(_control_rate(joints, stand, steps))
    cpg_rates.append(_control_rate(walking, zero, steps))
    batched_rates.append(
        _batched_rate(
            engine,
            range(seed + repeat * batch, seed + (repeat + 1) * batch),
            zero.size,
        )
    )
    if vector is not None:
      vector_rates.append(
          vector_rate(vector, steps // 4 + 1, seed + repeat * batch)
      )
  engine.close()
  if vector is not None:
    vector.close()
  limit = statistics.median(limit_rates)
  joint_rate = statistics.median(joint_rates)
  cpg_rate = statistics.median(cpg_rates)
  batched_rate = statistics.median(batched_rates)
  vector_figures = {}
  if vector_rates:
    vector_figures = {
        'vector_env_steps_per_second': statistics.median(vector_rates),
        'vector_env_fraction_of_limit': statistics.median(vector_rates) / limit,
    }
  return {
      'task': task,
      'substeps_per_control_step': substeps,
      'raw_physics_steps_per_second': limit * substeps,
      'raw_limit_control_steps_per_second': limit,
      'raw_limit_samples': limit_rates,
      'joints_env_control_steps_per_second': joint_rate,
      'cpg_env_control_steps_per_second': cpg_rate,
      'joints_env_overhead_vs_raw_physics': limit / joint_rate,
      'cpg_env_overhead_vs_raw_physics': limit / cpg_rate,
      'batched_episodes': batch,
      'batched_cpg_control_steps_per_second': batched_rate,
      'batched_cpg_overhead_vs_raw_physics': limit / batched_rate,
      **vector_figures,
  }


def quadruped_overhead(steps: int, repeats: int) -> dict:
  """dm_control's `suite.load('quadruped', 'walk')` against its own raw
  `mj_step`: the anchor a dm_control user knows (medians, alternated)."""
  from dm_control import suite as dm_suite  # noqa: PLC0415

  env = dm_suite.load('quadruped', 'walk', task_kwargs={'random': 0})
  env.reset()
  physics = env.physics
  substeps = round(env.control_timestep() / physics.timestep())
  action = np.zeros(env.action_spec().shape)
  raw_rates, env_rates = [], []
  for _ in range(repeats):
    raw_rates.append(raw_control_rate(physics, substeps, steps))
    env_rates.append(_control_rate(env, action, steps))
  raw, rate = statistics.median(raw_rates), statistics.median(env_rates)
  return {
      'env': "dm_control suite.load('quadruped', 'walk')",
      'raw_control_steps_per_second': raw,
      'env_control_steps_per_second': rate,
      'overhead_vs_raw_physics': raw / rate,
  }


def _first_episode(task: str, cache_directory: str, rates) -> None:
  """One process of `first_episode_overhead`."""
  os.environ[rhythm_cache.CACHE_VARIABLE] = cache_directory
  env = suite.load(suite.DOMAIN, task, task_kwargs={'random': 0})
  env.reset()
  zero = np.zeros(env.action_spec().shape)
  start = time.perf_counter()
  steps = 0
  while not env.step(zero).last():
    steps += 1
  rate = (steps + 1) / (time.perf_counter() - start)
  rates.put((rate, RawPhysics(task).control_rate(steps + 1)))


def first_episode_overhead(task: str, cache_directory: str) -> dict:
  """The CPG environment's first episode (the paper's 5000 steps, pure
  tripod) in a fresh process, over raw `mj_step` measured right after it
  in that process; with the rhythm cache in `cache_directory` (empty: the
  first process on a machine)."""
  process, rates = _spawn(_first_episode, task, cache_directory)
  rate, raw = rates.get(timeout=_ANSWER_TIMEOUT_S)
  process.join()
  return {
      'env_control_steps_per_second': rate,
      'raw_control_steps_per_second': raw,
      'overhead_vs_raw_physics': raw / rate,
  }


def vector_rate_on_cores(
    task: str, num_envs: int, num_threads: int, steps: int
) -> float:
  """Env steps/s of the vector environment on `num_threads` MuJoCo threads
  (nan without Gymnasium)."""
  envs = make_vector_env(task, num_envs, num_threads)
  if envs is None:
    return float('nan')
  rate = vector_rate(envs, steps)
  envs.close()
  return rate


class _ControlsOnly(tasks.Walk):
  """The task without its action checks: the targets go straight to MjData."""

  def before_step(self, physics, action, random_state):
    del random_state  # Unused.
    physics.data.ctrl[self.walker.layout(physics).actuators] = action


class _Passive(_ControlsOnly):
  """Nor any reward or termination: what Composer's step costs by itself."""

  def after_step(self, physics, random_state):
    del physics, random_state  # Unused.


def _stage_environment(task_class, arena_class, observables: bool, seed: int):
  walk = task_class(walker_module.Hexapod(), arena_class())
  for observable in walk.walker.observables.paper_observation:
    observable.enabled = observables
  return composer.Environment(walk, random_state=seed, **suite.COMPOSER_OPTIONS)


def composer_step_costs(
    task: str, steps: int, repeats: int, seed: int = 0
) -> list[dict]:
  """Where a Composer control step goes: its cost (us) as the parts are
  added one by one, from raw `mj_step` to the CPG environment.

  Each stage holds the standing pose (the CPG one walks the pure gait); the
  stages alternate, and the fastest of `repeats` is kept: the differences
  between stages are the point, and noise only ever adds time.
  """
  raw = RawPhysics(task, seed)
  joints = suite.load(
      suite.DOMAIN, task, task_kwargs={'random': seed, 'action_space': 'joints'}
  )
  walking = suite.load(suite.DOMAIN, task, task_kwargs={'random': seed})
  arena_class = type(joints.task.arena)
  stand = joints.task.walker.standing_joint_angles
  zero = np.zeros(walking.action_spec().shape)
  stages = [
      (
          'composer.Environment.step, a task that does nothing',
          _stage_environment(_Passive, arena_class, False, seed),
          stand,
      ),
      (
          '+ the six observables of o_t',
          _stage_environment(_Passive, arena_class, True, seed),
          stand,
      ),
      (
          '+ reward terms and termination (Walk.after_step)',
          _stage_environment(_ControlsOnly, arena_class, True, seed),
          stand,
      ),
      ('+ action checks: the joint-space environment', joints, stand),
      ('+ CPGAction: the CPG environment', walking, zero),
  ]
  fastest = {'raw mj_step': raw.control_rate(steps)}
  for _ in range(repeats):
    fastest['raw mj_step'] = max(
        fastest['raw mj_step'], raw.control_rate(steps)
    )
    for name, env, action in stages:
      fastest[name] = max(
          fastest.get(name, 0.0), _control_rate(env, action, steps)
      )
  for _, env, _ in stages:
    env.close()
  rows, previous = [], None
  for name, rate in fastest.items():
    microseconds = 1e6 / rate
    rows.append(
        {
            'task': task,
            'stage': name,
            'microseconds_per_control_step': microseconds,
            'added_microseconds': (
                microseconds - previous if previous is not None else 0.0
            ),
            'overhead_vs_raw_physics': fastest['raw mj_step'] / rate,
        }
    )
    previous = microseconds
  return rows


def recording_overhead(
    controller: str, task: str, steps: int, repeats: int, seed: int = 0
) -> dict:
  """Wall time of a recorded episode (to a finished .rrd) over the same
  episode unrecorded, both from building the environment on.

  The two alternate, each after a pause that lets Rerun's writer threads
  finish, and the fastest of each is compared: on a shared machine single
  runs vary by tens of percent, and the minimum is what the work costs.
  """
  policy = episodes.controller(controller, task, 'tripod')
  plain, recorded = [], []
  with tempfile.TemporaryDirectory() as directory:
    for _ in range(repeats):
      time.sleep(_SETTLE_S)
      start = time.perf_counter()
      episodes.record_episode(policy, seed, steps)
      plain.append(time.perf_counter() - start)
      time.sleep(_SETTLE_S)
      start = time.perf_counter()
      with rerun_log.RunLog(
          'benchmark', f'{directory}/episode.rrd', timeline='step'
      ) as log:
        recorder.record(policy, seed, steps, log)
      recorded.append(time.perf_counter() - start)
  return {
      'controller': controller,
      'task': task,
      'steps': steps,
      'unrecorded_episode_s': min(plain),
      'recorded_episode_s': min(recorded),
      'unrecorded_median_s': statistics.median(plain),
      'recorded_median_s': statistics.median(recorded),
      'recording_overhead': min(recorded) / min(plain),
  }
