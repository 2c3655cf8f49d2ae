"""Recorded episodes (agents.record) read back from the .rrd."""

import os
import subprocess
import sys

import file_size_limit
import numpy as np
import pytest

from agents.measuring import speed
from agents.recording import recorder
from agents.recording import rerun_log
from hexapod_suite import kinematics
from hexapod_suite import rewards
from hexapod_suite import suite

_STEPS = 60


def _run(module, *flags, env=None):
  return subprocess.run(
      [sys.executable, '-m', module, *flags],
      capture_output=True,
      text=True,
      timeout=300,
      env=env or dict(os.environ, MUJOCO_GL='egl'),
  )


def _rows(path, entity_path):
  columns = rerun_log.read_columns(path, entity_path)
  return len(columns.get('step', ()))


@pytest.fixture(scope='module')
def rl_cpg_recording(tmp_path_factory):
  path = str(tmp_path_factory.mktemp('record') / 'episode.rrd')
  result = _run(
      'agents.record',
      '--controller=rl_cpg',
      f'--steps={_STEPS}',
      '--seed=4',
      f'--output={path}',
  )
  assert result.returncode == 0, result.stderr
  return path


def test_the_recording_verifies(rl_cpg_recording):
  rerun = os.path.join(os.path.dirname(sys.executable), 'rerun')
  verify = subprocess.run(
      [rerun, 'rrd', 'verify', rl_cpg_recording],
      capture_output=True,
      text=True,
      timeout=120,
  )
  assert verify.returncode == 0, verify.stderr
  # No temporary file is left beside it.
  assert os.listdir(os.path.dirname(rl_cpg_recording)) == [
      os.path.basename(rl_cpg_recording)
  ]


def test_the_recording_holds_every_series_step_by_step(rl_cpg_recording):
  series = rerun_log.read_scalars(rl_cpg_recording, timeline='step')
  expected = (
      [f'cpg/{axis}/{leg}' for axis in 'xy' for leg in kinematics.LEG_NAMES]
      + ['action/turn']
      + [f'action/height/{leg}' for leg in kinematics.LEG_NAMES]
      + [f'reward/{term}' for term in rewards.TERM_NAMES]
      + [
          'reward/total',
          'attitude/roll',
          'attitude/pitch',
          'attitude/yaw',
          'velocity/x',
          'velocity/y',
          'velocity/z',
      ]
  )
  for name in expected:
    steps, _ = series[name]
    np.testing.assert_array_equal(steps, np.arange(1, _STEPS + 1))
  joints = sorted(name for name in series if name.startswith('joints/'))
  assert len(joints) == 2 * 18
  # The servos follow the targets: angles near targets, oscillators bounded.
  for name in joints[:6]:
    if name.endswith('/angle'):
      target = series[name.replace('/angle', '/target')][1]
      assert np.mean(np.abs(series[name][1][10:] - target[10:])) < 0.2
  assert np.all(np.abs(series['cpg/x/right_front'][1]) <= 1.2)


def test_the_robot_moves_with_the_simulation(rl_cpg_recording):
  torso = rerun_log.read_columns(rl_cpg_recording, 'world/robot/torso')
  np.testing.assert_array_equal(torso['step'], np.arange(_STEPS + 1))
  path = np.array([row[0] for row in torso['Transform3D:translation']])
  assert path[-1, 1] - path[0, 1] > 0.02  # It walked forward (+y).
  assert np.all(path[:, 2] > 0.07)  # Above the low-body limit.
  for leg in kinematics.LEG_NAMES:
    assert _rows(rl_cpg_recording, f'world/feet/{leg}') == _STEPS + 1
  contacts = rerun_log.read_columns(rl_cpg_recording, 'world/contacts')
  assert len(contacts['step']) == _STEPS
  counts = [len(points) for points in contacts['Points3D:positions']]
  assert 3 <= np.median(counts) <= 12  # A tripod or more on the ground.


def test_shapes_and_terrain_come_from_the_model(rl_cpg_recording):
  static = rerun_log.static_entity_paths(rl_cpg_recording)
  assert 'world/terrain' in static and 'world/foot_paths' not in static
  shapes = {path for path in static if path.endswith('/shape')}
  # One shape per geom of the walker's MJCF (torso; coxa, femur, tibia, foot).
  walker = suite.load('hexapod', 'flat_walk').task.walker
  assert len(shapes) == len(walker.mjcf_model.find_all('geom')) == 25
  moving = {path.rsplit('/', 2)[0] for path in shapes}
  for body in moving:
    assert _rows(rl_cpg_recording, body) == _STEPS + 1


def test_a_joint_space_recording_with_camera_frames(tmp_path):
  path = str(tmp_path / 'rl.rrd')
  result = _run(
      'agents.record',
      '--controller=rl',
      '--steps=20',
      '--render',
      '--render_every=5',
      f'--output={path}',
  )
  assert result.returncode == 0, result.stderr
  series = rerun_log.read_scalars(path, timeline='step')
  assert 'cpg/x/right_front' not in series
  assert sum(name.startswith('action/') for name in series) == 18
  frames = rerun_log.read_columns(path, 'camera')
  np.testing.assert_array_equal(frames['step'], [0, 5, 10, 15, 20])


