"""``robot_sim``: the helical robot and the clot, stepped on simulated time; owns ``/clock``.

Wiring around :class:`clot_ros.physics.simulation.RigSimulation`: it converts the magnet joint
states and the pump's flow and concentration into ``RigInputs``, lets
:class:`clot_ros.rig.lockstep.LockstepScheduler` step the physics one tick (20 ms of simulated
time) at a time in lock-step with its input publishers, and publishes the state. Its outputs
depend only on the content of its inputs (stamps, values), never on their arrival times.

Published: its rows of the rig table (:data:`clot_ros.ros.topics.RIG_TOPICS`, docs/topics.md):
``/clock``, ``/robot/*`` (pose, twist, both wrenches every tick; ``/robot/stepped_out``,
std_msgs/Bool, at 1 Hz: the typed step-out signal the rate controller reads), ``/tf``
(catheter → robot), ``/tf_static`` (catheter → magnet_{1,2}_base, once),
``/robot_description`` (the URDF, :mod:`clot_ros.rig.urdf`), ``/clot/*`` (volume and removal
rate at 10 Hz, shape at 2 Hz), ``/rig/markers`` (2 Hz) and ``/diagnostics`` (1 Hz).

The wrenches act on the robot: force and torque (about the head's centre, the ``robot``
frame's origin) in the axes of the ``robot`` frame (:mod:`clot_ros.rig.frames`).

Subscribed: ``/magnets/joint_states`` (sensor_msgs/JointState; φ and ω of ``magnet_1``),
``/pump/flow_rate_ml_per_h`` and ``/pump/lytic_concentration_iu_per_ml`` (std_msgs/Float64),
all reliable with a deep queue (1000) so that a fast replay is never overwritten.
Before any input arrives the magnets are at rest (φ = 0, ω = 0) and the flow is 0.

Parameters: :class:`clot_ros.rig.parameters.RobotSimParameters` (``real_time_factor`` and
``input_timeout_s`` at run time; ``duration_s``, ``seed``, ``magnet_distance_m``,
``wait_for``, ``wait_for_timeout_s`` read-only) and ``rig_config`` (the rig file,
:mod:`clot_ros.ros.rig_file`). robot_sim never uses simulated
time itself: it is the clock.

Start: it refuses to start (:attr:`RobotSimNode.refusal`, one line, exit 2) when another rig's
``/clock`` ticks on this ROS domain (one rig per ROS domain: simulated time is domain-wide;
decided on ``/clock`` messages received, not on the graph:
:class:`clot_ros.ros.other_rig.ClockWatch`, which waits for discovery first); then it waits for
the ``wait_for`` nodes (refused after ``wait_for_timeout_s``), then until matched (at most
:data:`STARTUP_MATCH_TIMEOUT_S`). sim_node, and robot_sim's own ``main``, check before they
create any node (:func:`clot_ros.ros.other_rig.no_ticking_clock`), so that a refused rig
publishes nothing. A
``/clock`` publisher that appears later (not one found silent before the start) is an ERROR in
the log (once) and on ``/diagnostics``.
Topic names are relative (:func:`clot_ros.ros.topics.relative`): in the node's namespace.

``/diagnostics`` carries ``robot_sim: simulation`` (target and achieved real-time factor,
simulated time, late inputs) and ``robot_sim: robot`` (WARN while the robot has stepped out
of the rotating field, contact with the clot, clot volume), for people; programs read
``/robot/stepped_out``.
"""

from collections.abc import Callable
import math
import sys
import time
from typing import Any, cast

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
import numpy as np
from rclpy.clock import Clock, ClockType
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.task import Future
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState, PointCloud2
from std_msgs.msg import Bool, Float64, Header
from visualization_msgs.msg import MarkerArray

