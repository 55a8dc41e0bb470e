"""``sim_node``: the whole rig in one process.

magnet_driver, syringe_pump, robot_sim, virtual_camera, recorder, foxglove_bridge (off
unless ``-p foxglove_port:=N``) and rate_controller (off unless ``-p control_mode:=seek`` or
``track``), each its own Node in one
rclpy context, on one executor (EventsExecutor), talking only over topics, exactly as when
they run as separate processes (``launch/rig.launch.py``). Parameters given with
``--ros-args -p name:=value`` reach every node that declares ``name`` (``-p
frequency_hz:=40.0`` sets the driver's set point, ``-p seed:=3`` robot_sim's and the
camera's seed); ``-p magnet_driver:frequency_hz:=40.0`` addresses one node.

The nodes on simulated time share one ``/clock`` subscription (:func:`share_clock`): in one
process each would otherwise take its own copy of every tick, the most frequent message of
the rig. Their clocks, stamps and timers are the same; ``use_sim_time`` is read at start-up.

Before it creates any node, sim_node looks for another rig's ``/clock`` ticking on its ROS
domain (:func:`clot_ros.ros.other_rig.no_ticking_clock`, a hidden node ``/_clock_check`` that
publishes nothing): if one ticks, it exits 2 with one line and has published nothing into
that rig. A ``/clock`` publisher that DDS lists but that sends nothing (a participant that
is gone) does not stop it.

robot_sim starts the clock once every node's publishers and subscriptions are matched. When
``duration_s`` (> 0) of simulated time has passed, sim_node lets the last messages arrive,
closes the recorder (finalising the MCAP log), prints one summary line on stdout and exits 0;
Ctrl-C and SIGTERM do the same (the summary then says where the run stopped). With ``-p
protocol:=FILE`` the protocol node runs the file (:mod:`clot_ros.nodes.protocol_node`): the
clock starts once its first settings are applied, and the run ends when it ends (exit 1 and
``protocol failed: <reason>`` in the summary if it failed). When the
recorder stops recording (a full disk: :attr:`RecorderNode.stopped_future`) the run ends
there too, the summary says ``recording stopped: <reason>`` and where the log reads to, and
the exit status is 1.
"""

from collections.abc import Sequence
import sys
from typing import Any

from rclpy.clock import ROSClock
from rclpy.context import Context
from rclpy.node import Node
from rclpy.task import Future

from clot_ros.nodes.foxglove_bridge_node import FoxgloveBridgeNode
from clot_ros.nodes.magnet_driver_node import MagnetDriverNode
from clot_ros.nodes.protocol_node import ProtocolNode
from clot_ros.nodes.rate_controller_node import RateControllerNode
from clot_ros.nodes.recorder_node import RecorderNode
from clot_ros.nodes.robot_sim_node import RobotSimNode, refused
from clot_ros.nodes.syringe_pump_node import SyringePumpNode
from clot_ros.nodes.virtual_camera_node import VirtualCameraNode
from clot_ros.rig.parameters import SimNodeParameters
from clot_ros.ros.other_rig import no_ticking_clock
from clot_ros.ros.parameters import NodeParameters, ParameterError, param_specs, unknown_overrides
from clot_ros.ros.rclpy_internals import time_source
from clot_ros.ros.rig_file import run_rig
from clot_ros.ros.runner import run_nodes, wait_until_ready
from clot_ros.ros.sim_time import stop_clock_watch

PROGRAM = 'sim_node'


def all_matched(nodes: Sequence[Node]) -> bool:
    """Return whether every publisher and subscription of ``nodes`` is matched."""
    for node in nodes:
        for pub in node.publishers:
            if pub.get_subscription_count() < node.count_subscribers(pub.topic_name):
                return False
        for sub in node.subscriptions:
            if sub.get_publisher_count() < node.count_publishers(sub.topic_name):
                return False
    return True


def share_clock(nodes: Sequence[Node]) -> int:
    """Drive the ROS clocks of every ``use_sim_time`` node from one ``/clock`` subscription.

    rclpy gives each node on simulated time a TimeSource with its own subscription to
    ``/clock``; here the first such node's TimeSource drives the other nodes' clocks (rclpy's
    ``TimeSource.attach_clock``) and theirs drop their subscriptions. Returns how many
    subscriptions were saved.
    """
    for node in nodes:  # robot_sim is in this process: no "no /clock" notices
        stop_clock_watch(node)
    on_sim_time = [n for n in nodes if time_source(n).ros_time_is_active]
    if len(on_sim_time) < 2:
        return 0
    shared = time_source(on_sim_time[0])
    for node in on_sim_time[1:]:
        time_source(node).detach_node()
        clock = node.get_clock()
        # A Node's clock is a ROSClock; attach_clock() raises this for any other clock.
        if not isinstance(clock, ROSClock):
            raise ValueError('Only clocks with type ROS_TIME can be attached.')
        shared.attach_clock(clock)
    return len(on_sim_time) - 1


