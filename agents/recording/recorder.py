"""One episode recorded for the Rerun viewer: the ground, the robot, the gait.

The robot's shapes come from the compiled model's geoms (a changed MJCF needs
no change here); each body's pose, the feet, the ground contacts and the
scalar series (oscillator outputs, action, joint targets and angles, reward
terms, attitude, velocity) are kept in arrays while the episode runs and sent
as columns at its end through `rerun_log`, so recording costs little
more than the episode. Entity paths:

    world/terrain                       static mesh with normals, by height
    world/robot/<body>                  pose per step; geoms static below it
    world/feet/<leg>, world/contacts    points per step, sized for a 12 mm foot
    world/foot_trails/<leg>             the feet again, shown up to the cursor
    world/tracking_camera               the video's camera; the 3D eye rides it
    gait/<leg>                          'stance' / 'swing' (foot contact)
    cpg/x/<leg>, cpg/y/<leg>, action/<name>, joints/<joint>/{target,angle},
    reward/<term>, reward/total, attitude/{roll,pitch,yaw}, velocity/{x,y,z}
    camera                              frames (with render=True)

`blueprint` is the layout saved into the file, which `rerun file.rrd` opens.
"""

from typing import Callable, Optional

import mujoco
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from agents.ars import driver
from agents.ars import policies
from agents.recording import rerun_log
from hexapod_suite import kinematics
from hexapod_suite import rewards

ROBOT = 'world/robot'
FOOT_TRAILS = 'world/foot_trails'
TRACKING_CAMERA = 'world/tracking_camera'
# Marker radii, m: the foot sphere's (12 mm), a trail, a contact point
# (wider than the foot, so that it shows around the sphere resting on it).
FOOT_RADIUS = 0.012
TRAIL_RADIUS = 0.003
CONTACT_RADIUS = 0.016
CONTACT_COLOUR = (230, 40, 40)
# A damaged leg's parts are drawn again in this colour from the step its
# damage strikes (`damage_path`), and the reflex's find is a text event.
DAMAGE_COLOUR = (255, 0, 200, 200)
REFLEX_EVENTS = 'reflex'
# Where the 3D view's eye starts: behind, right of and above the robot,
# which starts at the origin facing +y (m).
EYE_POSITION = (0.8, -0.9, 0.6)
EYE_TARGET = (0.0, 0.1, 0.1)
RENDER_SIZE = (240, 320)  # Height, width of camera frames.
VIDEO_SIZE = (480, 640)  # Height, width of video frames.
RENDER_CAMERA = 'walker/tracking'
# The terrain is recorded this far (m) around the feet's paths, not whole:
# 16 m of it at 2.5 cm is 13 MB, which would cost more than a short episode.
TERRAIN_MARGIN = 1.0
_ATTITUDE = ('roll', 'pitch', 'yaw')
_AXES = ('x', 'y', 'z')


def _xyzw(wxyz: np.ndarray) -> np.ndarray:
  return np.roll(wxyz, -1, axis=-1)


def _shape(model: mujoco.MjModel, geom: int, colour=None):
  """The geom as a Rerun archetype in its own frame (in `colour`, or its
  own), None if not drawable."""
  size = model.geom_size[geom]
  if colour is None:
    colour = model.geom_rgba[geom]
  kind = model.geom_type[geom]
  if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
    # Rerun's capsules start at their origin; MuJoCo's are centred.
    return rr.Capsules3D(
        lengths=[2 * size[1]],
        radii=[size[0]],
        translations=[[0, 0, -size[1]]],
        colors=[colour],
    )
  if kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
    return rr.Cylinders3D(
        lengths=[2 * size[1]],
        radii=[size[0]],
        colors=[colour],
        fill_mode='solid',
    )
  if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
    return rr.Ellipsoids3D(
        half_sizes=[[size[0]] * 3], colors=[colour], fill_mode='solid'
    )
  if kind == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
    return rr.Ellipsoids3D(
        half_sizes=[size], colors=[colour], fill_mode='solid'
    )
  if kind == mujoco.mjtGeom.mjGEOM_BOX:
    return rr.Boxes3D(half_sizes=[size], colors=[colour], fill_mode='solid')
  if kind == mujoco.mjtGeom.mjGEOM_MESH:
    mesh = model.geom_dataid[geom]
    start, count = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
    face, faces = model.mesh_faceadr[mesh], model.mesh_facenum[mesh]
    return rr.Mesh3D(
        vertex_positions=model.mesh_vert[start : start + count],
        triangle_indices=model.mesh_face[face : face + faces],
        albedo_factor=colour,
    )
  return None


