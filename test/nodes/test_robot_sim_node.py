"""robot_sim on real DDS: lock-step with the driver and pump, duration, determinism.

Re-simulation: the inputs robot_sim received in a run with the real driver and pump, replayed
into a fresh robot_sim by a replayer that follows its /clock, give the same outputs bit for bit.
"""

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from ros_domains import reserve_domain
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState, PointCloud2
from std_msgs.msg import Float64
from visualization_msgs.msg import MarkerArray

from clot_ros.nodes.magnet_driver_node import MagnetDriverNode
from clot_ros.nodes.robot_sim_node import RobotSimNode
from clot_ros.nodes.syringe_pump_node import SyringePumpNode
from clot_ros.ros import qos, topics
from clot_ros.ros.messages import from_point_cloud

pytestmark = pytest.mark.ros

DOMAIN_RUN = reserve_domain()
DOMAIN_RESIM = reserve_domain()
DURATION_S = 1.5
SIM_PARAMS = {'real_time_factor': 0.0, 'duration_s': DURATION_S, 'seed': 3}
INPUTS = ((topics.MAGNETS_JOINT_STATES, JointState), (topics.PUMP_FLOW_RATE, Float64),
          (topics.PUMP_LYTIC_CONCENTRATION, Float64))


def _ns(stamp) -> int:
    return stamp.sec * 1_000_000_000 + stamp.nanosec


class Tap(Node):
    """Logs robot_sim's inputs at the simulated time they arrived, and its poses."""

    def __init__(self, context) -> None:
        super().__init__('test_tap', context=context)
        self.now_ns = 0
        self.inputs: list[tuple[int, str, object]] = []
        self.poses: list[tuple[int, tuple]] = []
        self.diagnostics: list[DiagnosticArray] = []
        self.create_subscription(Clock, topics.CLOCK, self._on_clock, qos.RELIABLE_QOS)
        for topic, cls in INPUTS:
            self.create_subscription(cls, topic, lambda m, t=topic: self._on_input(t, m),
                                     qos.STATE_QOS)
        self.create_subscription(PoseStamped, topics.ROBOT_POSE, self._on_pose, qos.STATE_QOS)
        self.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self.diagnostics.append,
                                 qos.RELIABLE_QOS)

    def _on_clock(self, msg: Clock) -> None:
        self.now_ns = max(self.now_ns, _ns(msg.clock))

    def _on_input(self, topic: str, msg) -> None:
        log_ns = _ns(msg.header.stamp) if isinstance(msg, JointState) else self.now_ns
        self.inputs.append((log_ns, topic, msg))

    def _on_pose(self, msg: PoseStamped) -> None:
        p, o = msg.pose.position, msg.pose.orientation
        self.poses.append((_ns(msg.header.stamp), (p.x, p.y, p.z, o.x, o.y, o.z, o.w)))


class ClockFollowingReplayer(Node):
    """On each /clock t, publishes the logged inputs whose log time is <= t (in log order)."""

    def __init__(self, context, log) -> None:
        super().__init__('test_replayer', context=context)
        self._log = sorted(log, key=lambda item: item[0])  # stable: keeps arrival order
        self._next = 0
        self.pubs = {t: self.create_publisher(cls, t, qos.STATE_QOS) for t, cls in INPUTS}
        self.create_subscription(Clock, topics.CLOCK, self._on_clock,
                                 qos.RELIABLE_QOS)

    def _on_clock(self, msg: Clock) -> None:
        now = _ns(msg.clock)
        while self._next < len(self._log) and self._log[self._next][0] <= now:
            _, topic, message = self._log[self._next]
            self.pubs[topic].publish(message)
            self._next += 1


def _sim_overrides():
    return [Parameter(k, value=v) for k, v in SIM_PARAMS.items()]


def _diag_value(arrays, status_name: str, key: str) -> str | None:
    for array in reversed(arrays):
        for status in array.status:
            if status.name == status_name:
                return {kv.key: kv.value for kv in status.values}.get(key)
    return None


def test_lockstep_run_and_clock_following_resimulation_is_bit_exact(rig_factory):
    rig = rig_factory(DOMAIN_RUN)
    driver = rig.add(MagnetDriverNode(context=rig.context, parameter_overrides=[
        Parameter('frequency_hz', value=35.0), Parameter('ramp_hz_per_s', value=50.0)]))
    rig.add(SyringePumpNode(context=rig.context, parameter_overrides=[
        Parameter('agent', value='streptokinase')]))
    tap = rig.add(Tap(rig.context))
    robot = rig.add(RobotSimNode(autostart=False, context=rig.context,
                                 parameter_overrides=_sim_overrides()))
    robot.start()
    assert rig.spin_until(lambda: robot.finished, 60.0)
    assert rig.spin_until(lambda: len(tap.poses) >= robot.tick + 1, 5.0)
    assert robot.tick * 0.02 == DURATION_S
    assert robot.late_inputs == 0
    # One input of each kind per tick after tick 0; the tap saw robot_sim's clock.
    joint_ticks = [log for log, topic, _ in tap.inputs if topic == topics.MAGNETS_JOINT_STATES]
    assert joint_ticks[:robot.tick - 1] == [k * 20_000_000 for k in range(1, robot.tick)]
    assert driver.drive.frequency_hz > 30.0
    assert _diag_value(tap.diagnostics, 'robot_sim: simulation',
                       'achieved_real_time_factor') is not None
    original = list(tap.poses)
    final_volume = robot.state.clot_volume_mm3
    log = list(tap.inputs)
    rig.close()

    resim = rig_factory(DOMAIN_RESIM)
    tap2 = resim.add(Tap(resim.context))
    resim.add(ClockFollowingReplayer(resim.context, log))
    robot2 = resim.add(RobotSimNode(autostart=False, context=resim.context,
                                    parameter_overrides=_sim_overrides()))
    robot2.start()
    assert resim.spin_until(lambda: robot2.finished, 60.0)
    assert resim.spin_until(lambda: len(tap2.poses) >= robot2.tick + 1, 5.0)
    assert robot2.late_inputs == 0
    assert tap2.poses == original  # same stamps, same poses, bit for bit
    assert robot2.state.clot_volume_mm3 == final_volume


