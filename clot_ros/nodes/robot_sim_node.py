"""``robot_sim``: the helical robot and the clot, stepped on simulated time; owns ``/clock``.

A thin adapter around :class:`clot_ros.physics.simulation.RigSimulation`: it converts the
magnet joint states and the pump's flow and concentration into ``RigInputs``, advances the
physics one tick (20 ms of simulated time) at a time in lock-step with its input publishers
(:mod:`clot_ros.nodes.lockstep`), and publishes the state. Its outputs depend only on the
content of its inputs (stamps, values), never on their arrival times.

Published (rates in simulated time; QoS profiles from :mod:`clot_ros.qos`):

| topic | type | rate | QoS |
|---|---|---|---|
| ``/clock`` | rosgraph_msgs/Clock | 50 Hz (every tick) | CLOCK (reliable, volatile) |
| ``/robot/pose`` | geometry_msgs/PoseStamped | 50 Hz | STATE (reliable, volatile, depth 50) |
| ``/robot/twist`` | geometry_msgs/TwistStamped | 50 Hz | STATE |
| ``/robot/magnetic_wrench`` | geometry_msgs/WrenchStamped | 50 Hz | STATE |
| ``/robot/contact_wrench`` | geometry_msgs/WrenchStamped | 50 Hz | STATE |
| ``/clot/volume_mm3`` | std_msgs/Float64 | 10 Hz | STATE |
| ``/clot/removal_rate_mm3_per_min`` | std_msgs/Float64 | 10 Hz | STATE |
| ``/clot/shape`` | sensor_msgs/PointCloud2 | 2 Hz | LATCHED (reliable, transient local, depth 1) |
| ``/rig/markers`` | visualization_msgs/MarkerArray | 2 Hz | LATCHED |
| ``/diagnostics`` | diagnostic_msgs/DiagnosticArray | 1 Hz | DIAGNOSTICS |

Subscribed: ``/magnets/joint_states`` (sensor_msgs/JointState; φ and ω of ``magnet_1``),
``/pump/flow_rate_ml_per_h`` and ``/pump/lytic_concentration_iu_per_ml`` (std_msgs/Float64),
all reliable with a deep queue (1000) so that a fast replay is never overwritten.
Before any input arrives the magnets are at rest (φ = 0, ω = 0) and the flow is 0.

Parameters: ``real_time_factor`` (1.0, [0, 1e6], 0 = as fast as possible; runtime),
``duration_s`` (0.0, [0, 1e7] simulated seconds, 0 = until shut down; read-only), ``seed``
(0; read-only), ``magnet_distance_m`` (read-only, as magnet_driver's), ``input_timeout_s``
(2.0, [0.001, 3600] wall seconds to wait for an input before going on without it; runtime),
``rig_config`` ('' = config/rig.yaml; read-only). robot_sim never uses simulated time itself:
it is the clock.

``/diagnostics`` carries ``robot_sim: simulation`` (target and achieved real-time factor,
simulated time, late inputs) and ``robot_sim: robot`` (WARN while the robot has stepped out
of the rotating field, contact with the clot, clot volume).
"""

from collections.abc import Callable
import math
import sys
import time

from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, PoseStamped, TwistStamped, WrenchStamped
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.task import Future
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState, PointCloud2
from std_msgs.msg import Float64, Header
from visualization_msgs.msg import Marker, MarkerArray

from clot_ros import qos, topics
from clot_ros.clot_shape_msg import to_point_cloud
from clot_ros.log.cdr import CdrTemplate
from clot_ros.nodes.lifecycle import StartupError, run_nodes
from clot_ros.nodes.lockstep import (
    TICK_HZ,
    TICK_NS,
    TICK_PERIOD_S,
    InputGate,
    JointQueue,
    JointSample,
)
from clot_ros.nodes.magnet_driver_node import default_magnet_distance_m, magnet_distance_spec
from clot_ros.nodes.parameters import NodeParameters, ParamSpec
from clot_ros.physics.config import ConfigError, load_rig_config
from clot_ros.physics.simulation import RigInputs, RigSimulation, RigState

