"""sim_node's nodes on simulated time share one /clock subscription and all follow it."""

import pytest
import rclpy
from rclpy.context import Context
from ros_domains import reserve_domain

from clot_ros.nodes import sim_node
from clot_ros.rig.lockstep import TICK_NS
from clot_ros.ros import runner, topics

pytestmark = pytest.mark.ros

DOMAIN = reserve_domain()


def test_one_clock_subscription_drives_every_sim_time_node(tmp_path):
    context = Context()
    rclpy.init(args=['--ros-args', '-p', 'duration_s:=0.4', '-p', 'real_time_factor:=0.0',
                     '-p', f'output_dir:={tmp_path}'], context=context, domain_id=DOMAIN)
    nodes = []
    try:
        nodes = sim_node.build(context)
        executor = runner.make_executor(context)
        for node in nodes:
            executor.add_node(node)
        typed_clock_subs = [s for n in nodes for s in n.subscriptions
                            if s.topic_name == topics.CLOCK and not s.raw]
        assert len(typed_clock_subs) == 1
        robot = sim_node.robot_of(nodes)
        runner.spin_until(executor, context, robot.finished_future)
        runner.drain(executor, context)
        assert robot.tick * TICK_NS == 400_000_000
        # Every node on simulated time (the idle foxglove_bridge is not: it drives nothing).
        on_sim_time = [n for n in nodes
                       if n is not robot and n.get_parameter('use_sim_time').value]
        assert {n.get_name() for n in on_sim_time} == {
            'magnet_driver', 'syringe_pump', 'virtual_camera', 'recorder', 'rate_controller'}
        for node in on_sim_time:
            assert node.get_clock().now().nanoseconds == robot.tick * TICK_NS, node.get_name()
        for node in nodes:
            if hasattr(node, 'close'):
                node.close()
    finally:
        for node in reversed(nodes):
            node.destroy_node()
        rclpy.try_shutdown(context=context)