class _Robot:
  """Model ids of the walker's bodies, geoms, joints and feet."""

  def __init__(self, physics, walker):
    model = physics.model.ptr
    root = physics.bind(walker.root_body).element_id
    self.bodies = np.array(
        [
            b
            for b in range(model.nbody)
            if b == root or _descends(model, b, root)
        ]
    )
    self.body_names = [model.body(b).name.split('/')[-1] for b in self.bodies]
    self.geoms = np.flatnonzero(np.isin(model.geom_bodyid, self.bodies))
    self.feet = np.array([physics.bind(f).element_id for f in walker.feet])
    # In actuator order, beside the joint targets.
    self.qpos = np.array(physics.bind(walker.servo_joints).qposadr)
    self.joint_names = [j.name for j in walker.servo_joints]
    self.body_name = dict(zip(self.bodies, self.body_names))

  def geom_path(self, model: mujoco.MjModel, geom: int) -> str:
    return f'{ROBOT}/{self.body_name[model.geom_bodyid[geom]]}/geom{geom}'

  def log_shapes(self, log: rerun_log.RunLog, model: mujoco.MjModel) -> None:
    for body in self.bodies:
      for geom in self.geoms[model.geom_bodyid[self.geoms] == body]:
        shape = _shape(model, geom)
        if shape is None:
          continue
        path = self.geom_path(model, geom)
        log.log_static(
            path,
            rr.Transform3D(
                translation=model.geom_pos[geom],
                quaternion=_xyzw(model.geom_quat[geom]),
            ),
        )
        log.log_static(f'{path}/shape', shape)


def damage_path(geom_path: str) -> str:
  """Where a damaged geom's overlay is drawn: under the geom's frame."""
  return f'{geom_path}/damage'


def _descends(model, body: int, root: int) -> bool:
  while body != 0:
    body = model.body_parentid[body]
    if body == root:
      return True
  return False


def record(
    policy: policies.LinearPolicy,
    seed: int,
    steps: int,
    log: rerun_log.RunLog,
    render: bool = False,
    render_every: int = 5,
    video=None,
    video_every: int = 1,
    video_size: tuple[int, int] = VIDEO_SIZE,
    difficulty: Optional[float] = None,
) -> dict:
  """Runs `policy` on terrain `seed` (at `difficulty`; None: the task's own)
  for at most `steps` and logs it all.

  `video(frame)`, if given, receives the tracking camera's frame of
  `video_size` at step 0 and every `video_every` steps.

  Returns the episode's length, why it ended, its return and each step's
  foot contacts ((steps, 6) bool).
  """
  env = driver.walk_environment(policy, seed, steps)
  engine = driver.ComposerEngine(env)
  observation = engine.reset([seed], [difficulty])
  robot = _Robot(env.physics, env.task.walker)
  robot.log_shapes(log, env.physics.model.ptr)
  episode = _Episode(
      env,
      robot,
      policy.action_space == 'cpg',
      _frames(
          log,
          env,
          render_every if render else None,
          video,
          video_every,
          video_size,
      ),
  )
  total, _ = driver.walk(
      engine,
      policy,
      [policy.weights],
      observation,
      max_steps=steps,
      observer=episode,
  )
  termination = env.task.termination_reason or 'step budget'
  _log_terrain(log, env.task.arena, np.array(episode.feet))
  env.close()
  episode.send(log, policy.control_timestep)
  return {
      'steps': len(episode.feet) - 1,
      'termination': termination,
      'return': float(total[0]),
      'foot_contacts': np.array(episode.stance).reshape(-1, len(robot.feet)),
  }


