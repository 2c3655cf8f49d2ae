"""Many episodes of a task at once, on one `mujoco.batch.Batch`.

`BatchedWalk` steps n simulations of one of the suite's tasks together:
MuJoCo advances them with the GIL released, and the CPG mapping, inverse
kinematics and `transition.step_result` compute every episode's observation,
reward and termination at once, with the functions the Composer environment
uses. Each episode starts from the Composer environment's own reset (terrain
and placement from its seed), copied into the batch, so that both engines
start from the same state and, given the same actions, follow the same
trajectory, bit for bit (tests/test_batched.py).

It is the engine under the suite's Gymnasium vector environment
(`gym_vector.HexapodVectorEnv`) and under ARS's batched backend; its own
numpy API is for everyone else:

    engine = batched.BatchedWalk('rough_walk', {'gait': 'wave'}, nthread=1)
    observation = engine.reset(seeds=range(16))   # {key: (16, ...)}
    while len(engine.running):
      step = engine.step(actions[engine.running])  # (len(running), A)
      # step.ids, step.observation, step.reward, step.terms, step.termination

Episodes may also be restarted one by one while the others run
(`reset(seeds, ids=...)`), which is how the vector environment resets them.
"""

import copy
import dataclasses
from typing import Any, Mapping, NamedTuple, Optional, Sequence

import mujoco
from mujoco import batch as mujoco_batch
import numpy as np

from hexapod_suite import compiled
from hexapod_suite import cpg
from hexapod_suite import damage
from hexapod_suite import heightfield
from hexapod_suite import randomization
from hexapod_suite import reflex
from hexapod_suite import rewards
from hexapod_suite import rhythm
from hexapod_suite import suite
from hexapod_suite import tasks
from hexapod_suite import terrain
from hexapod_suite import transition
from hexapod_suite import wrappers

_NONE = int(rewards.Termination.NONE)
_DIVERGED = int(rewards.Termination.DIVERGED)
# Whether each termination code is a failure, indexed by the code.
_IS_FAILURE = np.array([code.is_failure for code in rewards.Termination])
_ERR_NO_BATCH = (
    'The batch is made by the first reset(seeds) without ids; ' 'call it first.'
)


class Step(NamedTuple):
  """What `BatchedWalk.step` returns for the episodes that were running.

  Attributes:
    ids: those episodes, in order; every other field has a row for each.
    observation: {key: (len(ids), ...)}, the environment's observation.
    reward: (len(ids),).
    terms: {term name: (len(ids),)}, the unweighted reward terms.
    termination: (len(ids),) `rewards.Termination` codes, NONE while running.
  """

  ids: np.ndarray
  observation: dict[str, np.ndarray]
  reward: np.ndarray
  terms: dict[str, np.ndarray]
  termination: np.ndarray