NODE_NAME = 'robot_sim'
VOLUME_EVERY_TICKS = TICK_HZ // 10  # 10 Hz
SHAPE_EVERY_TICKS = TICK_HZ // 2  # 2 Hz
MARKERS_EVERY_TICKS = TICK_HZ // 2  # 2 Hz
DIAGNOSTICS_EVERY_TICKS = TICK_HZ  # 1 Hz
INPUT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                       reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)
WATCHDOG_PERIOD_S = 0.05
STARTUP_MATCH_TIMEOUT_S = 3.0
CATHETER_MARKER_LENGTH_M = 0.03
FIELD_ARROW_M_PER_T = 0.3  # 5.5 mT -> 1.65 mm arrow
# Rotation taking a marker's z axis (cylinders) onto the catheter's x axis.
Z_TO_X = (0.0, math.sqrt(0.5), 0.0, math.sqrt(0.5))


def _stamp(t_ns: int) -> TimeMsg:
    sec, nanosec = divmod(t_ns, 1_000_000_000)
    return TimeMsg(sec=sec, nanosec=nanosec)


def _finite(value: float) -> bool:
    return math.isfinite(value)


class RobotSimNode(Node):
    """The robot and clot simulator; see the module docstring for topics and parameters.

    ``autostart=False`` leaves the clock at rest until :meth:`start` (sim_node starts it once
    every node of the process is matched). ``ready`` replaces the start-up check (default:
    this node's publishers and subscriptions are matched to everything discovered).
    """

    def __init__(self, autostart: bool = True, **kwargs) -> None:
        super().__init__(NODE_NAME, **kwargs)
        if self.get_parameter('use_sim_time').value:
            self.get_logger().warning('robot_sim publishes /clock: ignoring use_sim_time')
            self.set_parameters([Parameter('use_sim_time', Parameter.Type.BOOL, False)])
        self.params = NodeParameters(self, [
            ParamSpec('real_time_factor', 1.0,
                      'Simulated seconds per wall second; 0 = as fast as possible.',
                      range=(0.0, 1e6)),
            ParamSpec('duration_s', 0.0,
                      'Simulated seconds to run, then finish; 0 = until shut down.',
                      range=(0.0, 1e7), read_only=True),
            ParamSpec('seed', 0, 'Seed of the clot-to-clot variability (read-only).',
                      read_only=True),
            magnet_distance_spec(default_magnet_distance_m()),
            ParamSpec('input_timeout_s', 2.0,
                      'Wall seconds to wait for an input of a tick before going on without '
                      'it (counted as a late input on /diagnostics).', range=(0.001, 3600.0)),
            ParamSpec('rig_config', '',
                      'Path of the rig model file; empty = config/rig.yaml of the package.',
                      read_only=True),
        ], on_change=self._on_params_changed)
        try:
            config = load_rig_config(str(self.params['rig_config']) or None)
            self.sim = RigSimulation(config, seed=int(self.params['seed']),
                                     magnet_distance_m=float(self.params['magnet_distance_m']))
            # Warm up on a scratch copy: the first advance loads (or, after a change of the
            # kernels, compiles) numba code, which must not stall the running clock.
            RigSimulation(config, seed=int(self.params['seed']),
                          magnet_distance_m=float(self.params['magnet_distance_m'])).advance(
                TICK_PERIOD_S, RigInputs(0.0, 2.0 * math.pi * 35.0, 0.0, 10.0, 1.0))
        except (ConfigError, ValueError) as exc:
            raise StartupError(f'rig configuration: {exc}') from exc
        self.state: RigState = self.sim.state
        self.initial_volume_mm3 = self.state.clot_volume_mm3
        self.tick = 0
        self.started = False
        self.finished = False
        self.finished_future = Future()  # completes when duration_s has passed
        self.late_inputs = 0
        self._duration_ns = round(float(self.params['duration_s']) * 1e9)
        self._joints = JointQueue(JointSample(0, 0.0, 0.0))
        self._flow = 0.0
        self._concentration = 0.0
        self._gate = InputGate((topics.MAGNETS_JOINT_STATES,),
                               (topics.PUMP_FLOW_RATE, topics.PUMP_LYTIC_CONCENTRATION))
        self._connected: set[str] = set()
        self._gate_wall = 0.0
        self._due = False
        self._kick_active = False
        self._wall_start = 0.0
        self._wall_end: float | None = None
        self._window = (0.0, 0)  # (wall, tick) at the last diagnostics
        self.achieved_real_time_factor = 0.0
        self._ready: Callable[[], bool] = self._matched
        self._start_requested_wall: float | None = None

        self._pub_clock = self.create_publisher(ClockMsg, topics.CLOCK, qos.CLOCK_QOS)
        self._pub_pose = self.create_publisher(PoseStamped, topics.ROBOT_POSE, qos.STATE_QOS)
        self._pub_twist = self.create_publisher(TwistStamped, topics.ROBOT_TWIST, qos.STATE_QOS)
        self._pub_magnetic = self.create_publisher(WrenchStamped, topics.ROBOT_MAGNETIC_WRENCH,
                                                   qos.STATE_QOS)
        self._pub_contact = self.create_publisher(WrenchStamped, topics.ROBOT_CONTACT_WRENCH,
                                                  qos.STATE_QOS)
        self._pub_volume = self.create_publisher(Float64, topics.CLOT_VOLUME, qos.STATE_QOS)
        self._pub_rate = self.create_publisher(Float64, topics.CLOT_REMOVAL_RATE, qos.STATE_QOS)
        self._pub_shape = self.create_publisher(PointCloud2, topics.CLOT_SHAPE,
                                                qos.LATCHED_QOS)
        self._pub_markers = self.create_publisher(MarkerArray, topics.RIG_MARKERS,
                                                  qos.LATCHED_QOS)
        self._pub_diagnostics = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS,
                                                      qos.DIAGNOSTICS_QOS)
        self._subs = {
            topics.MAGNETS_JOINT_STATES: self.create_subscription(
                JointState, topics.MAGNETS_JOINT_STATES, self._on_joints, INPUT_QOS),
            topics.PUMP_FLOW_RATE: self.create_subscription(
                Float64, topics.PUMP_FLOW_RATE, self._on_flow, INPUT_QOS),
            topics.PUMP_LYTIC_CONCENTRATION: self.create_subscription(
                Float64, topics.PUMP_LYTIC_CONCENTRATION, self._on_concentration, INPUT_QOS),
        }
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._kick = self.create_timer(self._kick_period(), self._on_kick, clock=self._steady)
        self._kick.cancel()
        self._watchdog = self.create_timer(WATCHDOG_PERIOD_S, self._on_watchdog,
                                           clock=self._steady)
        # The 50 Hz outputs are published serialised (see clot_ros.log.cdr): the same bytes
        # as the message objects, at a third of the cost.
        self._cdr_clock = clock_template()
        self._cdr_pose = pose_template()
        self._cdr_twist = twist_template()
        self._cdr_wrench = wrench_template()
        if autostart:
            self.start()

    # -- start-up -------------------------------------------------------------------------
    def start(self, ready: Callable[[], bool] | None = None) -> None:
        """Begin the run once ``ready()`` (default: all matched) or after a few seconds."""
        if ready is not None:
            self._ready = ready
        self._start_requested_wall = time.monotonic()

    def _matched(self) -> bool:
        for pub in (self._pub_clock, self._pub_pose, self._pub_shape):
            if pub.get_subscription_count() < self.count_subscribers(pub.topic_name):
                return False
        return all(sub.get_publisher_count() >= self.count_publishers(topic)
                   for topic, sub in self._subs.items())

    def _begin(self) -> None:
        self.started = True
        self._wall_start = time.monotonic()
        self._window = (self._wall_start, 0)
        self.get_logger().info(
            f'running: real_time_factor {self.params["real_time_factor"]}, duration '
            f'{self.params["duration_s"]} s, seed {self.params["seed"]}')
        self._publish_tick()
        self._gate.open(0, wait=False)  # the input timers first fire at t_1
        self._rearm()

    # -- parameters -----------------------------------------------------------------------
    def _kick_period(self) -> float:
        factor = float(self.params['real_time_factor'])
        return 0.0 if factor <= 0.0 else TICK_PERIOD_S / factor

    def _on_params_changed(self, names: set[str]) -> None:
        if 'real_time_factor' in names:
            self.destroy_timer(self._kick)
            self._kick = self.create_timer(self._kick_period(), self._on_kick,
                                           clock=self._steady)
            self._kick_active = True
            self._window = (time.monotonic(), self.tick)
            if self.started and not self.finished:
                self._rearm()
            else:
                self._set_kick(False)
        self.get_logger().info(', '.join(f'{n} = {self.params[n]}' for n in sorted(names)))

    # -- inputs ---------------------------------------------------------------------------
    def _on_joints(self, msg: JointState) -> None:
        stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        if msg.position and msg.velocity and _finite(msg.position[0]) and _finite(
                msg.velocity[0]):
            self._joints.push(JointSample(stamp_ns, float(msg.position[0]),
                                          float(msg.velocity[0])))
        else:
            self.get_logger().warning('ignoring a joint state without finite position and '
                                      'velocity', throttle_duration_sec=5.0)
        self._gate.offer(topics.MAGNETS_JOINT_STATES, stamp_ns)
        self._try_advance()

    def _on_flow(self, msg: Float64) -> None:
        if _finite(msg.data) and msg.data >= 0.0:
            self._flow = float(msg.data)
        else:
            self.get_logger().warning(f'ignoring flow rate {msg.data}',
                                      throttle_duration_sec=5.0)
        self._gate.offer(topics.PUMP_FLOW_RATE)
        self._try_advance()

    def _on_concentration(self, msg: Float64) -> None:
        if _finite(msg.data) and msg.data >= 0.0:
            self._concentration = float(msg.data)
        else:
            self.get_logger().warning(f'ignoring lytic concentration {msg.data}',
                                      throttle_duration_sec=5.0)
        self._gate.offer(topics.PUMP_LYTIC_CONCENTRATION)
        self._try_advance()

    # -- stepping -------------------------------------------------------------------------
    def _on_kick(self) -> None:
        self._due = True
        self._try_advance()

    def _on_watchdog(self) -> None:
        if not self.started:
            if self._start_requested_wall is not None and (
                    self._ready() or time.monotonic() - self._start_requested_wall
                    > STARTUP_MATCH_TIMEOUT_S):
                self._begin()
            return
        self._try_advance()

    def _try_advance(self) -> None:
        if not self.started or self.finished:
            return
        missing = self._gate.missing(self._connected)
        if missing:
            if time.monotonic() - self._gate_wall < float(self.params['input_timeout_s']):
                self._set_kick(float(self.params['real_time_factor']) > 0.0)
                return
            self.late_inputs += 1
            self.get_logger().warning(
                f'no input on {", ".join(missing)} for t = {self.tick * TICK_PERIOD_S:.2f} s '
                f'after {self.params["input_timeout_s"]} s: going on without it',
                throttle_duration_sec=5.0)
        if float(self.params['real_time_factor']) > 0.0:
            if not self._due:
                return
        self._due = False
        t_ns = self.tick * TICK_NS
        joint = self._joints.at(t_ns)
        inputs = RigInputs(joint.angle_rad, joint.velocity_rad_per_s, joint.stamp_ns * 1e-9,
                           self._flow, self._concentration)
        self.state = self.sim.advance(TICK_PERIOD_S, inputs)
        self.tick += 1
        self._publish_tick()
        if self._duration_ns > 0 and self.tick * TICK_NS >= self._duration_ns:
            self._finish()
            return
        self._gate.open(self.tick * TICK_NS)
        self._rearm()

    def _rearm(self) -> None:
        self._gate_wall = time.monotonic()
        self._connected = {topic for topic, sub in self._subs.items()
                           if sub.get_publisher_count() > 0}
        if float(self.params['real_time_factor']) > 0.0:
            self._set_kick(True)
        else:
            # As fast as possible: the inputs' callbacks step the rig; the kick timer only
            # runs when there is nothing to wait for (it yields to the executor each tick).
            self._set_kick(not self._gate.missing(self._connected))

    def _set_kick(self, active: bool) -> None:
        if active and not self._kick_active:
            self._kick.reset()
        elif not active and self._kick_active:
            self._kick.cancel()
        self._kick_active = active

    def _finish(self) -> None:
        self.finished = True
        self._wall_end = time.monotonic()
        self._set_kick(False)
        self._watchdog.cancel()
        t_ns = self.tick * TICK_NS
        self._publish_shape(t_ns)
        self._publish_markers(t_ns)
        self._publish_volume()
        self._publish_diagnostics(t_ns)
        self.get_logger().info(f'finished after {self.sim_time_s:.2f} s of simulated time')
        self.finished_future.set_result(self.tick)

    # -- outputs --------------------------------------------------------------------------
    @property
    def sim_time_s(self) -> float:
        return self.tick * TICK_PERIOD_S

    @property
    def wall_time_s(self) -> float:
        if not self.started:
            return 0.0
        end = self._wall_end if self._wall_end is not None else time.monotonic()
        return end - self._wall_start

    def _publish_tick(self) -> None:
        t_ns = self.tick * TICK_NS
        self._pub_clock.publish(self._cdr_clock.pack(t_ns))
        s = self.state
        self._pub_pose.publish(self._cdr_pose.pack(
            t_ns, s.position_m.tolist() + s.orientation_xyzw.tolist()))
        self._pub_twist.publish(self._cdr_twist.pack(
            t_ns, s.linear_velocity_m_per_s.tolist() + s.angular_velocity_rad_per_s.tolist()))
        wrench = self._cdr_wrench
        self._pub_magnetic.publish(wrench.pack(
            t_ns, s.magnetic_force_n.tolist() + s.magnetic_torque_nm.tolist()))
        self._pub_contact.publish(wrench.pack(
            t_ns, s.contact_force_n.tolist() + s.contact_torque_nm.tolist()))
        if self.tick % VOLUME_EVERY_TICKS == 0:
            self._publish_volume()
        if self.tick % SHAPE_EVERY_TICKS == 0:
            self._publish_shape(t_ns)
        if self.tick % MARKERS_EVERY_TICKS == 0:
            self._publish_markers(t_ns)
        if self.tick % DIAGNOSTICS_EVERY_TICKS == 0:
            self._publish_diagnostics(t_ns)

    def _publish_volume(self) -> None:
        self._pub_volume.publish(Float64(data=float(self.state.clot_volume_mm3)))
        self._pub_rate.publish(Float64(data=float(self.state.removal_rate_mm3_per_min)))

    def _publish_shape(self, t_ns: int) -> None:
        header = Header(stamp=_stamp(t_ns), frame_id=topics.FRAME_ID)
        self._pub_shape.publish(to_point_cloud(self.sim.clot_shape(), header))

    def _publish_markers(self, t_ns: int) -> None:
        self._pub_markers.publish(rig_markers(self.sim, self.state, _stamp(t_ns)))

    def _publish_diagnostics(self, t_ns: int) -> None:
        now = time.monotonic()
        wall0, tick0 = self._window
        if now > wall0 and self.tick > tick0:
            self.achieved_real_time_factor = (self.tick - tick0) * TICK_PERIOD_S / (now - wall0)
        self._window = (now, self.tick)
        s = self.state
        simulation = DiagnosticStatus(name=f'{NODE_NAME}: simulation', hardware_id='rig_model')
        simulation.level = DiagnosticStatus.OK
        target = float(self.params['real_time_factor'])
        simulation.message = (f'{self.achieved_real_time_factor:.1f}x real time' +
                              (' (finished)' if self.finished else ''))
        if self.late_inputs:
            simulation.level = DiagnosticStatus.WARN
            simulation.message += f', {self.late_inputs} late inputs'
        simulation.values = [
            KeyValue(key='sim_time_s', value=f'{self.sim_time_s:.3f}'),
            KeyValue(key='real_time_factor', value=f'{target:g}'),
            KeyValue(key='achieved_real_time_factor',
                     value=f'{self.achieved_real_time_factor:.3f}'),
            KeyValue(key='late_inputs', value=str(self.late_inputs)),
            KeyValue(key='seed', value=str(self.params['seed'])),
        ]
        robot = DiagnosticStatus(name=f'{NODE_NAME}: robot', hardware_id='helical_robot')
        if s.stepped_out:
            robot.level = DiagnosticStatus.WARN
            robot.message = 'stepped out: the robot no longer follows the rotating field'
        else:
            robot.level = DiagnosticStatus.OK
            robot.message = 'rubbing the clot' if s.in_contact else 'following the field'
        robot.values = [
            KeyValue(key='stepped_out', value=str(bool(s.stepped_out)).lower()),
            KeyValue(key='in_contact', value=str(bool(s.in_contact)).lower()),
            KeyValue(key='clot_volume_mm3', value=f'{s.clot_volume_mm3:.4f}'),
            KeyValue(key='removal_rate_mm3_per_min', value=f'{s.removal_rate_mm3_per_min:.4f}'),
            KeyValue(key='field_at_robot_t', value=f'{_norm(s.field_at_robot_t):.6g}'),
        ]
        array = DiagnosticArray(status=[simulation, robot])
        array.header.stamp = _stamp(t_ns)
        self._pub_diagnostics.publish(array)