def _frames(
    log: rerun_log.RunLog,
    env,
    render_every: Optional[int],
    video,
    video_every: int,
    video_size: tuple[int, int],
) -> Callable[[int], None]:
  """What `record` calls after each step (and with 0 before the first):
  logs the camera's frame every `render_every` steps (None: none) and
  hands `video` its frame every `video_every` steps."""
  physics = env.physics

  def at(step: int) -> None:
    if render_every is not None and step % render_every == 0:
      log.log_at(
          step,
          step * env.control_timestep(),
          'camera',
          rr.Image(physics.render(*RENDER_SIZE, camera_id=RENDER_CAMERA)),
      )
    if video is not None and step % video_every == 0:
      video(physics.render(*video_size, camera_id=RENDER_CAMERA))

  return at


class _Episode(driver.Observer):
  """What `record` keeps of each step: every body's pose, the tracking
  camera's, the feet, the ground contacts, each foot's stance and the
  scalar series (by `_series_paths`' groups); sent at the end (`send`)."""

  def __init__(
      self, env, robot: _Robot, is_cpg: bool, frames: Callable[[int], None]
  ):
    physics = env.physics
    self._env, self._robot, self._is_cpg = env, robot, is_cpg
    self._model, self._data = physics.model.ptr, physics.data.ptr
    self._camera = physics.model.name2id(RENDER_CAMERA, 'camera')
    self._is_ground = np.zeros(self._model.ngeom, bool)
    self._is_ground[
        [physics.bind(geom).element_id for geom in env.task.arena.ground_geoms]
    ] = True
    self._frames = frames
    task = env.task
    self._leg_parts = task.leg_parts if task.damage_conditions else {}
    # (step, leg, kind) of each damage struck, and (step, text) of each of
    # the reflex's finds: the damage struck at reset is the first.
    self.strikes: list[tuple[int, str, str]] = []
    self.reflex_events: list[tuple[int, str]] = []
    self._legs_logged: list[int] = []
    self._struck = [False] * len(task.damage)
    self._note_damage(0)
    self._cpg = None
    self.poses, self.cameras, self.feet = [], [], []
    self.contacts = []  # The ground contacts' points (k, 3) of each step.
    self.stance = []  # (6,) per step: each foot down or not.
    self.series = {group: [] for group in _series_paths(robot, is_cpg)}
    self._keep_poses()
    frames(0)

  def _keep_poses(self) -> None:
    data, robot, camera = self._data, self._robot, self._camera
    # Indexing by id arrays copies, so each step's rows stay as they were.
    self.poses.append((data.xpos[robot.bodies], data.xquat[robot.bodies]))
    self.cameras.append(
        (data.cam_xpos[camera].copy(), data.cam_xmat[camera].copy())
    )
    self.feet.append(data.xpos[robot.feet])

  def before_step(self, ids, observations):
    self._cpg = self._env.cpg_outputs if self._is_cpg else None

  def after_step(self, ids, actions, result):
    if not len(ids):
      return
    self._keep_poses()
    contact = self._data.contact
    self.contacts.append(
        contact.pos[
            self._is_ground[contact.geom1] | self._is_ground[contact.geom2]
        ]
    )
    self.stance.append(result.observation['walker/foot_contacts'][0] > 0)
    # A damage strikes before a step's physics: at the frame it starts from.
    self._note_damage(len(self.feet) - 2)
    for group, values in self._step_series(actions[0], result).items():
      self.series[group].append(values)
    self._frames(len(self.feet) - 1)

  def _note_damage(self, step: int) -> None:
    """Keeps the damages struck and the reflex's find by `step`."""
    task = self._env.task
    for i, struck in enumerate(task.struck):
      if struck and not self._struck[i]:
        entry = task.damage[i]
        self.strikes.append((step, entry.leg, entry.kind))
        self._struck[i] = True
    fired = getattr(self._env, 'reflex_fired_at', None)
    if fired is None:
      return
    found = np.flatnonzero(self._env.legs_found)
    if not self.reflex_events:
      leg = kinematics.LEG_NAMES[self._env.reflex_first_leg]
      self.reflex_events.append(
          (fired, f'reflex: {leg} found; gait {self._env.gait.name}')
      )
      self._legs_logged.append(self._env.reflex_first_leg)
    for leg in found:
      if leg not in self._legs_logged:
        # Found in this step: at the frame it ends on.
        self.reflex_events.append(
            (
                step + 1,
                f'reflex: {kinematics.LEG_NAMES[leg]} found; gait '
                f'{self._env.gait.name}',
            )
        )
        self._legs_logged.append(int(leg))

  def _step_series(self, action: np.ndarray, result) -> dict:
    """This step's values of each group of `_series_paths`."""
    seen = result.observation
    series = {}
    if self._is_cpg:
      series['cpg/x'], series['cpg/y'] = self._cpg
    series['action'] = action
    series['joints/target'] = (
        self._env.joint_targets if self._is_cpg else action
    )
    series['joints/angle'] = self._data.qpos[self._robot.qpos]
    series['reward'] = [result.terms[name][0] for name in rewards.TERM_NAMES]
    series['reward/total'] = result.reward
    series['attitude'] = seen['walker/attitude'][0]
    series['velocity'] = seen['walker/linear_velocity'][0]
    return series

  def send(self, log: rerun_log.RunLog, timestep: float) -> None:
    """Sends every step kept, as columns on the step and time timelines."""
    steps = np.arange(len(self.feet))
    seconds = steps * timestep
    self._send_bodies(log, steps, seconds)
    self._send_camera(log, steps, seconds)
    self._send_feet(log, steps, seconds)
    self._send_contacts(log, steps[1:], seconds[1:])
    self._send_gait(log, steps[1:], seconds[1:])
    self._send_series(log, steps[1:], seconds[1:])
    self._send_damage(log, timestep)

  def _send_damage(self, log, timestep: float) -> None:
    """Each damaged leg in `DAMAGE_COLOUR` from its strike on, and the
    reflex's find."""
    for step, leg, kind in self.strikes:
      for geom in self._leg_parts[leg].geoms:
        shape = _shape(self._model, geom, DAMAGE_COLOUR)
        if shape is not None:
          path = damage_path(self._robot.geom_path(self._model, geom))
          log.log_at(step, step * timestep, path, shape)
      log.log_at(
          step,
          step * timestep,
          REFLEX_EVENTS,
          rr.TextLog(f'damage: {leg} {kind}', level='WARN'),
      )
    for step, text in self.reflex_events:
      log.log_at(
          step, step * timestep, REFLEX_EVENTS, rr.TextLog(text, level='INFO')
      )

  def _send_bodies(self, log, steps, seconds) -> None:
    translations = np.array([p for p, _ in self.poses])
    quaternions = _xyzw(np.array([q for _, q in self.poses]))
    for index, name in enumerate(self._robot.body_names):
      log.send_columns(
          f'{ROBOT}/{name}',
          steps,
          rr.Transform3D.columns(
              translation=translations[:, index],
              quaternion=quaternions[:, index],
          ),
          seconds,
      )

  def _send_camera(self, log, steps, seconds) -> None:
    """The video's camera, which the 3D view's eye rides (MuJoCo's cameras
    look along -z with +y up: RUB)."""
    log.log_static(
        TRACKING_CAMERA,
        rr.Pinhole(
            fov_y=np.radians(self._model.cam_fovy[self._camera]),
            aspect_ratio=VIDEO_SIZE[1] / VIDEO_SIZE[0],
            camera_xyz=rr.ViewCoordinates.RUB,
            image_plane_distance=0.05,
            color=(0, 0, 0, 0),
            line_width=0.0,
        ),
    )  # An eye, not a drawn frustum.
    log.send_columns(
        TRACKING_CAMERA,
        steps,
        rr.Transform3D.columns(
            translation=np.array([p for p, _ in self.cameras]),
            mat3x3=np.array([m.reshape(3, 3) for _, m in self.cameras]),
        ),
        seconds,
    )

  def _send_feet(self, log, steps, seconds) -> None:
    feet = np.array(self.feet)
    for leg, name in enumerate(kinematics.LEG_NAMES):
      log.send_columns(
          f'world/feet/{name}',
          steps,
          rr.Points3D.columns(
              positions=feet[:, leg], radii=np.full(len(feet), FOOT_RADIUS)
          ),
          seconds,
      )
      # The same points, which the blueprint shows from the start up to the
      # time cursor: paths that grow as the episode plays.
      log.send_columns(
          f'{FOOT_TRAILS}/{name}',
          steps,
          rr.Points3D.columns(
              positions=feet[:, leg], radii=np.full(len(feet), TRAIL_RADIUS)
          ),
          seconds,
      )

  def _send_contacts(self, log, steps, seconds) -> None:
    counts = [len(points) for points in self.contacts]
    log.send_columns(
        'world/contacts',
        steps,
        rr.Points3D.columns(
            positions=np.concatenate(self.contacts),
            radii=np.full(sum(counts), CONTACT_RADIUS),
            colors=np.tile(CONTACT_COLOUR, (sum(counts), 1)),
        ).partition(counts),
        seconds,
    )

  def _send_gait(self, log, steps, seconds) -> None:
    """Each leg's changes between stance and swing."""
    stance = np.array(self.stance)
    for leg, name in enumerate(kinematics.LEG_NAMES):
      changes = np.flatnonzero(
          np.diff(np.concatenate([[-1], stance[:, leg].astype(int)]))
      )
      log.send_columns(
          f'gait/{name}',
          steps[changes],
          rr.StateChange.columns(
              state=np.where(stance[changes, leg], 'stance', 'swing')
          ),
          seconds[changes],
      )

  def _send_series(self, log, steps, seconds) -> None:
    columns = {}
    for group, paths in _series_paths(self._robot, self._is_cpg).items():
      values = np.array(self.series[group], dtype=float).reshape(
          len(steps), len(paths)
      )
      columns.update(zip(paths, values.T, strict=True))
    log.send_scalar_columns(steps, columns, seconds)