def test_robot_sim_alone_runs_without_inputs_and_paces_wall_clock(rig_factory):
    rig = rig_factory(DOMAIN_RUN)
    tap = rig.add(Tap(rig.context))
    robot = rig.add(RobotSimNode(context=rig.context, parameter_overrides=[
        Parameter('real_time_factor', value=2.0), Parameter('duration_s', value=0.4)]))
    assert rig.spin_until(lambda: robot.finished, 30.0)
    # Paced at 2x: 0.4 s of simulated time takes about 0.2 s of wall time.
    assert robot.wall_time_s >= 0.15
    assert robot.late_inputs == 0
    assert rig.spin_until(lambda: tap.poses and tap.poses[-1][0] == 400_000_000, 5.0)
    # Latched scene: a subscriber that joins after the end still gets shape and markers.
    late = rig.add(Node('test_late_joiner', context=rig.context))
    shapes, markers = [], []
    late.create_subscription(PointCloud2, topics.CLOT_SHAPE, shapes.append, qos.LATCHED_QOS)
    late.create_subscription(MarkerArray, topics.RIG_MARKERS, markers.append, qos.LATCHED_QOS)
    assert rig.spin_until(lambda: shapes and markers, 10.0)
    assert from_point_cloud(shapes[-1]).volume_mm3() == pytest.approx(
        robot.state.clot_volume_mm3, rel=1e-5)
    assert [m.ns for m in markers[-1].markers] == ['catheter', 'clot', 'robot', 'robot_tail',
                                                   'field']  # the head and its helix
    assert all(m.header.frame_id == 'catheter' for m in markers[-1].markers)


DOMAIN_BUSY = reserve_domain()
DOMAIN_BUSY_REFERENCE = reserve_domain()


class Hog(Node):
    """Holds robot_sim's executor thread past input_timeout_s, again and again."""

    def __init__(self, context, hold_s: float) -> None:
        super().__init__('test_hog', context=context)
        from rclpy.clock import Clock as RosClock
        from rclpy.clock import ClockType
        self.holds = 0
        self._hold_s = hold_s
        self.create_timer(0.2, self._hold, clock=RosClock(clock_type=ClockType.STEADY_TIME))

    def _hold(self) -> None:
        import time
        self.holds += 1
        time.sleep(self._hold_s)  # the executor thread is busy: inputs queue up behind it


def _run_with_inputs_elsewhere(rig_factory, domain: int, hog_s: float | None):
    """robot_sim in one executor (with a Hog), the driver and pump in another; its poses."""
    inputs = rig_factory(domain)
    inputs.add(MagnetDriverNode(context=inputs.context, parameter_overrides=[
        Parameter('frequency_hz', value=35.0), Parameter('ramp_hz_per_s', value=50.0)]))
    inputs.add(SyringePumpNode(context=inputs.context))
    inputs.spin_in_background()
    rig = rig_factory(domain)
    tap = rig.add(Tap(rig.context))
    hog = rig.add(Hog(rig.context, hog_s)) if hog_s is not None else None
    robot = rig.add(RobotSimNode(autostart=False, context=rig.context, parameter_overrides=[
        *_sim_overrides(), Parameter('input_timeout_s', value=0.3)]))
    assert rig.spin_until(lambda: len(robot._connected_inputs()) == 3, 60.0)
    robot.start()
    assert rig.spin_until(lambda: robot.finished, 120.0), (robot.started, robot.tick)
    assert rig.spin_until(lambda: len(tap.poses) >= robot.tick + 1, 10.0)
    result = (robot.late_inputs, list(robot.late_ticks), list(tap.poses),
              hog.holds if hog is not None else 0)
    rig.close()
    inputs.close()
    return result


def test_a_busy_executor_does_not_make_queued_inputs_late(rig_factory):
    late, _, original, _ = _run_with_inputs_elsewhere(rig_factory, DOMAIN_BUSY_REFERENCE,
                                                      None)
    assert late == 0
    late, late_ticks, poses, holds = _run_with_inputs_elsewhere(rig_factory, DOMAIN_BUSY, 0.6)
    assert holds >= 3  # the executor was held past input_timeout_s that often
    assert late == 0, late_ticks
    assert poses == original  # the same run, bit for bit