class SimNodeSettings(Node):
    """Node ``sim_node``: sim_node's own parameters (``record``, ``camera``, ``rig_config``).

    ``rig``: the run's rig file, loaded once here and handed to every node.
    """

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(PROGRAM, **kwargs)
        self.rig = run_rig(self, None)
        self.params = NodeParameters(self, param_specs(SimNodeParameters) + self.rig.specs())
        self.settings = self.params.build(SimNodeParameters)


def build(context: Context, camera: bool = True, recorder: bool = True) -> list[Node]:
    """Create the rig's nodes in ``context`` (``camera``/``recorder`` False: without them).

    The parameters ``camera`` and ``record`` (``-p record:=false``) leave them out too.
    Raises :class:`~clot_ros.ros.other_rig.OtherRigRunning` (before any of them exists) when
    another rig's /clock ticks on this ROS domain.
    """
    with no_ticking_clock(context) as clock_silent:
        return _build(context, camera, recorder, clock_silent)


def _build(context: Context, camera: bool, recorder: bool,
           clock_silent: frozenset[bytes]) -> list[Node]:
    nodes: list[Node] = []
    try:
        # First: a bad protocol file (-p protocol:=FILE) stops sim_node before anything starts.
        protocol = ProtocolNode(in_rig=True, context=context)
        nodes.append(protocol)
        own = SimNodeSettings(context=context)
        nodes.append(own)
        camera = camera and own.settings.camera
        recorder = recorder and own.settings.record
        rig = own.rig  # one rig file for every node of the run
        nodes.append(MagnetDriverNode(rig=rig, context=context))
        nodes.append(SyringePumpNode(context=context))
        robot = RobotSimNode(autostart=False, rig=rig, clock_silent=clock_silent,
                             watch_clock=False, context=context)
        nodes.append(robot)
        if camera:
            nodes.append(VirtualCameraNode(rig=rig, context=context))
        if recorder:
            nodes.append(RecorderNode(rig=rig, context=context))
        # Off unless -p foxglove_port:=N (N >= 0): then no subscription, server or timer.
        nodes.append(FoxgloveBridgeNode(context=context))
        # Off unless -p control_mode:=seek|track: then no subscription and no timer.
        nodes.append(RateControllerNode(context=context))
        protocol.check_peers(nodes)
        # rclpy ignores a value no node declares: -p frequncy_hz:=30 would run at 35 Hz
        left_out = ((set() if camera else VirtualCameraNode.parameter_names())
                    | (set() if recorder else RecorderNode.parameter_names()))
        unknown = unknown_overrides(nodes, known=left_out)
        if unknown is not None:
            raise ParameterError(unknown)
    except BaseException:
        for node in reversed(nodes):
            node.destroy_node()
        raise
    share_clock(nodes)
    wait_until_ready(nodes)  # the camera's worker process: before the clock starts
    # The protocol's steps before its first wait are applied before the clock starts.
    robot.start(ready=lambda: all_matched(nodes) and protocol.clock_may_start())
    return nodes


def robot_of(nodes: Sequence[Node]) -> RobotSimNode:
    """Return the robot_sim node among ``nodes``."""
    return next(n for n in nodes if isinstance(n, RobotSimNode))


def recorder_of(nodes: Sequence[Node]) -> RecorderNode | None:
    """Return the recorder among ``nodes`` (None: a rig without one)."""
    return next((n for n in nodes if isinstance(n, RecorderNode)), None)


def protocol_of(nodes: Sequence[Node]) -> ProtocolNode | None:
    """Return the protocol node among ``nodes`` (None: a rig built without one)."""
    return next((n for n in nodes if isinstance(n, ProtocolNode)), None)


def camera_of(nodes: Sequence[Node]) -> VirtualCameraNode | None:
    """Return the virtual camera among ``nodes`` (None: a rig built without one)."""
    return next((n for n in nodes if isinstance(n, VirtualCameraNode)), None)