def _log_terrain(log: rerun_log.RunLog, arena, feet: np.ndarray) -> None:
  """The ground around the feet's paths (`TERRAIN_MARGIN`), as a mesh."""
  path = feet.reshape(-1, 3)
  vertices, triangles = arena.surface_mesh(
      bounds=(
          path[:, 0].min() - TERRAIN_MARGIN,
          path[:, 0].max() + TERRAIN_MARGIN,
          path[:, 1].min() - TERRAIN_MARGIN,
          path[:, 1].max() + TERRAIN_MARGIN,
      )
  )
  log.log_static(
      'world/terrain',
      rr.Mesh3D(
          vertex_positions=vertices,
          triangle_indices=triangles,
          vertex_normals=vertex_normals(vertices, triangles),
          vertex_colors=height_colours(vertices[:, 2]),
      ),
  )


def vertex_normals(vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
  """Unit normals per vertex: the area-weighted mean of its faces' normals
  (so the viewer shades the relief instead of one flat colour)."""
  corners = vertices[triangles]
  faces = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
  normals = np.zeros_like(vertices)
  for k in range(3):
    np.add.at(normals, triangles[:, k], faces)
  length = np.linalg.norm(normals, axis=1, keepdims=True)
  return normals / np.where(length > 0, length, 1.0)


def height_colours(heights: np.ndarray) -> np.ndarray:
  """(n, 3) uint8 colours from the lowest height (dark brown) to the
  highest (light sand)."""
  span = np.ptp(heights)
  t = (heights - heights.min()) / span if span > 0 else np.zeros_like(heights)
  low, high = np.array([70, 55, 40]), np.array([225, 205, 160])
  return (low + t[:, None] * (high - low)).astype(np.uint8)


def scene_view(
    root: str = '', name: str = 'Robot on the terrain'
) -> rrb.Spatial3DView:
  """The 3D view of an episode recorded under `root` ('' or 'a/b/'): the
  eye starts behind the robot and rides the tracking camera (the video's,
  which follows the robot's centre of mass); each foot's trail
  shows from the start to the time cursor on either timeline."""
  from_start = rrb.VisibleTimeRanges(
      [
          rrb.VisibleTimeRange(
              timeline,
              start=rrb.TimeRangeBoundary.infinite(),
              end=rrb.TimeRangeBoundary.cursor_relative(),
          )
          for timeline in ('step', 'time')
      ]
  )
  return rrb.Spatial3DView(
      origin=f'{root}world',
      name=name,
      eye_controls=rrb.EyeControls3D(
          position=EYE_POSITION,
          look_target=EYE_TARGET,
          eye_up=(0, 0, 1),
          tracking_entity=f'{root}{TRACKING_CAMERA}',
      ),
      overrides={
          f'{root}{FOOT_TRAILS}/{leg}': [from_start]
          for leg in kinematics.LEG_NAMES
      },
  )


def blueprint(policy: policies.LinearPolicy) -> rrb.Blueprint:
  """The recording's layout: the 3D scene following the robot beside the
  series, grouped by meaning."""
  legs = kinematics.LEG_NAMES
  series = []
  if policy.action_space == 'cpg':
    series.append(
        rrb.TimeSeriesView(
            origin='cpg', name='CPG outputs x, y of the six legs'
        )
    )
  series.append(
      rrb.StateTimelineView(
          origin='gait', name='Gait diagram: stance or swing per leg'
      )
  )
  series += [
      rrb.TimeSeriesView(
          origin='joints',
          name=f'{leg.replace("_", " ")} leg: joint targets, angles',
          contents=[
              f'$origin/{leg}_{joint}/**' for joint in kinematics.JOINT_NAMES
          ],
      )
      for leg in legs
  ]
  series += [
      rrb.TimeSeriesView(
          origin='reward', name='Reward terms and their weighted sum'
      ),
      rrb.TimeSeriesView(origin='attitude', name='Roll, pitch and yaw'),
      rrb.TimeSeriesView(origin='velocity', name='Body velocity'),
      rrb.TimeSeriesView(origin='action', name='Action'),
  ]
  walked = dict(policy.task_kwargs)
  if walked.get('damage') or walked.get('damage_reflex'):
    series.append(
        rrb.TextLogView(origin=REFLEX_EVENTS, name='Damage and the reflex')
    )
  return rrb.Blueprint(
      rrb.Horizontal(scene_view(), rrb.Grid(*series), column_shares=[2, 3]),
      rrb.TimePanel(timeline='step', state='collapsed', play_state='playing'),
      collapse_panels=True,
  )


def _series_paths(robot: _Robot, is_cpg: bool) -> dict[str, list[str]]:
  """The entity path of every scalar series, by the group of them that
  `_Episode` keeps each step (a group's values in the order of its
  paths)."""
  legs = kinematics.LEG_NAMES
  joints = robot.joint_names
  paths = {}
  if is_cpg:
    paths['cpg/x'] = [f'cpg/x/{leg}' for leg in legs]
    paths['cpg/y'] = [f'cpg/y/{leg}' for leg in legs]
    paths['action'] = ['action/turn'] + [f'action/height/{leg}' for leg in legs]
  else:
    paths['action'] = [f'action/{joint}' for joint in joints]
  paths['joints/target'] = [f'joints/{joint}/target' for joint in joints]
  paths['joints/angle'] = [f'joints/{joint}/angle' for joint in joints]
  paths['reward'] = [f'reward/{term}' for term in rewards.TERM_NAMES]
  paths['reward/total'] = ['reward/total']
  paths['attitude'] = [f'attitude/{axis}' for axis in _ATTITUDE]
  paths['velocity'] = [f'velocity/{axis}' for axis in _AXES]
  return paths
