"""virtual_camera over real rclpy/DDS: shape + pose + /clock in, images and a volume out.

Private contexts on ROS domains of this module's own (loopback only) keep it apart from the
others. Every wait is on a condition with a wall-clock timeout.
"""

import math
import os
import signal
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped
import numpy as np
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from ros_domains import reserve_domain
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image
from std_msgs.msg import Float64, Header

from clot_ros.nodes.virtual_camera_node import VirtualCameraNode
from clot_ros.physics.clot_geometry import ClotShape
from clot_ros.ros import qos, topics
from clot_ros.ros.messages import to_point_cloud
from clot_ros.ros.parameters import ParameterError

pytestmark = pytest.mark.ros
DOMAIN_ID = reserve_domain()
DOMAIN_ID_KILLED_WORKER = reserve_domain()  # a camera of its own, whose worker is killed
WAIT_S = 30.0
SHAPE = ClotShape.cylinder(0.002, 0.006, 0.0075, 12, 24)


class Rig(Node):
    """Stands in for robot_sim: owns /clock, publishes the clot and the robot, listens."""

    def __init__(self, context: Context) -> None:
        super().__init__('fake_rig', context=context)
        self.clock_pub = self.create_publisher(Clock, topics.CLOCK, qos.RELIABLE_QOS)
        self.shape_pub = self.create_publisher(type(to_point_cloud(SHAPE, Header())),
                                               topics.CLOT_SHAPE, qos.LATCHED_QOS)
        self.pose_pub = self.create_publisher(PoseStamped, topics.ROBOT_POSE, qos.STATE_QOS)
        self.images: list[Image] = []
        self.top_images: list[Image] = []
        self.infos: list[CameraInfo] = []
        self.volumes: list[float] = []
        self.diagnostics: list[DiagnosticStatus] = []
        self.create_subscription(Image, topics.CAMERA_IMAGE, self.images.append, qos.RELIABLE_QOS)
        self.create_subscription(Image, topics.CAMERA_TOP_IMAGE, self.top_images.append,
                                 qos.RELIABLE_QOS)
        self.create_subscription(CameraInfo, topics.CAMERA_INFO, self.infos.append,
                                 qos.LATCHED_QOS)
        self.create_subscription(Float64, topics.CAMERA_VOLUME,
                                 lambda m: self.volumes.append(m.data), qos.STATE_QOS)
        self.create_subscription(DiagnosticArray, topics.DIAGNOSTICS,
                                 lambda m: self.diagnostics.extend(m.status),
                                 qos.RELIABLE_QOS)
        self.sim_ns = 0

    def tick(self, dt_s: float = 0.05) -> None:
        self.sim_ns += int(dt_s * 1e9)
        msg = Clock()
        msg.clock.sec, msg.clock.nanosec = divmod(self.sim_ns, 1_000_000_000)
        self.clock_pub.publish(msg)

    def publish_pose(self, x: float = 0.002) -> None:
        msg = PoseStamped()
        msg.header.frame_id = 'catheter'
        msg.pose.position.x = x
        msg.pose.orientation.w = 1.0
        self.pose_pub.publish(msg)


def _camera_rig(domain_id: int):
    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
    executor = SingleThreadedExecutor(context=context)
    camera = VirtualCameraNode(context=context, parameter_overrides=[
        Parameter('calibration_frames', Parameter.Type.INTEGER, 3),
        Parameter('flat_field_frames', Parameter.Type.INTEGER, 4),
        Parameter('rate_min_samples', Parameter.Type.INTEGER, 5)])
    rig = Rig(context)
    executor.add_node(camera)
    executor.add_node(rig)
    yield executor, camera, rig
    executor.shutdown()
    camera.destroy_node()
    rig.destroy_node()
    rclpy.try_shutdown(context=context)


@pytest.fixture(scope='module')
def ros():
    yield from _camera_rig(DOMAIN_ID)


@pytest.fixture
def ros_alone():
    """Give the test a camera and rig of its own (its worker may be killed)."""
    yield from _camera_rig(DOMAIN_ID_KILLED_WORKER)