class BatchedWalk:
  """n episodes of one task, stepped together.

  `reset(seeds)` starts one episode per seed; `step(actions)` advances the
  episodes still running (`running`); an episode ends as the Composer task
  would end it (`termination`). One whose simulation MuJoCo refuses to
  advance, or resets as invalid, or that leaves the physical bounds, has
  diverged (`diverged`, a failure).

  Attributes:
    termination: (n,) each episode's `rewards.Termination` code, NONE while
      it runs.
    steps: (n,) control steps each episode has taken since its reset.
    diverged: (n,) whether each episode's simulation diverged.
    mass: the robot's mass, kg.
    reflex_fired_at: (n,) with `damage_reflex`, the steps each episode had
      taken when the reflex first found a leg, -1 before.
    reflex_first_leg: (n,) that leg (ring index), -1 before.
  """

  def __init__(
      self,
      task: str = 'rough_walk',
      task_kwargs: Mapping[str, Any] | Sequence[tuple[str, Any]] = (),
      nthread: int = 0,
  ):
    """Builds the engine.

    Args:
      task: a task of the suite ('rough_walk', 'flat_walk', 'terrain_walk').
      task_kwargs: `suite.load`'s task keyword arguments, except `random`
        (each episode's seed is given to `reset`).
      nthread: MuJoCo's threads for the batch (0: every CPU); the numpy
        between its steps runs on the calling thread.
    """
    task_kwargs = dict(task_kwargs)
    self._env = suite.load(suite.DOMAIN, task, task_kwargs=task_kwargs)
    self._cpg = task_kwargs.get('action_space', 'cpg') == 'cpg'
    self._nthread = nthread
    self._env.reset()  # Composer builds its final Physics on the first one.
    physics, walk = self._env.physics, self._env.task
    walker = walk.walker
    self._task, self._walker = walk, walker
    self._model = physics.model.ptr
    self._substeps = walk.physics_steps_per_control_step
    # A step whose clock advanced less than this was reset by MuJoCo; after
    # a reset in its last substep, the clock reads one substep.
    self._shortest_step = (self._substeps - 0.5) * self._model.opt.timestep
    # The servo constants copied: the Composer task's are views of its own
    # model, and the batch steps copies.
    self._rules = dataclasses.replace(
        walk.step_rules(physics),
        servo=tuple(np.array(p) for p in walker.servo_parameters(physics)),
    )
    self._layout = self._rules.layout
    self._standing_feet = walker.standing_feet  # A copy per call otherwise.
    self.mass = float(physics.bind(walker.root_body).subtreemass)
    spec = walker.action_spec
    self._joint_limits = (spec.minimum, spec.maximum)
    arena = walk.arena
    self._heightfield = isinstance(arena, terrain.Heightfield)
    if self._heightfield:
      hfield = physics.bind(arena.mjcf_model.find('hfield', 'terrain'))
      self._hfield = slice(hfield.adr, hfield.adr + hfield.nrow * hfield.ncol)
    self._half_size = arena.half_extents if self._heightfield else 1.0
    # Damage and dynamics edit each simulation's own model, as the task
    # edits its own.
    self._damaged = bool(walk.damage_conditions)
    self._randomized = walk.randomization is not None
    self._edits_model = walk.edits_model
    self._own_models = self._heightfield or self._edits_model
    self._noise = (
        walk.randomization.observation_noise if self._randomized else 0.0
    )
    if self._randomized:
      root = walk.model_parts.root_velocity
      self._root_velocity = slice(root.start, root.start + 2)  # x, y.
    self._damage_observation = 'damage' in walk.task_observables
    self._phase_observation = False
    self._damage_reflex = False
    self._reflex_observation = False
    if self._cpg:
      wrapper = self._env
      self._hopf, self._mapping = wrapper.hopf, wrapper.mapping
      self._phase_observation = wrapper.phase_observation
      self._damage_reflex = wrapper.damage_reflex
      self._reflex_observation = wrapper.reflex_observation
      self._episode_rhythm = wrapper.rhythm
      self._rhythm = self._rows(self._episode_rhythm)
    # Episodes whose gait `set_gait` changed: their Rhythm and its rows.
    self._switched: dict[int, tuple[rhythm.Rhythm, _RhythmRows]] = {}
    # The batch and each episode's state, made for n episodes by the first
    # full `reset` (`_make_batch`).
    self._batch_or_none: Optional[mujoco_batch.Batch] = None
    # Each simulation's own, on a heightfield or with damage (else none).
    self._models: list[mujoco.MjModel] = []
    # With damage: each episode's damages, the step each strikes before,
    # whether it has, and its servos' (gain, bias, force range) rows.
    self._episode_damage: list[tuple[damage.LegDamage, ...]] = []
    self._strike_steps: list[list[int]] = []
    self._struck: list[list[bool]] = []
    self._servo: tuple[np.ndarray, ...] = ()
    # With randomisation: each episode's dynamics, the joint targets on
    # their way to its servos, and its noise's generator.
    self._dynamics: list[randomization.Dynamics] = []
    self._in_flight: list[list[np.ndarray]] = []
    self._noise_random: list[np.random.RandomState] = []
    # The damage reflex's state of each episode, and the steps each had
    # taken when it first found a leg (-1: not yet).
    self._reflex = reflex.initial_state((0,))
    self.reflex_fired_at = np.zeros(0, int)
    self.reflex_first_leg = np.zeros(0, int)
    self._heights = np.zeros((0, 2, 2))  # Each episode's ground, m.
    self._tops = np.zeros(0)  # The highest point of each one's, m.
    self._top = 0.0  # The highest of the batch, m.
    self._start = np.zeros((0, 2))  # Each episode's start (x, y), m.
    # MjData fields, bound to the batch: (n, ...) each.
    self._state: dict[str, np.ndarray] = {}
    self.termination = np.full(0, _NONE)
    self.steps = np.zeros(0, int)
    self.diverged = np.zeros(0, bool)
    self._running = np.arange(0)
    # Whether every episode started at the same time (`_rhythm_at`).
    self._in_step = True

  @property
  def n(self) -> int:
    """How many episodes the batch holds (the last full `reset`'s)."""
    return 0 if self._batch_or_none is None else self._batch_or_none.nsim

  @property
  def _batch(self) -> mujoco_batch.Batch:
    """The simulations of the last full `reset`."""
    if self._batch_or_none is None:
      raise RuntimeError(_ERR_NO_BATCH)
    return self._batch_or_none

  @property
  def control_timestep(self) -> float:
    return self._env.control_timestep()

  @property
  def step_limit(self) -> int:
    """Control steps after which an episode ends by its time limit."""
    return self._rules.step_limit

  @property
  def standing_joint_angles(self) -> np.ndarray:
    """The 18 joint angles of the standing pose, rad."""
    return self._walker.standing_joint_angles

  def observation_spec(self):
    """The Composer environment's observation spec, one episode's."""
    return self._env.observation_spec()

  def action_spec(self):
    """The Composer environment's action spec, one episode's."""
    return self._env.action_spec()

  def _make_batch(self, n: int) -> None:
    if self._batch_or_none is None or self._batch_or_none.nsim != n:
      self._batch_or_none = mujoco_batch.Batch(
          self._model, n, nthread=self._nthread, persistent=True
      )
      # The heightfield is asset data, shared unless each simulation has a
      # model of its own.
      self._models = (
          [copy.copy(self._model) for _ in range(n)] if self._own_models else []
      )
      self._episode_damage = [()] * n
      self._strike_steps = [[] for _ in range(n)]
      self._struck = [[] for _ in range(n)]
      self._dynamics = [randomization.Dynamics()] * n
      self._in_flight = [[] for _ in range(n)]
      self._noise_random = [np.random.RandomState(0) for _ in range(n)]
      self._servo = tuple(
          np.repeat(np.asarray(p)[None], n, axis=0) for p in self._rules.servo
      )
      self._reflex = reflex.initial_state((n,))
      self.reflex_fired_at = np.full(n, -1)
      self.reflex_first_leg = np.full(n, -1)
      # Flat ground is a heightfield of zeros as far as heights go.
      self._heights = np.zeros(
          (n,)
          + (self._task.arena.heights.shape if self._heightfield else (2, 2))
      )
      self._tops = np.zeros(n)
      self._top = 0.0
      self._state = {
          name: self._batch.bind(name)
          for name in ('qpos', 'qvel', 'act', 'ctrl', 'qacc_warmstart', 'time')
      }
      self._start = np.zeros((n, 2))
      self.termination = np.full(n, _NONE)
      self.steps = np.zeros(n, int)
      self.diverged = np.zeros(n, bool)
      self._running = np.arange(0)

  def reset(
      self,
      seeds: Sequence[int | np.random.RandomState],
      difficulties: Optional[Sequence[Optional[float]]] = None,
      ids: Optional[Sequence[int] | np.ndarray] = None,
  ) -> dict[str, np.ndarray]:
    """Starts episodes; returns their first observations, (len(seeds), ...).

    Args:
      seeds: each episode's terrain and start, as the Composer environment's
        `random`: a seed, or a `RandomState` that the reset draws from (and
        advances, as an environment's own does from one episode to the next).
      difficulties: each episode's terrain difficulty (None: the task's own).
      ids: the episodes to restart, one per seed, while the others go on;
        None starts a batch of len(seeds) episodes.

    A seed and difficulty fix the whole reset, so a pair met again within a
    call (the two signs of an ARS direction share a terrain) is copied from
    its first episode rather than reset again; a `RandomState` is drawn
    from every time.
    """
    if ids is None:
      self._make_batch(len(seeds))
      ids = np.arange(len(seeds))
    else:
      ids = np.asarray(ids, int)
      if self._batch_or_none is None or len(ids) != len(seeds):
        raise ValueError(
            'reset(seeds, ids=...) restarts episodes of a batch '
            'already reset, one per seed.'
        )
    if difficulties is None:
      difficulties = [None] * len(seeds)
    walk, first = self._task, []
    # (seed, difficulty): the episode that reset from it, its observation.
    first_of: dict[
        tuple[int | np.integer, Optional[float]],
        tuple[int, Mapping[str, np.ndarray]],
    ] = {}
    for i, seed, difficulty in zip(ids, seeds, difficulties):
      if not isinstance(seed, (int, np.integer)):  # A RandomState.
        walk.arena.difficulty = difficulty
        self._env.random_state.set_state(seed.get_state())
        first.append(self._env.reset().observation)
        seed.set_state(self._env.random_state.get_state())
        self._copy_composer_episode(i)
      elif (seed, difficulty) in first_of:
        source, observation = first_of[seed, difficulty]
        first.append(observation)
        self._copy_episode(source, i)
      else:
        walk.arena.difficulty = difficulty
        self._env.random_state.seed(seed)
        first.append(self._env.reset().observation)
        first_of[seed, difficulty] = i, first[-1]
        self._copy_composer_episode(i)
    if self._own_models:
      self._batch.set_models(self._models)  # Again after every edit.
    # No ground of the batch is higher.
    self._top = float(self._tops.max())
    self._batch.forward(None if len(ids) == self.n else ids)
    self.termination[ids] = _NONE
    self.steps[ids] = 0
    for i in ids:
      self._switched.pop(int(i), None)
    self.diverged[ids] = False
    for field in self._reflex:
      field[ids] = 0
    self.reflex_fired_at[ids] = -1
    self.reflex_first_leg[ids] = -1
    self._running = np.union1d(self._running, ids)
    # Whether every episode started at the same time, and so has taken as
    # many steps as any other still running.
    self._in_step = len(ids) == self.n
    return {key: np.stack([o[key] for o in first]) for key in first[0]}

  def _copy_composer_episode(self, i: int) -> None:
    """Makes episode i the Composer environment's, just reset."""
    physics, walk = self._env.physics, self._task
    for name, rows in self._state.items():
      rows[i] = getattr(physics.data, name)
    if self._heightfield:
      self._models[i].hfield_data[self._hfield] = physics.model.hfield_data[
          self._hfield
      ]
      self._heights[i] = walk.arena.heights
    self._tops[i] = self._heights[i].max()
    self._start[i] = walk.start_position
    if self._edits_model:
      # The task's model as its reset left it (its dynamics, struck at 0,
      # or intact), and the constants that follow from it: the compiler's
      # where intact.
      self._copy_model_fields(physics.model.ptr, i)
    if self._randomized:
      self._dynamics[i] = walk.dynamics
      self._in_flight[i] = list(walk.in_flight)
      self._noise_random[i].set_state(walk.noise_random_state.get_state())
    if self._damaged:
      self._episode_damage[i] = walk.damage
      self._strike_steps[i] = [
          damage.strike_step(entry, self.control_timestep)
          for entry in walk.damage
      ]
      self._struck[i] = list(walk.struck)

  def _copy_model_fields(self, model: mujoco.MjModel, i: int) -> None:
    own = self._models[i]
    for name in tasks.EPISODE_FIELDS:
      getattr(own, name)[:] = getattr(model, name)
    damage.set_constants(own)
    self._read_servo(i)

  def _read_servo(self, i: int) -> None:
    """Episode i's servo rows, from its own model."""
    own, actuators = self._models[i], self._layout.actuators
    gain, bias, force_range = self._servo
    gain[i] = own.actuator_gainprm[actuators, 0]
    bias[i] = own.actuator_biasprm[actuators, :3]
    force_range[i] = own.actuator_forcerange[actuators]

  def _strike(self, ids: np.ndarray) -> None:
    """Applies the damages of episodes `ids` due before this step's
    physics, as the task does before its own."""
    edited = []
    for i in ids:
      pending = [
          k
          for k, struck in enumerate(self._struck[i])
          if not struck and self._strike_steps[i][k] <= self.steps[i]
      ]
      if not pending:
        continue
      own = self._models[i]
      fields = {name: getattr(own, name) for name in tasks.EPISODE_FIELDS}
      qpos = np.array(self._state['qpos'][i])
      masses = False
      for k in pending:
        entry = self._episode_damage[i][k]
        masses |= damage.apply(
            entry, self._task.leg_parts[entry.leg], fields, qpos
        )
        self._struck[i][k] = True
      if masses:
        damage.set_constants(own)
      self._read_servo(i)
      edited.append(i)
    if edited:
      self._batch.set_models(self._models)
      # As the task does: the step goes on from the damaged model's stages.
      self._batch.forward(edited)

  def _push(self, ids: np.ndarray) -> None:
    """Adds the pushes due before this step's physics, as the task does."""
    pushed = []
    for i in ids:
      velocity = randomization.push_at(self._dynamics[i], self.steps[i])
      if velocity is not None:
        self._state['qvel'][i, self._root_velocity] += velocity
        pushed.append(i)
    if pushed:
      self._batch.forward(pushed)

  def _add_noise(self, ids: np.ndarray, observation: dict) -> None:
    """Each episode's sensor noise, from its own generator, as the
    Composer environment adds it."""
    for key in randomization.NOISE_SCALES:
      observation[key] = np.array(observation[key], dtype=float)
    for k, i in enumerate(ids):
      row = randomization.noisy(
          {key: observation[key][k] for key in randomization.NOISE_SCALES},
          self._noise,
          self._noise_random[i],
      )
      for key in randomization.NOISE_SCALES:
        observation[key][k] = row[key]

  def _arriving(self, ids: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """The joint targets that reach the servos this step: each episode's
    sent `latency` steps ago."""
    arriving = np.array(targets)
    for k, i in enumerate(ids):
      in_flight = self._in_flight[i]
      if in_flight:
        in_flight.append(np.array(targets[k]))
        arriving[k] = in_flight.pop(0)
    return arriving

  def _copy_episode(self, source: int, i: int) -> None:
    for rows in self._state.values():
      rows[i] = rows[source]
    if self._edits_model:
      self._copy_model_fields(self._models[source], i)
    if self._randomized:
      self._dynamics[i] = self._dynamics[source]
      self._in_flight[i] = list(self._in_flight[source])
      self._noise_random[i].set_state(self._noise_random[source].get_state())
    if self._damaged:
      self._episode_damage[i] = self._episode_damage[source]
      self._strike_steps[i] = list(self._strike_steps[source])
      self._struck[i] = list(self._struck[source])
    if self._heightfield:
      self._models[i].hfield_data[self._hfield] = self._models[
          source
      ].hfield_data[self._hfield]
      self._heights[i] = self._heights[source]
    self._tops[i] = self._tops[source]
    self._start[i] = self._start[source]

  @property
  def running(self) -> np.ndarray:
    """Indices of the episodes that have not ended, in order."""
    return self._running

  @property
  def failed(self) -> np.ndarray:
    """(n,) whether each episode ended by a failure (or diverged)."""
    return self.diverged | _IS_FAILURE[self.termination]

  @property
  def forward_distances(self) -> np.ndarray:
    """(n,) torso displacement along +y since each episode's start, m."""
    return self.torso_positions[:, 1] - self._start[:, 1]

  @property
  def torso_positions(self) -> np.ndarray:
    """(n, 3) torso positions in the world, m."""
    return self._batch.bind('xpos')[:, self._layout.torso]

  def joint_targets(
      self, actions: np.ndarray, rows: np.ndarray | slice = slice(None)
  ) -> np.ndarray:
    """The 18 joint targets of episodes `rows` for their actions, within
    the joints' ranges (as the Composer task clips them)."""
    low, high = self._joint_limits
    if not self._cpg:
      return np.minimum(np.maximum(np.asarray(actions, float), low), high)
    x, y, stride_scale = self._rhythm_at(rows)
    return _cpg_joint_targets(
        actions,
        x,
        y,
        self._hopf.offset_x,
        self._hopf.offset_y,
        self._standing_feet,
        self._walker.leg_geometry,
        self._mapping,
        stride_scale,
        self._body_lift(rows),
        low,
        high,
    )

  def _rows(self, rhythm_: rhythm.Rhythm) -> '_RhythmRows':
    return _RhythmRows(
        *rhythm_.states(self.step_limit),
        rhythm_.stride_scales(np.arange(self.step_limit + 1))[:, None],
    )

  def _one_rhythm_row(self) -> bool:
    """Whether the running episodes started together on one rhythm (most
    batches), so that they share its row at each step."""
    return self._in_step and not self._switched

  def _rhythm_at(self, rows) -> '_RhythmRows':
    """The oscillator states (..., 6) and stride scales (..., 1) of
    episodes `rows` at their step counts: one row where it serves all."""
    if self._one_rhythm_row():
      # One row serves all. It has the shape and flags of many (a writable
      # (1, ...) copy), so that numba compiles what reads it once, not twice.
      step = self.steps[rows[0] if isinstance(rows, np.ndarray) else 0]
      return _RhythmRows(
          *(column[step : step + 1].copy() for column in self._rhythm)
      )
    steps = self.steps[rows]
    own = _RhythmRows(*(column[steps] for column in self._rhythm))
    for k, i in enumerate(np.arange(self.n)[rows]):
      if i in self._switched:
        for column, switched in zip(own, self._switched[i][1]):
          column[k] = switched[steps[k]]
    return own

  def _body_lift(self, rows) -> np.ndarray:
    """The damage reflex's lift of episodes `rows` (`reflex.body_lift`),
    one row where their oscillator states have one."""
    if self._one_rhythm_row():  # No episode's gait has changed: none fired.
      return _NO_LIFT
    fired_at = self.reflex_fired_at[rows]
    if not self._damage_reflex or (fired_at < 0).all():
      return np.zeros((len(fired_at), cpg.NUM_LEGS))
    return reflex.body_lift(
        self._reflex.found_still[rows],
        self.reflex_first_leg[rows],
        np.where(fired_at < 0, -1, self.steps[rows] - fired_at),
    )

  def set_gait(self, name: str, ids: Optional[Sequence[int]] = None) -> None:
    """Moves episodes `ids` (None: all running) to gait `name` from their
    next step on, as `wrappers.CPGAction.set_gait` does one episode; their
    next reset starts on the task's schedule again."""
    if not self._cpg:
      raise ValueError("set_gait needs action_space='cpg'.")
    gait_ = cpg.gait(name)
    for i in self.running if ids is None else np.asarray(ids, int):
      own, _ = self._switched.get(int(i), (self._episode_rhythm, None))
      switched = own.switched(int(self.steps[i]), gait_)
      self._switched[int(i)] = (switched, self._rows(switched))

  def step(self, actions: np.ndarray) -> Step:
    """Advances the running episodes by one control step.

    Args:
      actions: (len(running), action size), one row per running episode in
        order; the Composer environment would refuse a non-finite one, this
        engine's callers check their own.
    """
    ids = self.running
    # While every episode runs (most steps), whole rows: views, not copies.
    rows = rows_index(ids, self.n)
    rules = self._rules
    if self._damaged:
      self._strike(ids)
    if self._edits_model:
      rules = dataclasses.replace(
          rules, servo=tuple(p[rows] for p in self._servo)
      )
    if self._randomized:
      self._push(ids)
    if self._damage_reflex:  # As the wrapper reads it, before the step.
      in_stance = self._rhythm_at(rows).y + self._hopf.offset_y >= 0
    targets = self.joint_targets(actions, rows)
    if self._randomized:
      targets = self._arriving(ids, targets)
    layout = self._layout
    self._state['ctrl'][_cells(rows, layout.actuators)] = targets
    clock = self._state['time']
    began_at = clock[rows].copy()
    refused = self._step_physics(ids, rows)
    self.steps[rows] += 1
    positions = self.torso_positions
    # Every simulation's ground, then the running ones' (indexing the
    # terrains first would copy them).
    result = transition.step_result(
        rules,
        # A copy: the batch rewrites its outputs at its next call.
        np.array(self._batch.bind('sensordata')[rows]),
        self._state['qpos'][_cells(rows, layout.servo_angles)],
        targets,
        positions[rows],
        self._start[rows],
        self.steps[rows],
        self._top,
        lambda: heightfield.surface_height(
            self._heights, self._half_size, positions[:, :2]
        )[rows],
        # MuJoCo answers an invalid state (its warnings, which a batch does
        # not expose) by resetting it, clock included.
        invalidated=refused[rows]
        | (clock[rows] < began_at + self._shortest_step),
    )
    code, reward, terms = result.termination, result.reward, result.terms
    self.termination[rows] = code
    self.diverged[rows] = code == _DIVERGED
    self._running = ids[code == _NONE]
    observation = result.observation
    if self._noise:
      self._add_noise(ids, observation)
    if self._damage_reflex:
      self._sense(ids, rows, observation, in_stance)
    if self._reflex_observation:
      observation[wrappers.LEGS_FOUND_OBSERVATION] = self._reflex.found[
          ids
      ].astype(float)
    if self._damage_observation:
      observation['damage'] = np.stack(
          [
              damage.observation(
                  self._episode_damage[i], self._struck[i]
              ).ravel()
              for i in ids
          ]
      )
    if self._phase_observation:
      phases = cpg.phase_observation(*self._rhythm_at(rows)[:2])
      observation[wrappers.PHASE_OBSERVATION] = np.broadcast_to(
          phases, (len(ids), phases.shape[-1])
      ).copy()
    return Step(ids, observation, reward, terms, code)

  @property
  def legs_found(self) -> np.ndarray:
    """(n, 6) the legs the damage reflex has found in each episode."""
    return self._reflex.found.copy()

  def _sense(self, ids, rows, observation, in_stance) -> None:
    """The damage reflex's step for episodes `ids`, as the wrapper's: an
    episode's first leg found and its second change its gait."""
    layout = self._layout
    state, found_now = reflex.update(
        reflex.ReflexState(*(field[rows] for field in self._reflex)),
        observation[reflex.CONTACTS],
        observation[reflex.TORQUES],
        in_stance,
        self._state['qpos'][_cells(rows, layout.servo_angles)],
        self._state['ctrl'][_cells(rows, layout.actuators)],
    )
    for field, value in zip(self._reflex, state):
      field[rows] = value
    for k in np.flatnonzero(found_now.any(axis=-1)):
      i = ids[k]
      if self.reflex_fired_at[i] < 0:
        self.reflex_fired_at[i] = self.steps[i]
        self.reflex_first_leg[i] = reflex.first_leg(found_now[k])
      gait = reflex.gait_after(state.found[k])
      if gait is not None:
        self.set_gait(gait, ids=[i])

  def _step_physics(
      self, ids: np.ndarray, rows: np.ndarray | slice
  ) -> np.ndarray:
    """MuJoCo's substeps of episodes `ids` (`rows`, their index), a method
    of its own so that a benchmark can time MuJoCo's share of a step;
    (n,) whether MuJoCo refused to advance each."""
    refused = np.zeros(self.n, bool)
    try:
      self._batch.step(
          None if isinstance(rows, slice) else ids,
          nstep=self._substeps,
          stage=mujoco.mjtStage.mjSTAGE_VEL,
      )
    except mujoco_batch.SimulationError as error:
      refused[np.asarray(error.ids)] = True
    return refused

  def close(self) -> None:
    self._env.close()
    self._batch_or_none = None


class _RhythmRows(NamedTuple):
  """An episode's rhythm rows, or their rows at some steps."""

  x: np.ndarray
  y: np.ndarray
  stride_scale: np.ndarray


_NO_LIFT = np.zeros((1, cpg.NUM_LEGS))


@compiled.formula
def _cpg_joint_targets(
    actions,
    x,
    y,
    offset_x,
    offset_y,
    feet,
    geometry,
    mapping,
    stride_scale,
    body_lift,
    low,
    high,
):
  """`wrappers.joint_targets` at the network's outputs, clipped to the
  joint ranges: one compiled call after MuJoCo's step has filled the
  caches (`transition._step_arrays`)."""
  x, y = cpg.output_signals(x, y, offset_x, offset_y)
  targets = wrappers.joint_targets(
      actions, x, y, feet, geometry, mapping, stride_scale, body_lift
  )
  return np.minimum(np.maximum(targets, low), high)


def rows_index(ids: np.ndarray, n: int) -> np.ndarray | slice:
  """`ids` of n episodes as an index: all of them as a slice, so that
  reading their rows is a view and writing them needs no gather."""
  return slice(None) if len(ids) == n else ids


def _cells(rows: np.ndarray | slice, columns: slice | np.ndarray):
  """The index of `columns` (a `walker.DataLayout` entry) in each of `rows`."""
  if isinstance(columns, slice) or isinstance(rows, slice):
    return rows, columns
  return rows[:, None], columns
