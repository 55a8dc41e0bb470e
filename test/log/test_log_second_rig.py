"""The recorder warns about a second rig only when a second /clock ticks, not on a graph entry.

A second /clock publisher that sends nothing (what a participant that is gone but still listed
looks like) is no rig: no warning. Once the recorded /clock goes back in time (the second
clock ticks, here at t = 0 while the rig is at 1 s and more) it warns. The second publisher is
a node of another context (its own participant); everything is destroyed in ``finally``.
"""

import time

from builtin_interfaces.msg import Time
from fake_rig import FakeRig, make_context, spin_until
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock

from clot_ros.nodes.recorder_node import HOUSEKEEPING_PERIOD_S, RecorderNode
from clot_ros.ros import qos, topics

pytestmark = pytest.mark.ros
CHECK_PERIOD_S = 10 * HOUSEKEEPING_PERIOD_S  # the recorder looks at /clock's publishers


def test_a_silent_second_clock_is_no_second_rig_a_ticking_one_is(tmp_path, domain):
    context = make_context(domain)
    other_context = make_context(domain)
    executor = SingleThreadedExecutor(context=context)
    nodes: list[Node] = []
    try:
        recorder = RecorderNode(context=context, parameter_overrides=[
            Parameter('output_dir', value=str(tmp_path))])
        rig = FakeRig(context)
        nodes = [recorder, *rig.nodes]
        for node in nodes:
            executor.add_node(node)
        other = Node('other_rig_clock', context=other_context)
        nodes.append(other)
        other_clock = other.create_publisher(Clock, topics.CLOCK, qos.of(topics.CLOCK))

        def step() -> None:
            rig.step()
        rig.sim.create_timer(0.01, step)
        assert spin_until(executor, lambda: recorder.count_publishers(topics.CLOCK) == 2
                          and rig.step_index > 100, 60.0)
        # several of the recorder's checks with both publishers listed, the second one silent
        end = time.monotonic() + 4 * CHECK_PERIOD_S
        spin_until(executor, lambda: time.monotonic() > end, 30.0)
        assert not recorder.second_rig

        def other_ticks() -> bool:
            other_clock.publish(Clock(clock=Time(sec=0, nanosec=10_000_000)))
            return recorder.second_rig
        assert spin_until(executor, other_ticks, 60.0)
    finally:
        for node in reversed(nodes):
            node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown(context=other_context)
        rclpy.try_shutdown(context=context)