@pytest.mark.parametrize('case', ['unknown controller', 'unwritable output'])
def test_bad_input_fails_clearly_and_leaves_no_file(tmp_path, case):
  blocker = tmp_path / 'a_file'
  blocker.write_text('not a directory')
  output = (
      tmp_path / 'episode.rrd'
      if case == 'unknown controller'
      else blocker / 'episode.rrd'
  )
  flags = {'unknown controller': ['--controller=ppo'], 'unwritable output': []}[
      case
  ]
  result = _run('agents.record', *flags, '--steps=10', f'--output={output}')
  assert result.returncode != 0
  assert (
      '--controller' if case == 'unknown controller' else '--output'
  ) in result.stderr
  assert 'Traceback' not in result.stderr
  assert sorted(os.listdir(tmp_path)) == ['a_file']


def test_a_recording_past_a_file_size_limit_is_one_line(tmp_path):
  output = tmp_path / 'episode.rrd'
  output.write_text('an earlier recording')
  result = file_size_limit.run_module(
      'agents.record', ['--steps=200', f'--output={output}'], limit_bytes=50_000
  )
  assert result.returncode == 1, result.stderr
  assert 'Traceback' not in result.stderr
  assert result.stderr.strip().splitlines()[-1] == (
      f"agents.record: Cannot write '{output}': File too large. What was at "
      '--output, --video and --gait_diagram is as it was.'
  )
  assert os.listdir(tmp_path) == ['episode.rrd']
  assert output.read_text() == 'an earlier recording'


def test_the_recording_benchmark_reports_its_figures():
  figures = speed.recording_overhead('cpg', 'flat_walk', steps=20, repeats=1)
  assert figures['recorded_episode_s'] > 0
  assert figures['unrecorded_episode_s'] > 0
  assert figures['recording_overhead'] == pytest.approx(
      figures['recorded_episode_s'] / figures['unrecorded_episode_s']
  )


def test_a_gait_schedule_shows_in_the_recorded_cpg_outputs(tmp_path):
  path = str(tmp_path / 'switch.rrd')
  result = _run(
      'agents.record',
      '--controller=cpg',
      '--task=flat_walk',
      '--steps=800',
      '--gait_schedule=2:wave',
      f'--output={path}',
  )
  assert result.returncode == 0, result.stderr
  series = rerun_log.read_scalars(path, timeline='step')
  y = np.stack(
      [series[f'cpg/y/{leg}'][1] for leg in kinematics.LEG_NAMES], axis=1
  )
  legs_in_swing = (y < 0).sum(axis=1)
  # The tripod swings three legs at a time; the wave, once placed, one.
  assert set(legs_in_swing[:190]) <= {0, 3, 6} and 3 in legs_in_swing[:190]
  assert legs_in_swing[600:].max() <= 2
  bad = _run(
      'agents.record',
      '--controller=cpg',
      '--steps=10',
      '--gait_schedule=2:gallop',
      f'--output={path}',
  )
  assert bad.returncode != 0 and "Unknown gait 'gallop'" in bad.stderr
  assert 'Traceback' not in bad.stderr


def test_record_writes_the_gait_diagram(tmp_path):
  diagram = tmp_path / 'gait.png'
  result = _run(
      'agents.record',
      '--controller=cpg',
      '--task=flat_walk',
      '--steps=300',
      f'--output={tmp_path / "e.rrd"}',
      f'--gait_diagram={diagram}',
  )
  assert result.returncode == 0, result.stderr
  assert diagram.stat().st_size > 10_000
  assert sorted(os.listdir(tmp_path)) == ['e.rrd', 'gait.png']


