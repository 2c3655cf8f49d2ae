"""One episode recorded for the Rerun viewer: the ground, the robot, the gait.

The robot's shapes come from the compiled model's geoms (a changed MJCF needs
no change here); each body's pose, the feet, the ground contacts and the
scalar series (oscillator outputs, action, joint targets and angles, reward
terms, attitude, velocity) are kept in arrays while the episode runs and sent
as columns at its end through `rerun_log`, so recording costs little
more than the episode. Entity paths:

    world/terrain                       static mesh with normals, coloured by height
    world/robot/<body>                  pose per step; geoms static below it
    world/feet/<leg>, world/contacts    points per step, sized for a 12 mm foot
    world/foot_trails/<leg>             the feet again, shown up to the cursor
    world/tracking_camera               the video's camera, which the 3D eye rides
    gait/<leg>                          'stance' / 'swing' changes (foot contact)
    cpg/x/<leg>, cpg/y/<leg>, action/<name>, joints/<joint>/{target,angle},
    reward/<term>, reward/total, attitude/{roll,pitch,yaw}, velocity/{x,y,z}
    camera                              frames (with render=True)

`blueprint` is the layout saved into the file, which `rerun file.rrd` opens.
"""

from typing import Optional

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


def _shape(model: mujoco.MjModel, geom: int):
  """The geom as a Rerun archetype in its own frame, None if not drawable."""
  size, colour = model.geom_size[geom], model.geom_rgba[geom]
  kind = model.geom_type[geom]
  if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
    # Rerun's capsules start at their origin; MuJoCo's are centred.
    return rr.Capsules3D(lengths=[2 * size[1]], radii=[size[0]],
                         translations=[[0, 0, -size[1]]], colors=[colour])
  if kind == mujoco.mjtGeom.mjGEOM_CYLINDER:
    return rr.Cylinders3D(lengths=[2 * size[1]], radii=[size[0]],
                          colors=[colour], fill_mode='solid')
  if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
    return rr.Ellipsoids3D(half_sizes=[[size[0]] * 3], colors=[colour],
                           fill_mode='solid')
  if kind == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
    return rr.Ellipsoids3D(half_sizes=[size], colors=[colour],
                           fill_mode='solid')
  if kind == mujoco.mjtGeom.mjGEOM_BOX:
    return rr.Boxes3D(half_sizes=[size], colors=[colour], fill_mode='solid')
  if kind == mujoco.mjtGeom.mjGEOM_MESH:
    mesh = model.geom_dataid[geom]
    start, count = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
    face, faces = model.mesh_faceadr[mesh], model.mesh_facenum[mesh]
    return rr.Mesh3D(vertex_positions=model.mesh_vert[start:start + count],
                     triangle_indices=model.mesh_face[face:face + faces],
                     albedo_factor=colour)
  return None


class _Robot:
  """Model ids of the walker's bodies, geoms, joints and feet."""

  def __init__(self, physics, walker):
    model = physics.model.ptr
    root = physics.bind(walker.root_body).element_id
    self.bodies = np.array([b for b in range(model.nbody)
                            if b == root or _descends(model, b, root)])
    self.body_names = [model.body(b).name.split('/')[-1]
                       for b in self.bodies]
    self.geoms = np.flatnonzero(np.isin(model.geom_bodyid, self.bodies))
    self.feet = np.array([physics.bind(f).element_id for f in walker.feet])
    # In actuator order, beside the joint targets.
    self.qpos = np.array(physics.bind(walker.servo_joints).qposadr)
    self.joint_names = [j.name for j in walker.servo_joints]

  def log_shapes(self, log: rerun_log.RunLog, model: mujoco.MjModel) -> None:
    for body, name in zip(self.bodies, self.body_names):
      for geom in self.geoms[model.geom_bodyid[self.geoms] == body]:
        shape = _shape(model, geom)
        if shape is None:
          continue
        path = f'{ROBOT}/{name}/geom{geom}'
        log.log_static(path, rr.Transform3D(
            translation=model.geom_pos[geom],
            quaternion=_xyzw(model.geom_quat[geom])))
        log.log_static(f'{path}/shape', shape)


def _descends(model, body: int, root: int) -> bool:
  while body != 0:
    body = model.body_parentid[body]
    if body == root:
      return True
  return False


