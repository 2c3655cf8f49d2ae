"""One episode recorded for the Rerun viewer: the ground, the robot, the gait.

The robot's shapes come from the compiled model's geoms (a changed MJCF needs
no change here); each body's pose, the feet, the ground contacts and the
scalar series (oscillator outputs, action, joint targets and angles, reward
terms, attitude, velocity) are kept in arrays while the episode runs and sent
as columns at its end through `rerun_log`, so recording costs little
more than the episode. Entity paths:

    world/terrain                       static mesh, around the feet's paths
    world/robot/<body>                  pose per step; geoms static below it
    world/feet/<leg>, world/contacts    points per step; world/foot_paths
    cpg/x/<leg>, cpg/y/<leg>, action/<name>, joints/<joint>/{target,angle},
    reward/<term>, reward/total, attitude/{roll,pitch,yaw}, velocity/{x,y,z}
    camera                              frames (with render=True)
"""

import mujoco
import numpy as np
import rerun as rr

from agents.ars import driver
from agents.ars import policies
from agents.measuring import episodes
from agents.recording import rerun_log
from hexapod_suite import kinematics
from hexapod_suite import rewards

ROBOT = 'world/robot'
RENDER_SIZE = (240, 320)  # Height, width of camera frames.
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
           render_every: int = 5) -> dict:
  """Runs `policy` on terrain `seed` for at most `steps` and logs it all.

  Returns the episode's length, why it ended, its return and each step's
  foot contacts ((steps, 6) bool).
  """
  env = episodes.walk_environment(policy, seed, steps)
  engine = driver.ComposerEngine(env)
  observation = engine.reset([seed])
  physics, task = env.physics, env.task
  model, data = physics.model.ptr, physics.data.ptr
  robot = _Robot(physics, task.walker)
  is_ground = np.zeros(model.ngeom, bool)
  is_ground[[physics.bind(g).element_id for g in task.arena.ground_geoms]] = True
  robot.log_shapes(log, model)

  is_cpg = policy.action_space == 'cpg'
  # Indexing by id arrays copies, so each step's rows stay as they were.
  poses = [(data.xpos[robot.bodies], data.xquat[robot.bodies])]
  feet = [data.xpos[robot.feet]]
  contacts, contact_counts = [], []
  foot_contacts = []  # (6,) per step: each foot down or not.
  rows = []  # One row of every scalar series per step.
  if render:
    _log_frame(log, physics, 0, env.control_timestep())

  class Log(driver.Observer):

    def before_step(self, ids, observations):
      self.cpg = env.cpg_outputs if is_cpg else ()

    def after_step(self, ids, actions, result):
      if not len(ids):
        return
      action = actions[0]
      poses.append((data.xpos[robot.bodies], data.xquat[robot.bodies]))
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
      albedo_factor=[0.45, 0.42, 0.36, 1.0]))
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
  for leg, name in enumerate(kinematics.LEG_NAMES):
    log.send_columns(f'world/feet/{name}', all_steps,
                     rr.Points3D.columns(positions=feet[:, leg]), seconds)
  log.log_static('world/foot_paths', rr.LineStrips3D(
      list(np.swapaxes(feet, 0, 1)), radii=0.002))
  log.send_columns(
      'world/contacts', all_steps[1:],
      rr.Points3D.columns(positions=np.concatenate(contacts)).partition(
          contact_counts), seconds[1:])
  rows = np.array(rows)
  log.send_scalar_columns(all_steps[1:], {
      name: rows[:, column]
      for column, name in enumerate(_series_names(robot, is_cpg))},
                          seconds[1:])
  return {'steps': len(feet) - 1, 'termination': termination,
          'return': float(total[0]),
          'foot_contacts': np.array(foot_contacts).reshape(-1, len(robot.feet))}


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