from clot_ros.compile_kernels import compile_notice
from clot_ros.physics.model import helix
from clot_ros.physics.simulation import RigInputs, RigSimulation, RigState
from clot_ros.rig import frames
from clot_ros.rig.lockstep import (
    TICK_PERIOD_S,
    JointQueue,
    JointSample,
    LockstepScheduler,
    tick_time_ns,
)
from clot_ros.rig.parameters import RobotSimParameters
from clot_ros.rig.scene import rig_scene
from clot_ros.rig.urdf import rig_urdf
from clot_ros.ros import qos, tf, topics
from clot_ros.ros.cdr import clock_template, pose_template, twist_template, wrench_template
from clot_ros.ros.messages import (
    diagnostic_array,
    diagnostic_status,
    rig_markers,
    time_msg,
    time_ns,
    to_point_cloud,
)
from clot_ros.ros.other_rig import ClockWatch, no_ticking_clock
from clot_ros.ros.other_rig import refusal as other_rig_refusal
from clot_ros.ros.parameters import NodeParameters, param_specs
from clot_ros.ros.rig_file import RunRig, run_rig
from clot_ros.ros.runner import run_nodes
from clot_ros.ros.topics import relative
from clot_ros.schema import ConfigError

NODE_NAME = 'robot_sim'
# Periods from the rig table (clot_ros.ros.topics.RIG_TOPICS); the rest are every tick.
VOLUME_EVERY_TICKS = topics.every_ticks(topics.CLOT_VOLUME)
SHAPE_EVERY_TICKS = topics.every_ticks(topics.CLOT_SHAPE)
MARKERS_EVERY_TICKS = topics.every_ticks(topics.RIG_MARKERS)
DIAGNOSTICS_EVERY_TICKS = topics.every_ticks(topics.DIAGNOSTICS)
STEPPED_OUT_EVERY_TICKS = topics.every_ticks(topics.ROBOT_STEPPED_OUT)
WATCHDOG_PERIOD_S = 0.05
# Input messages taken per subscription when the input timeout is up (a tick needs one each).
DRAIN_LIMIT = 100
# Late ticks whose time and topics are kept for /diagnostics and the summary (the count goes on).
MAX_LATE_TICKS_KEPT = 20


def late_inputs_text(late: list[tuple[float, tuple[str, ...]]], count: int) -> str:
    """``t=1.24 s /pump/flow_rate_ml_per_h; ...`` for the late ticks kept ('' if none)."""
    text = '; '.join(f't={t:.2f} s {" ".join(missing)}' for t, missing in late)
    return text + (f'; ... ({count - len(late)} more)' if count > len(late) else '')


def take_message(sub: Any) -> Any:
    """Take one message DDS holds for ``sub`` (None: none, or the subscription is gone)."""
    handle = getattr(sub, 'handle', None)
    if handle is None:
        return None
    try:
        with handle:
            taken = handle.take_message(sub.msg_type, sub.raw)
    except Exception:  # noqa: BLE001 - destroyed meanwhile
        return None
    return None if taken is None else taken[0]
HELIX_POINTS_PER_TURN = 24  # the tail's line strip in /rig/markers
STARTUP_MATCH_TIMEOUT_S = 3.0
# The scratch tick that loads the compiled kernels before the clock starts: 35 Hz, 10 ml/h.
WARM_UP_INPUTS = RigInputs(0.0, 2.0 * math.pi * 35.0, 0.0, 10.0, 1.0)
INPUTS_STAMPED = (topics.MAGNETS_JOINT_STATES,)
INPUTS_UNSTAMPED = (topics.PUMP_FLOW_RATE, topics.PUMP_LYTIC_CONCENTRATION)


