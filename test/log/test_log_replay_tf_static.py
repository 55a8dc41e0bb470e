"""Replay's /tf_static reaches a late subscriber whole (issue 23, finding 5).

A rig's /tf_static has two latched publishers: robot_sim (catheter -> magnet_N_base) and the
camera (its optical frames). The log holds one message of each; replay has one publisher for
the topic. It publishes the union of the static transforms so far (as tf2's static broadcaster
does), so a subscriber that joins after both went out (RViz, a tf2 listener started later)
gets every frame from the last latched message, not only the camera's half.
"""

from pathlib import Path
import signal
import subprocess
import sys

from fake_rig import make_context, spin_until
from geometry_msgs.msg import TransformStamped
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.serialization import serialize_message
from ros_domains import reserve_domain
from std_msgs.msg import Float64
from tf2_msgs.msg import TFMessage

from clot_ros.log.writer import LogWriter, create_log_file
from clot_ros.ros import qos
from clot_ros.ros.topics import TF_STATIC

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'nodes'))
import node_procs as procs  # noqa: E402

pytestmark = pytest.mark.ros
DOMAIN = reserve_domain()
ROBOT_SIM_FRAMES = ('magnet_1_base', 'magnet_2_base')
CAMERA_FRAMES = ('camera_side_optical', 'camera_top_optical')
FILLER = '/pump/flow_rate_ml_per_h'  # keeps replay running (10 Hz for 120 s of log time)


def _static(children, stamp_ns: int) -> bytes:
    transforms = []
    for i, child in enumerate(children):
        t = TransformStamped()
        t.header.frame_id = 'catheter'
        t.header.stamp.sec = stamp_ns // 1_000_000_000
        t.child_frame_id = child
        t.transform.translation.x = 0.01 * (i + 1)
        t.transform.rotation.w = 1.0
        transforms.append(t)
    return serialize_message(TFMessage(transforms=transforms))


def _write_log(directory: Path) -> Path:
    """Write a log as a rig records it: two latched /tf_static publishers, one message each."""
    path, stream = create_log_file(directory)
    writer = LogWriter(stream)
    t0 = 1_000_000_000
    writer.add_channel(TF_STATIC, 'tf2_msgs/msg/TFMessage',
                       [qos.of(TF_STATIC), qos.of(TF_STATIC)])
    writer.add_channel(FILLER, 'std_msgs/msg/Float64', [qos.of(FILLER)])
    writer.write(TF_STATIC, t0, _static(ROBOT_SIM_FRAMES, t0))
    writer.write(TF_STATIC, t0 + 20_000_000, _static(CAMERA_FRAMES, t0))
    for k in range(1200):
        writer.write(FILLER, t0 + k * 100_000_000, serialize_message(Float64(data=10.0)))
    writer.close()
    stream.close()
    return path


def test_late_subscriber_gets_every_static_transform(tmp_path):
    procs.require_built_package()
    log = _write_log(tmp_path)
    context = make_context(DOMAIN)
    node = Node('test_tf_static_listener', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    early: list[set[str]] = []
    late: list[set[str]] = []

    def frames(msg: TFMessage) -> set[str]:
        return {t.child_frame_id for t in msg.transforms}

    node.create_subscription(TFMessage, TF_STATIC, lambda m: early.append(frames(m)),
                             qos.of(TF_STATIC))
    replay = subprocess.Popen(
        [str(procs.INSTALL_PREFIX / 'lib' / 'clot_ros' / 'replay'), '--ros-args',
         '-p', f'path:={log}', '-p', 'delay_s:=1.0'],
        env=procs.env(DOMAIN), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        # Both recorded messages went out (the early subscriber has the camera's frames)...
        assert spin_until(executor, lambda: any(CAMERA_FRAMES[0] in f for f in early), 120.0), \
            early
        assert replay.poll() is None
        # ... then a subscriber joins, keeping only the last latched message (depth 1).
        node.create_subscription(TFMessage, TF_STATIC, lambda m: late.append(frames(m)),
                                 qos.LATCHED_QOS)
        assert spin_until(executor, lambda: bool(late), 60.0), 'no latched /tf_static'
        assert late[-1] == {*ROBOT_SIM_FRAMES, *CAMERA_FRAMES}, late
        assert early[-1] == {*ROBOT_SIM_FRAMES, *CAMERA_FRAMES}, early
    finally:
        replay.send_signal(signal.SIGINT)
        output, _ = replay.communicate(timeout=60)
        node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown(context=context)
    assert replay.returncode == 0, output
