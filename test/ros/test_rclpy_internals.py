"""What clot_ros relies on in rclpy's private API still holds (clot_ros.ros.rclpy_internals).

Each test fails loudly, naming the attribute, when an rclpy release changes it.
"""

import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.time_source import TimeSource
from ros_domains import reserve_domain

from clot_ros.ros import rclpy_internals
from clot_ros.ros.runner import make_executor

pytestmark = pytest.mark.ros
DOMAIN = reserve_domain()


@pytest.fixture
def context():
    context = Context()
    rclpy.init(args=['--ros-args', '-p', 'answer:=42', '-p', 'use_sim_time:=true'],
               context=context, domain_id=DOMAIN)
    yield context
    rclpy.try_shutdown(context=context)


def test_parameter_overrides_are_the_start_up_values(context):
    node = Node('overrides', context=context)
    try:
        overrides = rclpy_internals.parameter_overrides(node)
        assert overrides['answer'].value == 42
        assert rclpy_internals.has_parameter_override(node, 'use_sim_time')
        assert not rclpy_internals.has_parameter_override(node, 'question')
        rclpy_internals.set_parameter_override(
            node, Parameter('answer', Parameter.Type.DOUBLE, 42.0))
        assert node.declare_parameter('answer', 0.0).value == 42.0  # rclpy applied it
    finally:
        node.destroy_node()


def test_time_source_drives_the_node_clock(context):
    node = Node('clocked', context=context)
    try:
        source = rclpy_internals.time_source(node)
        assert isinstance(source, TimeSource)
        assert source.ros_time_is_active  # use_sim_time:=true reached it
        assert node.get_clock().ros_time_is_active
    finally:
        node.destroy_node()


class _Told(rclpy_internals.ExecutorAwareNode):
    def __init__(self, **kwargs) -> None:
        super().__init__('told', **kwargs)
        self.told: list[object] = []

    def on_executor_changed(self, executor) -> None:
        self.told.append(executor)


@pytest.mark.parametrize('make', [make_executor, SingleThreadedExecutor])
def test_executor_aware_node_is_told_when_added(context, make):
    node = _Told(context=context)
    executor = make(context=context)
    try:
        executor.add_node(node)
        assert node.told and node.told[-1] is executor
        assert node.executor is executor
        assert rclpy_internals.delivers_message_info(executor) == (make is not make_executor)
    finally:
        executor.shutdown()
        node.destroy_node()
