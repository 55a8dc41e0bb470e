"""One rig file per run: an overlay given as ``rig_config`` reaches every node and the log.

sim_node and a standalone magnet_driver run as a user runs them (subprocesses, real DDS); the
log is read with the mcap library.
"""

import json
import math
import subprocess

from mcap.reader import make_reader
import node_procs as procs
import pytest
from rclpy.serialization import deserialize_message
from ros_domains import reserve_domain
from sensor_msgs.msg import PointCloud2
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import MarkerArray
import yaml

from clot_ros.camera.config import default_camera_config
from clot_ros.physics.config import default_config_path, load_rig_config
from clot_ros.ros.messages import from_point_cloud

pytestmark = pytest.mark.ros

DOMAIN = reserve_domain()
MAGNET_DISTANCE_M = 0.05  # shipped: the calibrated 0.0667 m
TAIL_PITCH_FACTOR = 0.5  # the overlay's tail pitch: half the shipped one
CLOT_SHIFT_M = 1.5e-3  # the overlay moves the clot (and so the camera's ROI) along x


def _overlay(tmp_path):
    shipped = load_rig_config()
    path = tmp_path / 'my_rig.yaml'
    path.write_text(yaml.safe_dump({
        'extends': str(default_config_path()),
        'magnets': {'distance_m': MAGNET_DISTANCE_M},
        'robot': {'tail_pitch_m': shipped.robot.tail_pitch_m * TAIL_PITCH_FACTOR},
        'clot': {'front_x_m': shipped.clot.front_x_m + CLOT_SHIFT_M},
    }))
    return path


def _ros_args(*params: str) -> list[str]:
    args = ['--ros-args']
    for param in params:
        args += ['-p', param]
    return args


TYPES = {'/rig/markers': MarkerArray,
         '/clot/shape': PointCloud2, '/tf_static': TFMessage}


def _log(path):
    """Return (metadata by record name, messages of the TYPES topics) of an MCAP log."""
    with open(path, 'rb') as stream:
        reader = make_reader(stream)
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
        messages: dict[str, list] = {topic: [] for topic in TYPES}
        for _, channel, message in reader.iter_messages(topics=list(TYPES)):
            messages[channel.topic].append(
                deserialize_message(message.data, TYPES[channel.topic]))
    return metadata, messages


def test_an_overlay_reaches_every_node_and_the_log(tmp_path):
    procs.require_built_package()
    overlay = _overlay(tmp_path)
    rig = load_rig_config(overlay)
    result = procs.run(procs.ros2() + ['run', 'clot_ros', 'sim_node'] + _ros_args(
        f'rig_config:={overlay}', 'duration_s:=3.0', 'real_time_factor:=1.0',
        f'output_dir:={tmp_path}'), DOMAIN, timeout_s=300.0)
    assert result.returncode == 0, result.stderr[-3000:]
    log_path = result.stdout.strip().splitlines()[-1].rsplit('log ', 1)[1]
    metadata, messages = _log(log_path)
    first = {topic: found[0] for topic, found in messages.items() if found}

    # The log's metadata: the resolved model and every rig-model node's rig_config.
    assert metadata['rig']['rig_config'] == str(overlay)
    assert json.loads(metadata['rig']['magnets'])['distance_m'] == MAGNET_DISTANCE_M
    assert json.loads(metadata['rig']['robot'])['tail_pitch_m'] == rig.robot.tail_pitch_m
    parameters = {node: json.loads(values) for node, values in metadata['parameters'].items()}
    for node in ('/sim_node', '/magnet_driver', '/robot_sim', '/virtual_camera', '/recorder'):
        assert parameters[node]['rig_config'] == str(overlay), node
    for node in ('/magnet_driver', '/robot_sim'):  # the default comes from the overlay
        assert parameters[node]['magnet_distance_m'] == MAGNET_DISTANCE_M, node

    # robot_sim: the magnets' frames on /tf_static sit at the overlay's distance; the tail's
    # line strip in /rig/markers has the overlay's number of turns.
    magnets = [abs(t.transform.translation.y) for m in messages['/tf_static']
               for t in m.transforms if t.child_frame_id.endswith('_base')]
    assert magnets == [pytest.approx(MAGNET_DISTANCE_M)] * 2, messages['/tf_static']
    turns = rig.robot.tail_length_m / rig.robot.tail_pitch_m
    strips = [m for m in first['/rig/markers'].markers
              if len(m.points) == max(2, math.ceil(24 * turns))]
    assert strips, [len(m.points) for m in first['/rig/markers'].markers]

    # virtual_camera: its ROI is placed on the overlay's clot (the side view's optical frame
    # looks at the ROI's centre).
    shape = from_point_cloud(first['/clot/shape'])
    camera = default_camera_config()
    centre_x_m = (shape.x_back_m + camera.rear_margin_m
                  - 0.5 * camera.width_px * camera.pixel_size_m)
    transforms = [t for m in messages['/tf_static'] for t in m.transforms
                  if t.child_frame_id == 'camera_side_optical']
    assert transforms, messages['/tf_static']
    assert transforms[0].transform.translation.x == pytest.approx(centre_x_m, abs=1e-9)
    assert shape.x_back_m == pytest.approx(
        rig.clot.front_x_m + rig.clot.length_m, abs=1e-6) or shape.x_back_m == pytest.approx(
        rig.clot.front_x_m - rig.clot.length_m, abs=1e-6)


def test_a_standalone_node_takes_its_rig_file(tmp_path):
    procs.require_built_package()
    overlay = _overlay(tmp_path)
    err = tmp_path / 'stderr.txt'
    with open(err, 'w') as stderr:
        proc = subprocess.Popen(
            procs.ros2() + ['run', 'clot_ros', 'magnet_driver'] + _ros_args(
                f'rig_config:={overlay}'),
            env=procs.env(DOMAIN), stdout=subprocess.DEVNULL, stderr=stderr)
        try:
            got = None
            for _ in range(20):  # until discovered (a busy machine)
                got = procs.run(procs.ros2() + ['param', 'get', '/magnet_driver',
                                                'magnet_distance_m', '--hide-type'],
                                DOMAIN, timeout_s=120.0)
                if got.returncode == 0:
                    break
                assert proc.poll() is None, err.read_text()[-3000:]
            assert got is not None and got.returncode == 0, got.stderr
            assert float(got.stdout.strip()) == MAGNET_DISTANCE_M
        finally:
            proc.terminate()
            procs.kill_if_running(proc)


def test_a_bad_rig_file_is_one_line_and_exit_2(tmp_path):
    procs.require_built_package()
    bad = tmp_path / 'bad_rig.yaml'
    bad.write_text('extends: no_such_base.yaml\n')
    result = procs.run(procs.ros2() + ['run', 'clot_ros', 'sim_node'] + _ros_args(
        f'rig_config:={bad}', 'duration_s:=1.0', f'output_dir:={tmp_path}'),
        DOMAIN, timeout_s=120.0)
    assert result.returncode == 2, result.stderr[-3000:]
    assert 'Traceback' not in result.stderr
    assert 'no_such_base.yaml' in result.stderr