def spin_until(executor, rig, condition, timeout_s: float = WAIT_S) -> bool:
    """Advance simulated time and spin until ``condition()`` (False on timeout)."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        rig.tick()
        executor.spin_once(timeout_sec=0.01)
        if condition():
            return True
    return False


def test_publishes_image_info_and_calibrated_volume(ros):
    executor, camera, rig = ros
    rig.shape_pub.publish(to_point_cloud(SHAPE, Header(frame_id='catheter')))
    rig.publish_pose()
    assert spin_until(executor, rig, lambda: len(rig.volumes) >= 5 and rig.infos
                      and rig.top_images), 'no volume estimate from the camera'
    image, info = rig.images[-1], rig.infos[-1]
    assert image.encoding == 'mono16'
    assert (image.width, image.height) == (info.width, info.height)
    assert len(image.data) == image.step * image.height
    assert image.header.frame_id == info.header.frame_id == 'camera_side_optical'
    assert info.k[0] > 0.0 and info.k[4] == info.k[0]
    # Frames are stamped with simulated time (not the wall clock).
    assert image.header.stamp.sec < 1000
    for volume in rig.volumes[-5:]:
        assert volume == pytest.approx(SHAPE.volume_mm3(), rel=0.02)


def test_malformed_shape_gives_diagnostic_and_skips_then_recovers(ros):
    executor, camera, rig = ros
    bad = to_point_cloud(SHAPE, Header(frame_id='catheter'))
    bad.data = bad.data[:-4]
    rig.diagnostics.clear()
    rig.shape_pub.publish(bad)
    assert spin_until(executor, rig, lambda: any(
        'bad /clot/shape' in s.message and s.level == DiagnosticStatus.ERROR
        for s in rig.diagnostics))
    rig.volumes.clear()
    # While the shape is bad no volume comes out (the frame is skipped) ...
    for _ in range(20):
        rig.tick()
        executor.spin_once(timeout_sec=0.01)
    assert rig.volumes == []
    # ... and a good shape brings the estimates back.
    rig.shape_pub.publish(to_point_cloud(SHAPE, Header(frame_id='catheter')))
    assert spin_until(executor, rig, lambda: len(rig.volumes) >= 2)


def test_empty_shape_gives_diagnostic(ros):
    executor, camera, rig = ros
    empty = to_point_cloud(SHAPE, Header(frame_id='catheter'))
    empty.height, empty.width, empty.row_step, empty.data = 0, 0, 0, b''
    rig.diagnostics.clear()
    rig.shape_pub.publish(empty)
    assert spin_until(executor, rig, lambda: any('empty' in s.message for s in rig.diagnostics))
    rig.shape_pub.publish(to_point_cloud(SHAPE, Header(frame_id='catheter')))


def test_out_of_range_parameters_are_refused_with_a_reason(ros):
    _, camera, _ = ros
    for name, value in (('frame_rate_hz', 0.0), ('frame_rate_hz', math.nan),
                        ('noise_scale', -1.0), ('method', 'guess')):
        kind = Parameter.Type.STRING if isinstance(value, str) else Parameter.Type.DOUBLE
        result = camera.set_parameters([Parameter(name, kind, value)])[0]
        assert not result.successful and result.reason, (name, value)
    assert camera.get_parameter('frame_rate_hz').value == 10.0


def test_zero_size_image_is_reported_and_skipped(ros):
    executor, camera, rig = ros
    assert camera.set_parameters([Parameter('width_px', Parameter.Type.INTEGER, 0)])[0] \
        .successful
    rig.diagnostics.clear()
    assert spin_until(executor, rig, lambda: any(
        'unusable camera settings' in s.message for s in rig.diagnostics))
    rig.images.clear()
    for _ in range(10):
        rig.tick()
        executor.spin_once(timeout_sec=0.01)
    assert rig.images == []
    assert camera.set_parameters([Parameter('width_px', Parameter.Type.INTEGER, 132)])[0] \
        .successful
    assert spin_until(executor, rig, lambda: len(rig.images) >= 2)


def test_no_clot_in_view_is_reported_and_skipped(ros):
    executor, camera, rig = ros
    gone = ClotShape(SHAPE.ring_edges_m, np.full_like(SHAPE.x_front_m, SHAPE.x_back_m),
                     SHAPE.x_back_m)
    rig.diagnostics.clear()
    rig.shape_pub.publish(to_point_cloud(gone, Header(frame_id='catheter')))
    assert spin_until(executor, rig, lambda: any(
        'no clot in view' in s.message for s in rig.diagnostics))
    rig.volumes.clear()
    for _ in range(10):
        rig.tick()
        executor.spin_once(timeout_sec=0.01)
    assert rig.volumes == []
    rig.shape_pub.publish(to_point_cloud(SHAPE, Header(frame_id='catheter')))
    assert spin_until(executor, rig, lambda: len(rig.volumes) >= 2)


def test_frame_processing_is_read_only(ros):
    _, camera, _ = ros
    assert camera.get_parameter('frame_processing').value == 'worker_process'
    result = camera.set_parameters([Parameter('frame_processing', Parameter.Type.STRING,
                                              'node_thread')])[0]
    assert not result.successful
    assert camera.frame_processing == 'worker_process'


def test_camera_goes_on_in_its_thread_when_the_worker_dies(ros_alone):
    executor, camera, rig = ros_alone
    rig.shape_pub.publish(to_point_cloud(SHAPE, Header(frame_id='catheter')))
    rig.publish_pose()
    assert spin_until(executor, rig, lambda: len(rig.volumes) >= 1)
    assert camera.worker_pid is not None
    os.kill(camera.worker_pid, signal.SIGKILL)
    rig.diagnostics.clear()
    assert spin_until(executor, rig, lambda: any(
        'camera worker process' in s.message and s.level == DiagnosticStatus.ERROR
        for s in rig.diagnostics))
    assert camera.frame_processing == 'node_thread'
    rig.volumes.clear()
    # It recalibrates on its last estimate, then estimates again.
    assert spin_until(executor, rig, lambda: len(rig.volumes) >= 3)
    assert rig.volumes[-1] == pytest.approx(SHAPE.volume_mm3(), rel=0.02)


@pytest.mark.parametrize('overrides, reason', [
    ([Parameter('method', Parameter.Type.STRING, 'magic')],
     'virtual_camera: invalid parameter: method must be one of optical_depth, silhouette'),
    ([Parameter('robot_optical_depth_low', Parameter.Type.DOUBLE, 15.0)],
     'virtual_camera: invalid parameters: robot_optical_depth_low must not exceed'),
])
def test_bad_start_up_values_are_refused_like_runtime_ones(overrides, reason):
    context = Context()
    rclpy.init(context=context, domain_id=DOMAIN_ID_KILLED_WORKER)
    try:
        with pytest.raises(ParameterError, match=f'^{reason}'):
            VirtualCameraNode(context=context, parameter_overrides=overrides)
    finally:
        rclpy.try_shutdown(context=context)
