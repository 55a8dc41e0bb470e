"""TF on real DDS: /tf, /tf_static, /robot_description, optical frames, a recorded /tf.

/tf against /robot/pose, latched /tf_static and /robot_description for a late subscriber, the
cameras' optical frames against their CameraInfo, /tf in a recorded log read by rosbags and
mcap_ros2.

tf2_msgs comes from `make build` on a pip-only machine (interfaces/tf2_msgs); these tests fail
where it is missing, since the rig then publishes no TF.
"""

import asyncio
import json
from pathlib import Path
import re
import struct
import time

from geometry_msgs.msg import PoseStamped, WrenchStamped
from mcap.reader import make_reader
from mcap_ros2._dynamic import generate_dynamic
from mcap_ros2.decoder import DecoderFactory
import node_procs as procs
import numpy as np
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy
from ros_domains import reserve_domain
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import CameraInfo, PointCloud2
from std_msgs.msg import String
from urdf_parser_py.urdf import URDF
import websockets

from clot_ros.camera.config import default_camera_config
from clot_ros.camera.render import roi_left_for_clot, view_geometries
from clot_ros.log import msgdefs
from clot_ros.log.qos_yaml import replay_qos
from clot_ros.log.reader import LogReader
from clot_ros.nodes.foxglove_bridge_node import FoxgloveBridgeNode
from clot_ros.nodes.robot_sim_node import RobotSimNode
from clot_ros.nodes.virtual_camera_node import VirtualCameraNode
from clot_ros.physics.config import load_rig_config
from clot_ros.physics.simulation import RigInputs, RigSimulation
from clot_ros.rig import frames
from clot_ros.rig.lockstep import TICK_PERIOD_S
from clot_ros.ros import qos, topics
from clot_ros.ros.messages import from_point_cloud
from clot_ros.ros.tf import (
    TF_STATIC_LISTENER_QOS,
    from_transform_stamped,
    tf_message_class,
)

pytestmark = pytest.mark.ros

DOMAIN_TF = reserve_domain()
DOMAIN_CAMERA = reserve_domain()
DOMAIN_LOG = reserve_domain()
DOMAIN_FOXGLOVE = reserve_domain()
# tf2_msgs/msg/TFMessage's RIHS01 hash in ROS 2 Jazzy: rosidl's golden hash of geometry2's
# definition, also what rosbags' own ROS2_JAZZY type store computes (checked below).
UPSTREAM_TF_HASH = 'RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087'


def TFMessage():  # noqa: N802 - the class, or a clear failure
    cls = tf_message_class()
    if cls is None:
        pytest.fail('tf2_msgs is not importable: run make build and source install/setup.bash')
    return cls


def _ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


class Tap(Node):
    def __init__(self, context, name='test_tf_tap', static=True) -> None:
        super().__init__(name, context=context)
        self.poses, self.tf, self.static, self.descriptions = [], [], [], []
        self.wrenches = []
        self.create_subscription(PoseStamped, topics.ROBOT_POSE, self.poses.append,
                                 qos.STATE_QOS)
        self.create_subscription(TFMessage(), topics.TF, self.tf.append, qos.TF_QOS)
        self.create_subscription(WrenchStamped, topics.ROBOT_MAGNETIC_WRENCH,
                                 self.wrenches.append, qos.STATE_QOS)
        if static:
            self.create_subscription(TFMessage(), topics.TF_STATIC, self.static.append,
                                     TF_STATIC_LISTENER_QOS)
            self.create_subscription(String, topics.ROBOT_DESCRIPTION, self.descriptions.append,
                                     qos.LATCHED_QOS)


def _static_transforms(messages) -> dict[str, frames.FrameTransform]:
    """Return child frame -> transform of the latest /tf_static message of each publisher."""
    return {t.child_frame_id: from_transform_stamped(t) for m in messages for t in m.transforms}