def run_end(nodes: Sequence[Node]) -> Future:
    """Return a future that completes at ``duration_s``, the recorder's or protocol's end."""
    end = Future()
    robot = robot_of(nodes)

    def complete(future: Future) -> None:
        if not end.done():
            end.set_result(future.result())

    def recording_stopped(future: Future) -> None:
        # The clock stops with the recording: at real_time_factor 0 the rig never idles, and
        # the runner's drain would go on simulating for seconds.
        robot.stop()
        complete(future)

    robot.finished_future.add_done_callback(complete)
    recorder = recorder_of(nodes)
    if recorder is not None:
        recorder.stopped_future.add_done_callback(recording_stopped)
    protocol = protocol_of(nodes)
    if protocol is not None and protocol.protocol is not None:
        # -p protocol:=FILE: the run ends with the protocol, as with the recording.
        protocol.finished_future.add_done_callback(recording_stopped)
    return end


def last_messages_recorded(nodes: Sequence[Node]) -> bool:
    """Whether the recorder holds every step record the protocol published.

    A protocol ends the run at its last step: that step's record is published in the same
    callback, and the nodes must not close before the recorder has it.
    """
    recorder = recorder_of(nodes)
    protocol = protocol_of(nodes)
    if recorder is None or protocol is None or protocol.protocol is None \
            or recorder.file.closed:
        return True  # no protocol file: the protocol node publishes nothing
    counts = recorder.counts()
    if protocol.step_topic not in counts:  # not a recorded topic
        return True
    return counts[protocol.step_topic] >= protocol.steps_published


def summary_line(nodes: Sequence[Node], completed: bool) -> str:
    """Return the one-line summary of a run (volumes, mean removal rate, log path)."""
    robot = robot_of(nodes)
    recorder = recorder_of(nodes)
    log_path = recorder.log_path if recorder is not None else None
    sim_s = robot.sim_time_s
    wall_s = robot.wall_time_s
    initial = robot.initial_volume_mm3
    final = robot.state.clot_volume_mm3
    rate = (final - initial) / (sim_s / 60.0) if sim_s > 0.0 else 0.0
    factor = f'{sim_s / wall_s:.1f}x real time' if wall_s > 0.0 else 'not started'
    if robot.late_inputs:
        first_s, missing = robot.late_ticks[0]
        factor += (f'; NOT deterministic: went on without an input at {robot.late_inputs} '
                   f'tick(s), first t = {first_s:.2f} s ({" ".join(missing)})')
    how = 'done' if completed else 'interrupted'
    log = log_path or 'none'
    protocol = protocol_of(nodes)
    if protocol is not None and protocol.failed:
        how = f'protocol failed: {protocol.failure}'
    camera = camera_of(nodes)
    if camera is not None and camera.worker_failure is not None:
        how = f'incomplete: {camera.worker_failure}; frames went on in the node thread'
    if recorder is not None and recorder.failure is not None:
        how = f'recording stopped: {recorder.failure}'
        if recorder.written_until_ns is not None:
            log += f' (reads to {recorder.written_until_ns / 1e9:.2f} s)'
    return (f'{PROGRAM}: {how}: {sim_s:.2f} s simulated in {wall_s:.2f} s ({factor}); '
            f'clot volume {initial:.3f} -> {final:.3f} mm3; mean removal rate '
            f'{rate:.4f} mm3/min; log {log}')


def main(args: list[str] | None = None) -> None:
    def finish(nodes: Sequence[Node], completed: bool) -> None:
        if robot_of(nodes).refusal is None:
            print(summary_line(nodes, completed), flush=True)

    def exit_code(nodes: Sequence[Node]) -> int:
        if robot_of(nodes).refusal is not None:
            recorder = recorder_of(nodes)
            if recorder is not None:  # no run, no log (it could hold the other rig's clock)
                recorder.discard()
            return refused(PROGRAM, robot_of(nodes))
        recorder = recorder_of(nodes)
        protocol = protocol_of(nodes)
        failed = protocol is not None and protocol.failed
        camera = camera_of(nodes)
        camera_failed = camera is not None and camera.worker_failure is not None
        recording_failed = recorder is not None and recorder.failure is not None
        return 1 if failed or camera_failed or recording_failed else 0

    sys.exit(run_nodes(PROGRAM, build, args, done=run_end, finish=finish, exit_code=exit_code,
                       delivered=last_messages_recorded))


if __name__ == '__main__':
    main()

