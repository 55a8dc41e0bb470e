"""Simulated time of the rig's nodes: robot_sim's ``/clock`` only; a notice when it is missing.

Every rig node but robot_sim runs on simulated time (``use_sim_time`` true): stamps, log times
and timers of all nodes come from one clock. Wall-clock mode (``-p use_sim_time:=false``) is
refused at start-up with one line: a node on the wall clock would stamp its messages in another
time than the others (joint states in wall time against the pose in simulated time) and its
timers would no longer tick with robot_sim's lock-step.

A node on simulated time says once (INFO) that no ``/clock`` comes, and how to start robot_sim,
when there really is none: no ``/clock`` message and no clock source on the domain (neither a
``/clock`` publisher nor a node named robot_sim, which may still be loading its kernels or
waiting for its ``wait_for`` peers) for :data:`NO_CLOCK_S` wall seconds, and at start-up for
at least :data:`STARTUP_NO_CLOCK_S` (robot_sim's process may come up later than the node's, on
a busy machine by many seconds). So a normal start of the rig says nothing. Again only after
the clock has run and stopped once more (robot_sim finished, the others stay up, as ROS nodes
do: ``ros2 launch`` shuts them down with it).
"""

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter

from clot_ros.ros import rclpy_internals
from clot_ros.ros.topics import CLOCK

USE_SIM_TIME = 'use_sim_time'
NO_CLOCK_S = 5.0  # wall seconds without /clock and without a clock source before a notice
STARTUP_NO_CLOCK_S = 20.0  # the same, before the node has seen any clock or clock source
CLOCK_NODE = 'robot_sim'
WATCH_PERIOD_S = 1.0
_WATCH_ATTRIBUTE = '_clot_ros_clock_watch'


class WallClockRefused(ValueError):
    """``use_sim_time:=false`` given to a rig node; the message is one line for the user."""


def use_simulated_time(node: Node) -> None:
    """Put ``node`` on simulated time, refuse ``use_sim_time:=false``, watch for ``/clock``."""
    if rclpy_internals.has_parameter_override(node, USE_SIM_TIME):
        if not node.get_parameter(USE_SIM_TIME).value:
            raise WallClockRefused(
                f'{node.get_name()}: use_sim_time:=false is not supported: the rig runs on '
                f"robot_sim's simulated {CLOCK} only (one clock for every stamp, log time and "
                f'timer); leave use_sim_time at true and run robot_sim or sim_node')
    else:
        node.set_parameters([Parameter(USE_SIM_TIME, Parameter.Type.BOOL, True)])
    watch_clock(node)


class _ClockWatch:
    def __init__(self, node: Node) -> None:
        self._node = node
        self._last_ns = node.get_clock().now().nanoseconds
        self._silent_s = 0.0
        self._said = False
        self._seen_source = False  # a /clock message, publisher or robot_sim node seen
        self.timer = node.create_timer(WATCH_PERIOD_S, self._check,
                                       clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _clock_source(self) -> bool:
        """Whether something on the domain publishes /clock or soon will (robot_sim)."""
        node = self._node
        return node.count_publishers(CLOCK) > 0 or any(
            name == CLOCK_NODE for name, _ in node.get_node_names_and_namespaces())

    def _check(self) -> None:
        now_ns = self._node.get_clock().now().nanoseconds
        if now_ns != self._last_ns:
            self._last_ns = now_ns
            self._silent_s = 0.0
            self._said = False
            self._seen_source = True
            return
        if self._clock_source():
            self._seen_source = True
            self._silent_s = 0.0  # the clock is coming: robot_sim starts or waits for peers
            return
        self._silent_s += WATCH_PERIOD_S
        limit = NO_CLOCK_S if self._seen_source else STARTUP_NO_CLOCK_S
        if self._silent_s >= limit and not self._said:
            self._said = True
            self._node.get_logger().info(
                f'no {CLOCK} for {self._silent_s:.0f} s and no node publishes it: this node '
                f'runs on simulated time, which robot_sim publishes; start robot_sim (ros2 run '
                f'clot_ros robot_sim) or the whole rig (ros2 run clot_ros sim_node, or ros2 '
                f'launch clot_ros rig.launch.py)')


def watch_clock(node: Node) -> None:
    """Say once (INFO) when ``node`` sees no ``/clock`` for :data:`NO_CLOCK_S` seconds."""
    if getattr(node, _WATCH_ATTRIBUTE, None) is None:
        setattr(node, _WATCH_ATTRIBUTE, _ClockWatch(node))


def stop_clock_watch(node: Node) -> None:
    """No ``/clock`` message for ``node`` (sim_node: robot_sim is in the same process)."""
    watch = getattr(node, _WATCH_ATTRIBUTE, None)
    if watch is not None:
        node.destroy_timer(watch.timer)
        setattr(node, _WATCH_ATTRIBUTE, None)