def test_tf_is_the_pose_and_the_static_frames_reach_a_late_subscriber(rig_factory):
    rig = rig_factory(DOMAIN_TF)
    tap = rig.add(Tap(rig.context, static=False))
    robot = rig.add(RobotSimNode(autostart=False, context=rig.context, parameter_overrides=[
        Parameter('real_time_factor', value=0.0), Parameter('duration_s', value=1.0),
        Parameter('seed', value=2)]))
    robot.start()
    assert rig.spin_until(lambda: robot.finished, 60.0)
    assert rig.spin_until(lambda: min(len(tap.tf), len(tap.poses), len(tap.wrenches))
                          >= robot.tick + 1, 10.0)
    assert len(tap.tf) == len(tap.poses) == robot.tick + 1 == 51
    for tf, pose in zip(tap.tf, tap.poses, strict=True):
        (t,) = tf.transforms
        assert (t.header.frame_id, t.child_frame_id) == ('catheter', 'robot')
        assert t.header.stamp == pose.header.stamp
        p, q = pose.pose.position, pose.pose.orientation
        tr, rot = t.transform.translation, t.transform.rotation
        assert (tr.x, tr.y, tr.z, rot.x, rot.y, rot.z, rot.w) == \
            (p.x, p.y, p.z, q.x, q.y, q.z, q.w)
    # The graph advertises upstream's type hash: real ROS tools accept these messages.
    (info,) = tap.get_publishers_info_by_topic(topics.TF)
    assert str(info.topic_type_hash) == UPSTREAM_TF_HASH == msgdefs.type_hash(
        'tf2_msgs/msg/TFMessage')

    # The wrenches act on the robot: the physics' force (catheter axes) in the robot's axes.
    sim = RigSimulation(load_rig_config(), seed=2,
                        magnet_distance_m=robot.settings.magnet_distance_m)
    for k, (wrench, tf) in enumerate(zip(tap.wrenches, tap.tf, strict=True)):
        state = sim.state if k == 0 else sim.advance(TICK_PERIOD_S, RigInputs(0, 0, 0, 0, 0))
        assert wrench.header.frame_id == 'robot'
        assert wrench.header.stamp == tf.transforms[0].header.stamp
        q = tf.transforms[0].transform.rotation
        force = frames.rotate((q.x, q.y, q.z, q.w), (wrench.wrench.force.x,
                                                     wrench.wrench.force.y,
                                                     wrench.wrench.force.z))
        assert np.allclose(force, state.magnetic_force_n, rtol=1e-9, atol=1e-18)

    # Latched: a subscriber that joins after the run still gets the static frames and URDF.
    late = rig.add(Tap(rig.context, 'test_tf_late'))
    assert rig.spin_until(lambda: late.static and late.descriptions, 10.0)
    static = _static_transforms(late.static)
    d = robot.settings.magnet_distance_m
    assert static['magnet_1_base'].translation_m == (0.0, d, 0.0)
    assert static['magnet_2_base'].translation_m == (0.0, -d, 0.0)
    urdf = URDF.from_xml_string(late.descriptions[-1].data)
    fixed = {j.child: j for j in urdf.joints if j.type == 'fixed'}
    assert set(fixed) == set(static)
    for child, joint in fixed.items():
        assert (joint.parent, tuple(joint.origin.xyz)) == (static[child].parent,
                                                           static[child].translation_m)
    assert sorted(j.name for j in urdf.joints if j.type == 'continuous') == \
        list(frames.MAGNET_NAMES)


def _pixel(info: CameraInfo, point_optical) -> tuple[float, float]:
    p = np.array(info.p).reshape(3, 4)
    u, v, w = p @ np.array([*point_optical, 1.0])
    return float(u / w), float(v / w)


def test_a_point_seen_through_tf_static_and_camera_info_lands_where_the_camera_draws_it(
        rig_factory):
    rig = rig_factory(DOMAIN_CAMERA)
    robot = rig.add(RobotSimNode(autostart=False, context=rig.context, parameter_overrides=[
        Parameter('real_time_factor', value=0.0), Parameter('duration_s', value=1.0)]))
    camera = rig.add(VirtualCameraNode(context=rig.context, parameter_overrides=[
        Parameter('frame_processing', value='node_thread')]))
    infos, shapes = {}, []
    tap = rig.add(Node('test_camera_tap', context=rig.context))
    for view, topic in (('side', topics.CAMERA_INFO), ('top', topics.CAMERA_TOP_INFO)):
        tap.create_subscription(CameraInfo, topic, lambda m, v=view: infos.__setitem__(v, m),
                                qos.LATCHED_QOS)
    tap.create_subscription(PointCloud2, topics.CLOT_SHAPE, shapes.append, qos.LATCHED_QOS)
    assert rig.spin_until(lambda: camera.count_publishers(topics.CLOT_SHAPE) > 0, 20.0)
    robot.start()
    assert rig.spin_until(lambda: robot.finished and len(infos) == 2 and shapes, 120.0)
    late = rig.add(Tap(rig.context, 'test_camera_late'))
    assert rig.spin_until(lambda: len(late.static) >= 2, 10.0)  # robot_sim's and the camera's
    static = _static_transforms(late.static)
    x_back = from_point_cloud(shapes[-1]).x_back_m
    cfg = default_camera_config()
    views = view_geometries(cfg, roi_left_for_clot(cfg, x_back))
    for view in ('side', 'top'):
        optical = frames.CAMERA_OPTICAL_FRAMES[view]
        info = infos[view]
        assert info.header.frame_id == optical
        tf = static[optical]
        assert tf.parent == 'catheter'
        geometry = views[view]
        # The clot's rear face, 1 mm above (side) or beside (top) the axis, in the focal plane.
        point = (x_back, 0.0, 0.001) if view == 'side' else (x_back, 0.001, 0.0)
        u, v = _pixel(info, tf.inverse_apply(point))
        column, row = geometry.to_pixel(np.array(x_back), np.array(0.001))
        assert (u, v) == pytest.approx((float(column), float(row)), abs=1e-6)
        assert 0.0 <= u < info.width and 0.0 <= v < info.height


SUMMARY_LOG = re.compile(r'; log (\S+\.mcap)$', re.MULTILINE)