def test_the_recording_opens_on_its_blueprint(rl_cpg_recording):
  views = {
      (kind, name) for kind, name, _ in rerun_log.read_views(rl_cpg_recording)
  }
  assert ('3D', 'Robot on the terrain') in views
  assert ('StateTimeline', 'Gait diagram: stance or swing per leg') in views
  for name in (
      'CPG outputs x, y of the six legs',
      'Reward terms and their weighted sum',
      'Roll, pitch and yaw',
      'Body velocity',
      'Action',
  ):
    assert ('TimeSeries', name) in views
  assert {
      name for kind, name in views if name.endswith('joint targets, angles')
  } == {
      f'{leg.replace("_", " ")} leg: joint targets, angles'
      for leg in kinematics.LEG_NAMES
  }
  blueprint = rerun_log.read_blueprint(rl_cpg_recording)
  (eye,) = [
      c for path, c in blueprint.items() if path.endswith('/EyeControls3D')
  ]
  assert eye['EyeControls3D:tracking_entity'] == [recorder.TRACKING_CAMERA]
  # The eye rides the video's camera, which follows the robot.
  camera = rerun_log.read_columns(rl_cpg_recording, recorder.TRACKING_CAMERA)
  torso = rerun_log.read_columns(rl_cpg_recording, 'world/robot/torso')
  eye_path, torso_path = (
      np.array([row[0] for row in columns['Transform3D:translation']])
      for columns in (camera, torso)
  )
  assert len(eye_path) == _STEPS + 1
  np.testing.assert_allclose(
      eye_path[-1] - eye_path[0], torso_path[-1] - torso_path[0], atol=0.02
  )
  assert eye_path[0, 1] < torso_path[0, 1] - 0.5  # Behind it (-y).
  for leg in kinematics.LEG_NAMES:
    # Each trail (not only their parent) shows from the start to the cursor.
    (ranges,) = [
        c['VisibleTimeRanges:ranges']
        for path, c in blueprint.items()
        if path.endswith(f'/overrides/world/foot_trails/{leg}/' 'visualizers')
    ]
    assert {r['timeline']: r['range'] for r in ranges} == {
        timeline: {'start': None, 'end': 0} for timeline in ('step', 'time')
    }


def test_the_terrain_is_shaded_and_the_foot_paths_grow(rl_cpg_recording):
  terrain = rerun_log.read_static(rl_cpg_recording, 'world/terrain')
  positions = np.array(terrain['Mesh3D:vertex_positions'])
  normals = np.array(terrain['Mesh3D:vertex_normals'])
  assert normals.shape == positions.shape
  np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-6)
  assert (normals[:, 2] > 0).all()  # Up, out of the ground.
  colours = terrain['Mesh3D:vertex_colors']
  assert len(colours) == len(positions) and len(set(colours)) > 10
  for leg in kinematics.LEG_NAMES:
    assert _rows(rl_cpg_recording, f'world/foot_trails/{leg}') == _STEPS + 1
    states = rerun_log.read_columns(rl_cpg_recording, f'gait/{leg}')
    assert set(np.concatenate(states['StateChange:state'])) == {
        'stance',
        'swing',
    }


@pytest.mark.slow  # Renders and encodes a video.
def test_video_writes_a_playable_file_of_every_other_step(tmp_path):
  pytest.importorskip('imageio_ffmpeg')
  from agents.recording import video  # noqa: PLC0415

  path = tmp_path / 'episode.mp4'
  result = _run(
      'agents.record',
      '--controller=cpg',
      '--steps=40',
      f'--output={tmp_path / "e.rrd"}',
      f'--video={path}',
  )
  assert result.returncode == 0, result.stderr
  assert video.count_frames(str(path)) == (21, 50.0)  # Steps 0, 2, ..., 40.
  assert sorted(os.listdir(tmp_path)) == ['e.rrd', 'episode.mp4']
  bad = _run(
      'agents.record',
      '--steps=4',
      '--video_fps=30',
      f'--output={tmp_path / "f.rrd"}',
      f'--video={tmp_path / "f.mp4"}',
  )
  assert bad.returncode != 0 and 'does not divide' in bad.stderr


def test_a_damaged_leg_is_coloured_from_its_strike_and_the_reflex_logged(
    tmp_path,
):
  path = str(tmp_path / 'damaged.rrd')
  result = _run(
      'agents.record',
      '--controller=cpg',
      '--steps=100',
      '--seed=2',
      '--damage=[{"leg": "right_middle", "kind": "passive", "at": 0.3}, '
      '{"leg": "left_front", "kind": "passive", "at": 0.6}]',
      '--damage_reflex',
      f'--output={path}',
  )
  assert result.returncode == 0, result.stderr
  events = rerun_log.read_columns(path, recorder.REFLEX_EVENTS)
  steps = list(events['step'])
  texts = [str(t[0]) for t in events['TextLog:text']]
  assert steps[0] == 30 and 'right_middle passive' in texts[0]
  # Found 0.1 s later, on its own senses: the five-leg gait without it.
  assert steps[1] == 40 and texts[1].endswith('gait without_right_middle')
  # The second, and the four-leg gait without both.
  assert steps[2] == 60 and 'left_front passive' in texts[2]
  assert steps[3] == 70 and texts[3].endswith(
      'gait without_left_front_and_right_middle'
  )
  rr = pytest.importorskip('rerun')
  overlays = {
      chunk.entity_path.lstrip('/')
      for chunk in rr.chunk.RrdReader(path).stream()
      if chunk.entity_path.endswith('/damage')
  }
  assert overlays and all(
      'right_middle' in entity or 'left_front' in entity for entity in overlays
  )
  for entity in overlays:
    struck = 30 if 'right_middle' in entity else 60
    assert list(rerun_log.read_columns(path, entity)['step']) == [struck]
  bad = _run(
      'agents.record', '--controller=cpg', '--damage={"leg"', '--steps=5'
  )
  assert bad.returncode != 0 and '--damage' in bad.stderr