def record(policy: policies.LinearPolicy, seed: int, steps: int,
           log: rerun_log.RunLog, render: bool = False,
           render_every: int = 5, video=None, video_every: int = 1,
           video_size: tuple[int, int] = VIDEO_SIZE,
           difficulty: Optional[float] = None) -> dict:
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
  physics, task = env.physics, env.task
  model, data = physics.model.ptr, physics.data.ptr
  robot = _Robot(physics, task.walker)
  is_ground = np.zeros(model.ngeom, bool)
  is_ground[[physics.bind(g).element_id for g in task.arena.ground_geoms]] = True
  robot.log_shapes(log, model)

  is_cpg = policy.action_space == 'cpg'
  # Indexing by id arrays copies, so each step's rows stay as they were.
  poses = [(data.xpos[robot.bodies], data.xquat[robot.bodies])]
  camera = physics.model.name2id(RENDER_CAMERA, 'camera')
  cameras = [(data.cam_xpos[camera].copy(), data.cam_xmat[camera].copy())]
  feet = [data.xpos[robot.feet]]
  contacts, contact_counts = [], []
  foot_contacts = []  # (6,) per step: each foot down or not.
  rows = []  # One row of every scalar series per step.
  if render:
    _log_frame(log, physics, 0, env.control_timestep())
  if video is not None:
    video(physics.render(*video_size, camera_id=RENDER_CAMERA))

  class Log(driver.Observer):

    def before_step(self, ids, observations):
      self.cpg = env.cpg_outputs if is_cpg else ()

    def after_step(self, ids, actions, result):
      if not len(ids):
        return
      action = actions[0]
      poses.append((data.xpos[robot.bodies], data.xquat[robot.bodies]))
      cameras.append((data.cam_xpos[camera].copy(),
                      data.cam_xmat[camera].copy()))
      feet.append(data.xpos[robot.feet])
      contact = data.contact
      touching = contact.pos[is_ground[contact.geom1]
                             | is_ground[contact.geom2]]
      contacts.append(touching)
      contact_counts.append(len(touching))
      seen = result.observation
      foot_contacts.append(seen['walker/foot_contacts'][0] > 0)
      rows.append(np.concatenate([
          *self.cpg, action, env.joint_targets if is_cpg else action,
          data.qpos[robot.qpos],
          [result.terms[name][0] for name in rewards.TERM_NAMES],
          result.reward, seen['walker/attitude'][0],
          seen['walker/linear_velocity'][0]]))
      if render and (len(feet) - 1) % render_every == 0:
        _log_frame(log, physics, len(feet) - 1, env.control_timestep())
      if video is not None and (len(feet) - 1) % video_every == 0:
        video(physics.render(*video_size, camera_id=RENDER_CAMERA))

  total, _ = driver.walk(engine, policy, [policy.weights], observation,
                         max_steps=steps, observer=Log())
  termination = task.termination_reason or 'step budget'
  feet = np.array(feet)
  path = feet.reshape(-1, 3)
  vertices, triangles = task.arena.surface_mesh(bounds=(
      path[:, 0].min() - TERRAIN_MARGIN, path[:, 0].max() + TERRAIN_MARGIN,
      path[:, 1].min() - TERRAIN_MARGIN, path[:, 1].max() + TERRAIN_MARGIN))
  log.log_static('world/terrain', rr.Mesh3D(
      vertex_positions=vertices, triangle_indices=triangles,
      vertex_normals=vertex_normals(vertices, triangles),
      vertex_colors=height_colours(vertices[:, 2])))
  env.close()

  dt = policy.control_timestep
  all_steps = np.arange(len(feet))
  seconds = all_steps * dt
  translations = np.array([p for p, _ in poses])
  quaternions = _xyzw(np.array([q for _, q in poses]))
  for index, name in enumerate(robot.body_names):
    log.send_columns(f'{ROBOT}/{name}', all_steps, rr.Transform3D.columns(
        translation=translations[:, index],
        quaternion=quaternions[:, index]), seconds)
  # The video's camera, which the 3D view's eye rides (MuJoCo's cameras
  # look along -z with +y up: RUB).
  log.log_static(TRACKING_CAMERA, rr.Pinhole(
      fov_y=np.radians(model.cam_fovy[camera]),
      aspect_ratio=VIDEO_SIZE[1] / VIDEO_SIZE[0],
      camera_xyz=rr.ViewCoordinates.RUB, image_plane_distance=0.05,
      color=(0, 0, 0, 0), line_width=0.0))  # An eye, not a drawn frustum.
  log.send_columns(TRACKING_CAMERA, all_steps, rr.Transform3D.columns(
      translation=np.array([p for p, _ in cameras]),
      mat3x3=np.array([m.reshape(3, 3) for _, m in cameras])), seconds)
  for leg, name in enumerate(kinematics.LEG_NAMES):
    log.send_columns(f'world/feet/{name}', all_steps, rr.Points3D.columns(
        positions=feet[:, leg], radii=np.full(len(feet), FOOT_RADIUS)),
                     seconds)
    # The same points, which the blueprint shows from the start up to the
    # time cursor: paths that grow as the episode plays.
    log.send_columns(f'{FOOT_TRAILS}/{name}', all_steps, rr.Points3D.columns(
        positions=feet[:, leg], radii=np.full(len(feet), TRAIL_RADIUS)),
                     seconds)
  log.send_columns(
      'world/contacts', all_steps[1:],
      rr.Points3D.columns(
          positions=np.concatenate(contacts),
          radii=np.full(sum(contact_counts), CONTACT_RADIUS),
          colors=np.tile(CONTACT_COLOUR, (sum(contact_counts), 1))).partition(
              contact_counts), seconds[1:])
  stance = np.array(foot_contacts)
  for leg, name in enumerate(kinematics.LEG_NAMES):
    changes = np.flatnonzero(np.diff(np.concatenate(
        [[-1], stance[:, leg].astype(int)])))
    log.send_columns(f'gait/{name}', all_steps[1:][changes],
                     rr.StateChange.columns(state=np.where(
                         stance[changes, leg], 'stance', 'swing')),
                     seconds[1:][changes])
  rows = np.array(rows)
  log.send_scalar_columns(all_steps[1:], {
      name: rows[:, column]
      for column, name in enumerate(_series_names(robot, is_cpg))},
                          seconds[1:])
  return {'steps': len(feet) - 1, 'termination': termination,
          'return': float(total[0]),
          'foot_contacts': np.array(foot_contacts).reshape(-1, len(robot.feet))}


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