class RobotSimNode(Node):
    """The robot and clot simulator; see the module docstring for topics and parameters.

    ``autostart=False`` leaves the clock at rest until :meth:`start` (sim_node starts it once
    every node of the process is matched). ``ready`` replaces the start-up check (default:
    this node's publishers and subscriptions are matched to everything discovered).
    ``clock_silent``: another rig's /clock was checked for in this context already
    (:func:`~clot_ros.ros.other_rig.no_ticking_clock`, before the node); the silent publishers
    it found. ``watch_clock`` False: no /clock subscription of its own until the start
    (sim_node: one /clock subscription per process); the check is then the one before.
    """

    def __init__(self, autostart: bool = True, rig: RunRig | None = None,
                 clock_silent: frozenset[bytes] | None = None, watch_clock: bool = True,
                 **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        if self.get_parameter('use_sim_time').value:
            self.get_logger().warning('robot_sim publishes /clock: ignoring use_sim_time')
            self.set_parameters([Parameter('use_sim_time', Parameter.Type.BOOL, False)])
        # The run's rig file (sim_node's, or rig_config's): the model and magnet_distance_m's
        # default.
        self.rig = run_rig(self, rig)
        config = self.rig.config
        self.params = NodeParameters(
            self, param_specs(RobotSimParameters, self.rig.defaults()) + self.rig.specs(),
            on_change=self._on_params_changed)
        settings = self.settings = self.params.build(RobotSimParameters)
        try:
            self.sim = RigSimulation(config, seed=settings.seed,
                                     magnet_distance_m=settings.magnet_distance_m)
            # Warm up on a scratch copy: the first advance loads (or, after a change of the
            # kernels, compiles) numba code, which must not stall the running clock.
            with compile_notice(self.get_logger().info):
                RigSimulation(config, seed=settings.seed,
                              magnet_distance_m=settings.magnet_distance_m).advance(
                    TICK_PERIOD_S, WARM_UP_INPUTS)
        except ValueError as exc:
            raise ConfigError(f'rig configuration: {exc}') from exc
        self.state: RigState = self.sim.state
        tail = helix(config)  # the tail's centre line, drawn in /rig/markers
        points = max(2, math.ceil(HELIX_POINTS_PER_TURN * tail.turns))
        self._helix_body_m = tail.point(np.linspace(0.0, 2.0 * math.pi * tail.turns, points))
        self.initial_volume_mm3 = self.state.clot_volume_mm3
        self.finished_future = Future()  # completes when duration_s has passed (or refused)
        self.refusal: str | None = None  # why robot_sim did not start (exit status 2)
        # Another rig's /clock: watched until this node's own clock starts (then its ticks
        # would count); a publisher that DDS lists but that sends nothing is no rig. Without a
        # subscription (watch_clock False) only the graph without the silent publishers, for
        # the runtime check.
        self._clock_watch = ClockWatch(self, time.monotonic(), silent=clock_silent or frozenset(),
                                       discovered=clock_silent is not None,
                                       subscribe=watch_clock)
        self._peers_seen_s: float | None = None
        self._clock_conflict_reported = False
        self._joints = JointQueue(JointSample(0, 0.0, 0.0))
        self._flow = 0.0
        self._concentration = 0.0
        self._window = (0.0, 0)  # (wall, tick) at the last diagnostics
        # (simulated s, missing topics) of the first ticks the rig went on without an input
        self.late_ticks: list[tuple[float, tuple[str, ...]]] = []
        self.achieved_real_time_factor = 0.0

        self._pub_clock = self.create_publisher(ClockMsg, topics.CLOCK, qos.of(topics.CLOCK))
        self._pub_pose = self.create_publisher(PoseStamped, relative(topics.ROBOT_POSE),
                                               qos.of(topics.ROBOT_POSE))
        self._pub_twist = self.create_publisher(TwistStamped, relative(topics.ROBOT_TWIST),
                                                qos.of(topics.ROBOT_TWIST))
        self._pub_magnetic = self.create_publisher(WrenchStamped,
                                                   relative(topics.ROBOT_MAGNETIC_WRENCH),
                                                   qos.of(topics.ROBOT_MAGNETIC_WRENCH))
        self._pub_contact = self.create_publisher(WrenchStamped,
                                                  relative(topics.ROBOT_CONTACT_WRENCH),
                                                  qos.of(topics.ROBOT_CONTACT_WRENCH))
        self._pub_stepped_out = self.create_publisher(Bool, relative(topics.ROBOT_STEPPED_OUT),
                                                      qos.of(topics.ROBOT_STEPPED_OUT))
        self._pub_volume = self.create_publisher(Float64, relative(topics.CLOT_VOLUME),
                                                 qos.of(topics.CLOT_VOLUME))
        self._pub_rate = self.create_publisher(Float64, relative(topics.CLOT_REMOVAL_RATE),
                                               qos.of(topics.CLOT_REMOVAL_RATE))
        self._pub_shape = self.create_publisher(PointCloud2, relative(topics.CLOT_SHAPE),
                                                qos.of(topics.CLOT_SHAPE))
        self._pub_markers = self.create_publisher(MarkerArray, relative(topics.RIG_MARKERS),
                                                  qos.of(topics.RIG_MARKERS))
        self._pub_diagnostics = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS,
                                                      qos.of(topics.DIAGNOSTICS))
        # TF: catheter -> robot every tick (serialised like the pose), the magnets' bases
        # once (latched), and the URDF (robot_state_publisher turns the magnets from it).
        self._cdr_tf = tf.robot_tf_template()
        tf_class = tf.tf_message_class()
        self._pub_tf = (None if tf_class is None else
                        self.create_publisher(tf_class, relative(topics.TF), qos.of(topics.TF)))
        self.static_frames = tf.StaticFrames(self)
        self.static_frames.send(frames.magnet_base_transforms(settings.magnet_distance_m), 0)
        self._pub_description = tf.create_robot_description_publisher(
            self, rig_urdf(config, settings.magnet_distance_m))
        self._subs = {
            topics.MAGNETS_JOINT_STATES: self.create_subscription(
                JointState, relative(topics.MAGNETS_JOINT_STATES), self._on_joints, qos.INPUT_QOS),
            topics.PUMP_FLOW_RATE: self.create_subscription(
                Float64, relative(topics.PUMP_FLOW_RATE), self._on_flow, qos.INPUT_QOS),
            topics.PUMP_LYTIC_CONCENTRATION: self.create_subscription(
                Float64, relative(topics.PUMP_LYTIC_CONCENTRATION), self._on_concentration,
                qos.INPUT_QOS),
        }
        self.scheduler = LockstepScheduler(
            INPUTS_STAMPED, INPUTS_UNSTAMPED, wall_clock_s=time.monotonic,
            connected_inputs=self._connected_inputs, advance=self._advance,
            publish=self._publish_tick, set_pacing=self._set_pacing, on_begin=self._on_begin,
            on_late=self._on_late, on_finish=self._on_finish, drain_inputs=self._drain_inputs,
            duration_ns=round(settings.duration_s * 1e9),
            real_time_factor=settings.real_time_factor,
            input_timeout_s=settings.input_timeout_s,
            startup_timeout_s=math.inf)  # _may_start() decides, timeouts included
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._pacing = self.create_timer(self._pacing_period(), self.scheduler.on_pacing_tick,
                                         clock=self._steady)
        self._pacing.cancel()
        self._watchdog = self.create_timer(WATCHDOG_PERIOD_S, self.scheduler.poll,
                                           clock=self._steady)
        # The 50 Hz outputs are published serialised (see clot_ros.ros.cdr): the same bytes
        # as the message objects, at a third of the cost.
        self._cdr_clock = clock_template()
        self._cdr_pose = pose_template()
        self._cdr_twist = twist_template()
        self._cdr_wrench = wrench_template(frames.ROBOT_FRAME)
        if autostart:
            self.start()

    # -- start-up -------------------------------------------------------------------------
    def start(self, ready: Callable[[], bool] | None = None) -> None:
        """Begin the run once ``ready()`` (default: all matched) or after a few seconds.

        Never while another rig's /clock ticks (refused: :attr:`refusal`), nor before the
        ``wait_for`` nodes run (refused after ``wait_for_timeout_s``).
        """
        matched = ready or self._matched
        started_s = time.monotonic()
        self.scheduler.request_start(lambda: self._may_start(matched, started_s))

    def _may_start(self, matched: Callable[[], bool], requested_s: float) -> bool:
        if self.refusal is not None:
            return False
        now = time.monotonic()
        verdict = self._clock_watch.verdict(now) if self._clock_watch.watching else False
        if verdict:
            self._refuse(other_rig_refusal(self._clock_watch.names()))
            return False
        if verdict is None:  # discovery not done, or a listed /clock not yet known as silent
            return False
        silent = self._clock_watch.new_silent_line()
        if silent is not None:
            self.get_logger().info(silent)
        missing = self.missing_peers()
        if missing:
            timeout = self.settings.wait_for_timeout_s
            if now - requested_s > timeout:
                self._refuse(f'wait_for: {", ".join(missing)} not running after {timeout:g} s '
                             f'(wait_for_timeout_s)')
            return False
        if self._peers_seen_s is None:
            self._peers_seen_s = now
        return matched() or now - self._peers_seen_s > STARTUP_MATCH_TIMEOUT_S

    def missing_peers(self) -> list[str]:
        """Return the ``wait_for`` nodes not (yet) in the ROS graph, resolved names."""
        running = {(ns.rstrip('/') + '/' + name)
                   for name, ns in self.get_node_names_and_namespaces()}
        wanted = [self.resolve_topic_name(n) for n in self.settings.wait_for if n]
        return [n for n in wanted if n not in running]

    def other_clock_publishers(self) -> str:
        """Name the other nodes that publish /clock ('' when robot_sim is alone).

        Publishers found silent before the start (a destroyed participant DDS still listed)
        are left out.
        """
        return self._clock_watch.names()

    def _refuse(self, reason: str) -> None:
        """Never start (before the clock runs); the run's future completes at once."""
        self.refusal = reason
        self._watchdog.cancel()
        if not self.finished_future.done():
            self.finished_future.set_result(None)

    def _check_clock_alone(self) -> str:
        """Report (ERROR, once in the log) another /clock publisher that appeared later."""
        others = self.other_clock_publishers()
        if others and not self._clock_conflict_reported:
            self._clock_conflict_reported = True
            self.get_logger().error(
                f'another node publishes {topics.CLOCK} on this ROS domain ({others}): two '
                f'rigs share simulated time and corrupt each other; one rig per ROS_DOMAIN_ID')
        elif not others:
            self._clock_conflict_reported = False
        return others

    def stop(self) -> None:
        """End the run at the next tick (sim_node: the recording stopped)."""
        self.scheduler.stop_after_next_tick()

    def _matched(self) -> bool:
        for pub in (self._pub_clock, self._pub_pose, self._pub_shape):
            if pub.get_subscription_count() < self.count_subscribers(pub.topic_name):
                return False
        return all(sub.get_publisher_count() >= self.count_publishers(sub.topic_name)
                   for sub in self._subs.values())

    def _on_begin(self) -> None:
        self._clock_watch.close()  # from now on /clock carries this node's own ticks
        self._window = (time.monotonic(), 0)
        settings = self.settings
        self.get_logger().info(
            f'running: real_time_factor {settings.real_time_factor}, duration '
            f'{settings.duration_s} s, seed {settings.seed}')

    # -- parameters -----------------------------------------------------------------------
    def _pacing_period(self) -> float:
        factor = self.settings.real_time_factor
        return 0.0 if factor <= 0.0 else TICK_PERIOD_S / factor

    def _on_params_changed(self, names: set[str]) -> None:
        self.settings = self.params.build(RobotSimParameters)
        self.scheduler.input_timeout_s = self.settings.input_timeout_s
        if 'real_time_factor' in names:
            self.destroy_timer(self._pacing)
            self._pacing = self.create_timer(self._pacing_period(),
                                             self.scheduler.on_pacing_tick, clock=self._steady)
            self._window = (time.monotonic(), self.scheduler.tick)
            self.scheduler.set_real_time_factor(self.settings.real_time_factor)
        self.get_logger().info(', '.join(f'{n} = {self.params[n]}' for n in sorted(names)))

    def _set_pacing(self, active: bool) -> None:
        if active:
            self._pacing.reset()
        else:
            self._pacing.cancel()

    # -- inputs ---------------------------------------------------------------------------
    def _drain_inputs(self) -> None:
        """Hand the input messages DDS holds for us (not yet delivered) to their callbacks."""
        for sub in self._subs.values():
            for _ in range(DRAIN_LIMIT):
                msg = take_message(sub)
                if msg is None:
                    break
                sub.callback(msg)

    def _connected_inputs(self) -> set[str]:
        return {topic for topic, sub in self._subs.items() if sub.get_publisher_count() > 0}

    def _on_joints(self, msg: JointState) -> None:
        stamp_ns = time_ns(msg.header.stamp)
        if msg.position and msg.velocity and math.isfinite(msg.position[0]) and \
                math.isfinite(msg.velocity[0]):
            self._joints.push(JointSample(stamp_ns, float(msg.position[0]),
                                          float(msg.velocity[0])))
        else:
            self.get_logger().warning('ignoring a joint state without finite position and '
                                      'velocity', throttle_duration_sec=5.0)
        self.scheduler.offer(topics.MAGNETS_JOINT_STATES, stamp_ns)

    def _on_flow(self, msg: Float64) -> None:
        if math.isfinite(msg.data) and msg.data >= 0.0:
            self._flow = float(msg.data)
        else:
            self.get_logger().warning(f'ignoring flow rate {msg.data}',
                                      throttle_duration_sec=5.0)
        self.scheduler.offer(topics.PUMP_FLOW_RATE)

    def _on_concentration(self, msg: Float64) -> None:
        if math.isfinite(msg.data) and msg.data >= 0.0:
            self._concentration = float(msg.data)
        else:
            self.get_logger().warning(f'ignoring lytic concentration {msg.data}',
                                      throttle_duration_sec=5.0)
        self.scheduler.offer(topics.PUMP_LYTIC_CONCENTRATION)

    # -- stepping -------------------------------------------------------------------------
    def _advance(self, tick: int) -> None:
        joint = self._joints.at(tick_time_ns(tick))
        inputs = RigInputs(joint.angle_rad, joint.velocity_rad_per_s, joint.stamp_ns * 1e-9,
                           self._flow, self._concentration)
        self.state = self.sim.advance(TICK_PERIOD_S, inputs)

    def _on_late(self, missing: list[str], tick: int) -> None:
        if len(self.late_ticks) < MAX_LATE_TICKS_KEPT:
            self.late_ticks.append((tick * TICK_PERIOD_S, tuple(missing)))
        self.get_logger().warning(
            f'no input on {", ".join(missing)} for t = {tick * TICK_PERIOD_S:.2f} s '
            f'after {self.settings.input_timeout_s} s: going on without it',
            throttle_duration_sec=5.0)

    def _on_finish(self, tick: int) -> None:
        self._watchdog.cancel()
        t_ns = tick_time_ns(tick)
        self._publish_shape(t_ns)
        self._publish_markers(t_ns)
        self._publish_volume()
        self._publish_stepped_out()
        self._publish_diagnostics(t_ns)
        self.get_logger().info(f'finished after {self.sim_time_s:.2f} s of simulated time')
        if not self.finished_future.done():  # else: refused (another /clock) meanwhile
            self.finished_future.set_result(tick)

    # -- outputs --------------------------------------------------------------------------
    @property
    def tick(self) -> int:
        return self.scheduler.tick

    @property
    def started(self) -> bool:
        return self.scheduler.started

    @property
    def finished(self) -> bool:
        return self.scheduler.finished

    @property
    def late_inputs(self) -> int:
        return self.scheduler.late_inputs

    @property
    def sim_time_s(self) -> float:
        return self.scheduler.sim_time_s

    @property
    def wall_time_s(self) -> float:
        return self.scheduler.wall_time_s

    def _publish_tick(self, tick: int) -> None:
        t_ns = tick_time_ns(tick)
        self._pub_clock.publish(self._cdr_clock.pack(t_ns))
        s = self.state
        pose = s.position_m.tolist() + s.orientation_xyzw.tolist()
        self._pub_pose.publish(self._cdr_pose.pack(t_ns, pose))
        if self._pub_tf is not None and self._cdr_tf is not None:
            self._pub_tf.publish(self._cdr_tf.pack(t_ns, pose))
        self._pub_twist.publish(self._cdr_twist.pack(
            t_ns, s.linear_velocity_m_per_s.tolist() + s.angular_velocity_rad_per_s.tolist()))
        # The wrenches in the robot's axes (the physics gives them in the catheter's).
        magnetic_and_contact = frames.all_into(
            pose[3:], s.magnetic_force_n.tolist(), s.magnetic_torque_nm.tolist(),
            s.contact_force_n.tolist(), s.contact_torque_nm.tolist())
        wrench = self._cdr_wrench
        self._pub_magnetic.publish(wrench.pack(t_ns, magnetic_and_contact[:6]))
        self._pub_contact.publish(wrench.pack(t_ns, magnetic_and_contact[6:]))
        if tick % VOLUME_EVERY_TICKS == 0:
            self._publish_volume()
        if tick % SHAPE_EVERY_TICKS == 0:
            self._publish_shape(t_ns)
        if tick % MARKERS_EVERY_TICKS == 0:
            self._publish_markers(t_ns)
        if tick % STEPPED_OUT_EVERY_TICKS == 0:
            self._publish_stepped_out()
        if tick % DIAGNOSTICS_EVERY_TICKS == 0:
            self._publish_diagnostics(t_ns)

    def _publish_stepped_out(self) -> None:
        self._pub_stepped_out.publish(Bool(data=bool(self.state.stepped_out)))

    def _publish_volume(self) -> None:
        self._pub_volume.publish(Float64(data=float(self.state.clot_volume_mm3)))
        self._pub_rate.publish(Float64(data=float(self.state.removal_rate_mm3_per_min)))

    def _publish_shape(self, t_ns: int) -> None:
        header = Header(stamp=time_msg(t_ns), frame_id=topics.FRAME_ID)
        self._pub_shape.publish(to_point_cloud(self.sim.clot_shape(), header))

    def _publish_markers(self, t_ns: int) -> None:
        s, robot = self.state, self.sim.config.robot
        scene = rig_scene(self.sim.clot_shape(), s.clot_volume_mm3, s.position_m,
                          s.orientation_xyzw, s.field_at_robot_t, robot.head_diameter_m,
                          robot.head_length_m, self._helix_body_m, robot.tail_wire_diameter_m)
        self._pub_markers.publish(rig_markers(scene, time_msg(t_ns), topics.FRAME_ID))

    def _publish_diagnostics(self, t_ns: int) -> None:
        now = time.monotonic()
        wall0, tick0 = self._window
        if now > wall0 and self.tick > tick0:
            self.achieved_real_time_factor = (self.tick - tick0) * TICK_PERIOD_S / (now - wall0)
        self._window = (now, self.tick)
        s = self.state
        level = DiagnosticStatus.WARN if self.late_inputs else DiagnosticStatus.OK
        message = (f'{self.achieved_real_time_factor:.1f}x real time' +
                   (' (finished)' if self.finished else ''))
        if self.late_inputs:
            message += f', {self.late_inputs} late inputs'
        other_clocks = self._check_clock_alone()
        if other_clocks:
            level = DiagnosticStatus.ERROR
            message = f'another {topics.CLOCK} publisher on this ROS domain: {other_clocks}'
        simulation = diagnostic_status(f'{NODE_NAME}: simulation', 'rig_model', level, message, {
            'sim_time_s': f'{self.sim_time_s:.3f}',
            'real_time_factor': f'{self.settings.real_time_factor:g}',
            'achieved_real_time_factor': f'{self.achieved_real_time_factor:.3f}',
            'late_inputs': str(self.late_inputs),
            'late_inputs_at': late_inputs_text(self.late_ticks, self.late_inputs),
            'seed': str(self.settings.seed)})
        if s.stepped_out:
            level = DiagnosticStatus.WARN
            message = 'stepped out: the robot no longer follows the rotating field'
        else:
            level = DiagnosticStatus.OK
            message = 'rubbing the clot' if s.in_contact else 'following the field'
        robot = diagnostic_status(f'{NODE_NAME}: robot', 'helical_robot', level, message, {
            'stepped_out': str(bool(s.stepped_out)).lower(),
            'in_contact': str(bool(s.in_contact)).lower(),
            'clot_volume_mm3': f'{s.clot_volume_mm3:.4f}',
            'removal_rate_mm3_per_min': f'{s.removal_rate_mm3_per_min:.4f}',
            'field_at_robot_t': f'{math.hypot(*(float(v) for v in s.field_at_robot_t)):.6g}'})
        self._pub_diagnostics.publish(diagnostic_array(t_ns, [simulation, robot]))


def refused(program: str, robot: 'RobotSimNode') -> int:
    """Exit status of a run that ended: 2 with one line when robot_sim refused to start."""
    if robot.refusal is None:
        return 0
    print(f'{program}: error: {robot.refusal}', file=sys.stderr)
    return 2


def _standalone(context: Context) -> list[Node]:
    """Build the one RobotSimNode, after another rig's /clock was checked for (none ticks).

    Refused before the node exists (:class:`~clot_ros.ros.other_rig.OtherRigRunning`): its
    /clock publisher never appears in the running rig's graph. Its own watch goes on until
    its clock starts (a rig that starts meanwhile).
    """
    with no_ticking_clock(context) as silent:
        return [RobotSimNode(clock_silent=silent, context=context)]


def main(args: list[str] | None = None) -> None:
    # The one node is the RobotSimNode built here.
    sys.exit(run_nodes(NODE_NAME, _standalone, args,
                       done=lambda nodes: cast(RobotSimNode, nodes[0]).finished_future,
                       exit_code=lambda nodes: refused(NODE_NAME, cast(RobotSimNode, nodes[0]))))


if __name__ == '__main__':
    main()
