"""A stand-in for the rig in log tests: the contract's topics, types, QoS and node names.

Every message carries its step index (Float64.data, pose x, joint position, image pixel,
diagnostics value) so that a reader can check that nothing was dropped or reordered.
"""

import time

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped, TwistStamped, Vector3Stamped
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image, JointState
from std_msgs.msg import Float64
from visualization_msgs.msg import Marker, MarkerArray

from clot_ros.nodes.recorder_node import RecorderNode
from clot_ros.ros import qos

DT_NS = 10_000_000  # 10 ms of simulated time per step
IMAGE_EVERY = 10  # camera at 10 Hz simulated
# topic -> steps per message of FakeRig.step (the rates of the fake rig).
STREAMS = {
    '/clock': 1, '/magnets/frequency_hz': 1, '/magnets/joint_states': 1,
    '/pump/flow_rate_ml_per_h': 1, '/robot/pose': 1, '/robot/twist': 1, '/clot/volume_mm3': 1,
    '/camera/image_raw': IMAGE_EVERY, '/camera/volume_mm3': IMAGE_EVERY,
    '/diagnostics': 100,
}
LATCHED = ('/rig/markers', '/camera/camera_info')


def stamp(step: int) -> Time:
    t = step * DT_NS
    return Time(sec=t // 1_000_000_000, nanosec=t % 1_000_000_000)


class FakeRig:
    """Nodes magnet_driver, syringe_pump, robot_sim, virtual_camera with rig-like parameters."""

    def __init__(self, context: Context, image_size=(64, 48), frequency_hz=35.0) -> None:
        self.context = context
        self.driver = Node('magnet_driver', context=context)
        self.driver.declare_parameter('frequency_hz', frequency_hz)
        self.driver.declare_parameter('magnet_distance_m', 0.065)
        self.pump = Node('syringe_pump', context=context)
        self.pump.declare_parameter('flow_rate_ml_per_h', 10.0)
        self.pump.declare_parameter('agent', 'saline')
        self.sim = Node('robot_sim', context=context)
        self.sim.declare_parameter('seed', 7)
        self.sim.declare_parameter('duration_s', 0.0)
        self.sim.declare_parameter('real_time_factor', 0.0)
        self.camera = Node('virtual_camera', context=context)
        self.nodes = [self.driver, self.pump, self.sim, self.camera]
        self.width, self.height = image_size
        self.step_index = 0
        self.published = dict.fromkeys(list(STREAMS) + list(LATCHED), 0)
        self._pubs = {
            '/clock': self.sim.create_publisher(Clock, '/clock', qos.RELIABLE_QOS),
            '/magnets/frequency_hz': self.driver.create_publisher(
                Float64, '/magnets/frequency_hz', qos.STATE_QOS),
            '/magnets/joint_states': self.driver.create_publisher(
                JointState, '/magnets/joint_states', qos.STATE_QOS),
            '/pump/flow_rate_ml_per_h': self.pump.create_publisher(
                Float64, '/pump/flow_rate_ml_per_h', qos.STATE_QOS),
            '/robot/pose': self.sim.create_publisher(PoseStamped, '/robot/pose', qos.STATE_QOS),
            '/robot/twist': self.sim.create_publisher(
                TwistStamped, '/robot/twist', qos.STATE_QOS),
            '/clot/volume_mm3': self.sim.create_publisher(
                Float64, '/clot/volume_mm3', qos.STATE_QOS),
            '/camera/image_raw': self.camera.create_publisher(
                Image, '/camera/image_raw', qos.RELIABLE_QOS),
            '/camera/volume_mm3': self.camera.create_publisher(
                Float64, '/camera/volume_mm3', qos.STATE_QOS),
            '/diagnostics': self.sim.create_publisher(
                DiagnosticArray, '/diagnostics', qos.RELIABLE_QOS),
            '/rig/markers': self.sim.create_publisher(
                MarkerArray, '/rig/markers', qos.LATCHED_QOS),
            '/camera/camera_info': self.camera.create_publisher(
                CameraInfo, '/camera/camera_info', qos.LATCHED_QOS),
        }
        self._field = self.driver.create_publisher(Vector3Stamped, '/magnets/field',
                                                   qos.STATE_QOS)
        self._publish('/rig/markers', MarkerArray(markers=[Marker(ns='catheter', id=1)]))
        self._publish('/camera/camera_info', CameraInfo(width=self.width, height=self.height))
        self._pixels = bytes(self.width * self.height)

    def _publish(self, topic: str, msg) -> None:
        self._pubs[topic].publish(msg)
        self.published[topic] += 1

    def step(self) -> None:
        """Publish one simulated step (10 ms) of every stream that is due."""
        k = self.step_index
        self.step_index += 1
        t = stamp(k)
        self._publish('/clock', Clock(clock=t))
        self._publish('/magnets/frequency_hz', Float64(data=float(k)))
        js = JointState(name=['magnet_1', 'magnet_2'], position=[float(k), float(k)])
        js.header.stamp = t
        self._publish('/magnets/joint_states', js)
        self._publish('/pump/flow_rate_ml_per_h', Float64(data=float(k)))
        pose = PoseStamped()
        pose.header.stamp = t
        pose.header.frame_id = 'catheter'
        pose.pose.position.x = float(k)
        self._publish('/robot/pose', pose)
        twist = TwistStamped()
        twist.header.stamp = t
        twist.twist.linear.x = 0.015
        self._publish('/robot/twist', twist)
        self._publish('/clot/volume_mm3', Float64(data=94.25 - 1e-4 * k))
        if k % IMAGE_EVERY == 0:
            img = Image(height=self.height, width=self.width, encoding='mono8', step=self.width)
            img.header.stamp = t
            img.data = k.to_bytes(4, 'little') + self._pixels[4:]
            self._publish('/camera/image_raw', img)
            self._publish('/camera/volume_mm3', Float64(data=94.0 - 1e-4 * k))
        if k % 100 == 0:
            diag = DiagnosticArray(status=[DiagnosticStatus(
                name='robot_sim', values=[KeyValue(key='step', value=str(k))])])
            diag.header.stamp = t
            self._publish('/diagnostics', diag)

    def destroy(self) -> None:
        for node in self.nodes:
            node.destroy_node()


def spin_until(executor: SingleThreadedExecutor, condition, timeout_s: float) -> bool:
    """Spin until ``condition()`` is true or ``timeout_s`` of wall time passed."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if condition():
            return True
        executor.spin_once(timeout_sec=0.01)
    return condition()


def make_context(domain_id: int) -> Context:
    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
    return context


def record_rig(output_dir, domain_id: int, steps: int = 3000, burst: int = 50,
               image_size=(64, 48), executor: str = 'events',
               compression: str = 'zstd') -> tuple[str, dict, dict]:
    """Run the fake rig at full speed with a recorder in the same executor; return the log."""
    context = make_context(domain_id)
    executor = EventsExecutor(context=context) if executor == 'events' \
        else SingleThreadedExecutor(context=context)
    try:
        recorder = RecorderNode(context=context, parameter_overrides=[
            Parameter('output_dir', value=str(output_dir)),
            Parameter('compression', value=compression)])
        rig = FakeRig(context, image_size=image_size)
        for node in rig.nodes + [recorder]:
            executor.add_node(node)

        def tick():
            for _ in range(min(burst, steps - rig.step_index)):
                rig.step()
        rig.sim.create_timer(0.001, tick)
        assert spin_until(executor, lambda: rig.step_index >= steps, 120.0)
        expected = dict(rig.published)

        def all_recorded():
            counts = recorder.counts()
            own = recorder.diagnostics_published  # /diagnostics also has the recorder's status
            return all(counts.get(t, 0) >= n + (own if t == '/diagnostics' else 0)
                       for t, n in expected.items())
        assert spin_until(executor, all_recorded, 30.0), (recorder.counts(), expected)
        # the parameter services have answered (they are part of the run's record)
        assert spin_until(executor, lambda: '/robot_sim' in recorder.run_parameters, 10.0)
        recorder.close()
        recorder.close()  # idempotent
        counts = recorder.counts()
        path = recorder.log_path
        rig.destroy()
        recorder.destroy_node()
    finally:
        executor.shutdown()
        rclpy.try_shutdown(context=context)
    return path, expected, counts