def clock_template() -> CdrTemplate:
    """``/clock``: rosgraph_msgs/Clock, stamp only."""
    return CdrTemplate(ClockMsg(), None, 0)


def _stamped(cls):
    msg = cls()
    msg.header.frame_id = topics.FRAME_ID
    return msg


def _set_pose(msg: PoseStamped, v) -> None:
    p, o = msg.pose.position, msg.pose.orientation
    p.x, p.y, p.z, o.x, o.y, o.z, o.w = v


def pose_template() -> CdrTemplate:
    """``/robot/pose``: position x, y, z, orientation x, y, z, w; frame ``catheter``."""
    return CdrTemplate(_stamped(PoseStamped), _set_pose, 7)


def _set_twist(msg: TwistStamped, v) -> None:
    a, b = msg.twist.linear, msg.twist.angular
    a.x, a.y, a.z, b.x, b.y, b.z = v


def twist_template() -> CdrTemplate:
    """``/robot/twist``: linear x, y, z, angular x, y, z; frame ``catheter``."""
    return CdrTemplate(_stamped(TwistStamped), _set_twist, 6)


def _set_wrench(msg: WrenchStamped, v) -> None:
    a, b = msg.wrench.force, msg.wrench.torque
    a.x, a.y, a.z, b.x, b.y, b.z = v