def test_a_recorded_log_holds_tf_that_rosbags_and_mcap_ros2_decode(tmp_path):
    procs.require_built_package()
    args = procs.ros2() + ['run', 'clot_ros', 'sim_node', '--ros-args', '-p',
                           'duration_s:=2.0', '-p', 'real_time_factor:=0.0', '-p',
                           f'output_dir:={tmp_path}']
    result = procs.run(args, DOMAIN_LOG, timeout_s=300.0)
    assert result.returncode == 0, result.stderr[-3000:]
    match = SUMMARY_LOG.search(result.stdout)
    assert match, result.stdout
    path = Path(match.group(1))
    poses, tf, static = {}, {}, []
    with AnyReader([path]) as reader:
        assert reader.typestore.hash_rihs01('tf2_msgs/msg/TFMessage') == UPSTREAM_TF_HASH
        for connection, _, raw in reader.messages():
            if connection.topic == '/robot/pose':
                msg = reader.deserialize(raw, connection.msgtype)
                poses[_ns(msg.header.stamp)] = msg.pose
            elif connection.topic == '/tf':
                msg = reader.deserialize(raw, connection.msgtype)
                (t,) = msg.transforms
                tf[_ns(t.header.stamp)] = t.transform
            elif connection.topic == '/tf_static':
                static.append(reader.deserialize(raw, connection.msgtype))
    assert len(tf) == len(poses) == 101
    for stamp, pose in poses.items():
        t = tf[stamp]
        assert (t.translation.x, t.translation.y, t.translation.z) == \
            (pose.position.x, pose.position.y, pose.position.z)
        assert (t.rotation.x, t.rotation.w) == (pose.orientation.x, pose.orientation.w)
    children = {t.child_frame_id for m in static for t in m.transforms}
    assert children == {'magnet_1_base', 'magnet_2_base', 'camera_side_optical',
                        'camera_top_optical'}
    # Replayed, both latched /tf_static samples stay for a late subscriber (one per publisher).
    log = LogReader(path)
    log.scan()
    channel = next(c for c in log.channels.values() if c.topic == topics.TF_STATIC)
    replayed = replay_qos(channel.qos_profiles())
    assert (replayed.depth, replayed.durability) == (2, DurabilityPolicy.TRANSIENT_LOCAL)
    with open(path, 'rb') as stream:
        decoded = [msg for _, channel, _, msg in make_reader(
            stream, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
                topics=['/tf'])]
    assert len(decoded) == 101
    assert [m.transforms[0].child_frame_id for m in decoded] == ['robot'] * 101


async def _foxglove_tf(port: int) -> dict[str, list]:
    """Subscribe a Foxglove WebSocket client to /tf and /tf_static; decode what comes."""
    wanted = (topics.TF, topics.TF_STATIC)
    async with websockets.connect(f'ws://127.0.0.1:{port}', subprotocols=['foxglove.sdk.v1'],
                                  max_size=None) as ws:
        channels: dict[str, dict] = {}
        end = time.monotonic() + 30.0
        while set(wanted) - set(channels) and time.monotonic() < end:
            frame = await asyncio.wait_for(ws.recv(), 30.0)
            if isinstance(frame, str) and json.loads(frame).get('op') == 'advertise':
                channels.update({c['topic']: c for c in json.loads(frame)['channels']})
        subs = {i: channels[name] for i, name in enumerate(wanted, start=1)}
        decoders = {i: generate_dynamic(c['schemaName'], c['schema'])[c['schemaName']]
                    for i, c in subs.items()}
        await ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
            {'id': i, 'channelId': c['id']} for i, c in subs.items()]}))
        got: dict[str, list] = {name: [] for name in wanted}
        while (len(got[topics.TF]) < 5 or len(got[topics.TF_STATIC]) < 1) \
                and time.monotonic() < end:
            frame = await asyncio.wait_for(ws.recv(), 30.0)
            if isinstance(frame, bytes) and frame[0] == 0x01:
                sub_id = struct.unpack_from('<I', frame, 1)[0]
                got[subs[sub_id]['topic']].append(decoders[sub_id](frame[13:]))
        return got


def test_foxglove_gets_tf_and_tf_static_with_the_tf2_msgs_schema(rig_factory):
    rig = rig_factory(DOMAIN_FOXGLOVE)
    bridge = rig.add(FoxgloveBridgeNode(context=rig.context, parameter_overrides=[
        Parameter('foxglove_port', value=0)]))
    rig.add(RobotSimNode(context=rig.context, parameter_overrides=[
        Parameter('real_time_factor', value=5.0), Parameter('duration_s', value=20.0)]))
    rig.spin_in_background()
    assert bridge.port and bridge.port > 0
    got = asyncio.run(_foxglove_tf(bridge.port))
    assert {t.child_frame_id for m in got[topics.TF_STATIC] for t in m.transforms} == \
        {'magnet_1_base', 'magnet_2_base'}
    assert len(got[topics.TF]) >= 5
    assert all([(t.header.frame_id, t.child_frame_id) for t in m.transforms]
               == [('catheter', 'robot')] for m in got[topics.TF])
