"""Simulated time of the rig's nodes: robot_sim's ``/clock`` only; a notice when it is missing.

Every rig node but robot_sim runs on simulated time (``use_sim_time`` true): stamps, log times
and timers of all nodes come from one clock. Wall-clock mode (``-p use_sim_time:=false``) is
refused at start-up with one line: a node on the wall clock would stamp its messages in another
time than the others (joint states in wall time against the pose in simulated time) and its
timers would no longer tick with robot_sim's lock-step.

A node on simulated time that sees no ``/clock`` for :data:`NO_CLOCK_S` wall seconds says so
once (INFO), naming robot_sim; again only after the clock has run and stopped once more (robot_sim
finished, the others stay up, as ROS nodes do: ``ros2 launch`` shuts them down with it).
"""

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter

from clot_ros.ros import rclpy_internals
from clot_ros.ros.topics import CLOCK

USE_SIM_TIME = 'use_sim_time'
NO_CLOCK_S = 5.0  # wall seconds without /clock before a node says so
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
        self.timer = node.create_timer(WATCH_PERIOD_S, self._check,
                                       clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _check(self) -> None:
        now_ns = self._node.get_clock().now().nanoseconds
        if now_ns != self._last_ns:
            self._last_ns = now_ns
            self._silent_s = 0.0
            self._said = False
            return
        self._silent_s += WATCH_PERIOD_S
        if self._silent_s >= NO_CLOCK_S and not self._said:
            self._said = True
            self._node.get_logger().info(
                f'no {CLOCK} for {self._silent_s:.0f} s: this node runs on simulated time, '
                f'which robot_sim publishes (ros2 run clot_ros robot_sim, or the whole rig: '
                f'sim_node); -p use_sim_time:=false (the wall clock) is not supported')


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