def wrench_template() -> CdrTemplate:
    """``/robot/*_wrench``: force x, y, z, torque x, y, z; frame ``catheter``."""
    return CdrTemplate(_stamped(WrenchStamped), _set_wrench, 6)


def _set_vector(target, values) -> None:
    target.x, target.y, target.z = float(values[0]), float(values[1]), float(values[2])


def _norm(values) -> float:
    return math.sqrt(sum(float(v) ** 2 for v in values))


def rig_markers(sim: RigSimulation, state: RigState, stamp: TimeMsg) -> MarkerArray:
    """Catheter, clot (equal-volume cylinder), robot and field arrow, frame ``catheter``."""
    config = sim.config
    shape = sim.clot_shape()
    radius = shape.radius_m
    header = Header(stamp=stamp, frame_id=topics.FRAME_ID)

    def marker(ns: str, kind: int, rgba: tuple[float, float, float, float]) -> Marker:
        m = Marker(header=header, ns=ns, id=0, type=kind, action=Marker.ADD)
        m.color.r, m.color.g, m.color.b, m.color.a = rgba
        m.frame_locked = True
        return m

    catheter = marker('catheter', Marker.CYLINDER, (0.7, 0.8, 0.9, 0.25))
    catheter.pose.position.x = shape.x_back_m - 0.5 * CATHETER_MARKER_LENGTH_M + 0.005
    _set_orientation(catheter, Z_TO_X)
    catheter.scale.x = catheter.scale.y = 2.0 * radius
    catheter.scale.z = CATHETER_MARKER_LENGTH_M

    clot = marker('clot', Marker.CYLINDER, (0.6, 0.05, 0.05, 0.9))
    length = max(state.clot_volume_mm3 * 1e-9 / (math.pi * radius ** 2), 1e-6)
    clot.pose.position.x = shape.x_back_m - 0.5 * length
    _set_orientation(clot, Z_TO_X)
    clot.scale.x = clot.scale.y = 2.0 * radius * 0.98
    clot.scale.z = length

    robot = marker('robot', Marker.CYLINDER, (0.3, 0.3, 0.35, 1.0))
    p, q = state.position_m, state.orientation_xyzw
    robot.pose.position.x, robot.pose.position.y, robot.pose.position.z = (
        float(p[0]), float(p[1]), float(p[2]))
    _set_orientation(robot, _multiply(tuple(float(v) for v in q), Z_TO_X))
    robot.scale.x = robot.scale.y = config.robot.head_diameter_m
    robot.scale.z = config.robot.head_length_m

    arrow = marker('field', Marker.ARROW, (0.1, 0.4, 1.0, 1.0))
    b = state.field_at_robot_t
    start = (float(p[0]), float(p[1]), float(p[2]))
    end = tuple(start[i] + FIELD_ARROW_M_PER_T * float(b[i]) for i in range(3))
    arrow.points = [_point(start), _point(end)]
    arrow.scale.x, arrow.scale.y, arrow.scale.z = 1e-4, 2e-4, 3e-4
    arrow.pose.orientation.w = 1.0
    return MarkerArray(markers=[catheter, clot, robot, arrow])


def _point(xyz) -> Point:
    return Point(x=xyz[0], y=xyz[1], z=xyz[2])


def _set_orientation(marker: Marker, xyzw) -> None:
    o = marker.pose.orientation
    o.x, o.y, o.z, o.w = (float(v) for v in xyzw)


def _multiply(a, b):
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz)


def main(args: list[str] | None = None) -> None:
    sys.exit(run_nodes(NODE_NAME, lambda context: [RobotSimNode(context=context)], args,
                       done=lambda nodes: nodes[0].finished_future))


if __name__ == '__main__':
    main()