def scene_view(root: str = '', name: str = 'Robot on the terrain'
               ) -> rrb.Spatial3DView:
  """The 3D view of an episode recorded under `root` ('' or 'a/b/'): the
  eye starts behind the robot and rides the tracking camera (the video's,
  which follows the robot's centre of mass); each foot's trail
  shows from the start to the time cursor on either timeline."""
  from_start = rrb.VisibleTimeRanges([rrb.VisibleTimeRange(
      timeline, start=rrb.TimeRangeBoundary.infinite(),
      end=rrb.TimeRangeBoundary.cursor_relative())
                                      for timeline in ('step', 'time')])
  return rrb.Spatial3DView(
      origin=f'{root}world', name=name,
      eye_controls=rrb.EyeControls3D(
          position=EYE_POSITION, look_target=EYE_TARGET, eye_up=(0, 0, 1),
          tracking_entity=f'{root}{TRACKING_CAMERA}'),
      overrides={f'{root}{FOOT_TRAILS}/{leg}': [from_start]
                 for leg in kinematics.LEG_NAMES})


def blueprint(policy: policies.LinearPolicy) -> rrb.Blueprint:
  """The recording's layout: the 3D scene following the robot beside the
  series, grouped by meaning."""
  legs = kinematics.LEG_NAMES
  series = []
  if policy.action_space == 'cpg':
    series.append(rrb.TimeSeriesView(origin='cpg',
                                     name='CPG outputs x, y of the six legs'))
  series.append(rrb.StateTimelineView(
      origin='gait', name='Gait diagram: stance or swing per leg'))
  series += [rrb.TimeSeriesView(
      origin='joints',
      name=f'{leg.replace("_", " ")} leg: joint targets, angles',
      contents=[f'$origin/{leg}_{joint}/**'
                for joint in kinematics.JOINT_NAMES]) for leg in legs]
  series += [
      rrb.TimeSeriesView(origin='reward',
                         name='Reward terms and their weighted sum'),
      rrb.TimeSeriesView(origin='attitude', name='Roll, pitch and yaw'),
      rrb.TimeSeriesView(origin='velocity', name='Body velocity'),
      rrb.TimeSeriesView(origin='action', name='Action'),
  ]
  return rrb.Blueprint(
      rrb.Horizontal(scene_view(), rrb.Grid(*series), column_shares=[2, 3]),
      rrb.TimePanel(timeline='step', state='collapsed', play_state='playing'),
      collapse_panels=True)


def _log_frame(log: rerun_log.RunLog, physics, step: int,
               timestep: float) -> None:
  log.log_at(step, step * timestep, 'camera', rr.Image(
      physics.render(*RENDER_SIZE, camera_id=RENDER_CAMERA)))


def _series_names(robot: _Robot, is_cpg: bool) -> list[str]:
  """The scalar series, in the order `record` fills them each step."""
  legs = kinematics.LEG_NAMES
  names = []
  if is_cpg:
    names += [f'cpg/x/{leg}' for leg in legs] + [f'cpg/y/{leg}' for leg in legs]
    names += ['action/turn'] + [f'action/height/{leg}' for leg in legs]
  else:
    names += [f'action/{joint}' for joint in robot.joint_names]
  names += [f'joints/{joint}/target' for joint in robot.joint_names]
  names += [f'joints/{joint}/angle' for joint in robot.joint_names]
  names += [f'reward/{term}' for term in rewards.TERM_NAMES] + ['reward/total']
  names += [f'attitude/{axis}' for axis in _ATTITUDE]
  names += [f'velocity/{axis}' for axis in _AXES]
  return names
