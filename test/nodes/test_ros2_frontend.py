"""The stand-in `ros2` (param set/get/list, topic list/echo) against a live magnet_driver."""

import re

import node_procs as procs
import pytest
from rclpy.clock import Clock, ClockType
from ros_domains import reserve_domain

from clot_ros.nodes.magnet_driver_node import MagnetDriverNode

pytestmark = pytest.mark.ros

DOMAIN = reserve_domain()


@pytest.fixture
def live_driver(rig_factory):
    rig = rig_factory(DOMAIN)
    driver = rig.add(MagnetDriverNode(context=rig.context))
    ticker = rig.clock_publisher()
    ticks = iter(range(1, 10 ** 9))
    ticker.create_timer(0.01, lambda: rig.publish_tick(next(ticks)),
                        clock=Clock(clock_type=ClockType.STEADY_TIME))
    rig.spin_in_background()
    return driver


def _ros2(*args: str):
    return procs.run(procs.ros2() + list(args), DOMAIN, timeout_s=60.0)


def test_param_set_changes_a_live_node_and_refusals_say_why(live_driver):
    result = _ros2('param', 'set', '/magnet_driver', 'frequency_hz', '40.0')
    assert result.stdout == 'Set parameter successful\n', result.stderr
    assert live_driver.params['frequency_hz'] == 40.0
    result = _ros2('param', 'set', '/magnet_driver', 'frequency_hz', '400.0')
    assert result.stderr.startswith('Setting parameter failed: '), result.stderr
    assert 'out of range' in result.stderr and result.stderr.count('\n') == 1
    assert live_driver.params['frequency_hz'] == 40.0
    result = _ros2('param', 'get', '/magnet_driver', 'frequency_hz')
    assert result.stdout == 'Double value is: 40.0\n'
    result = _ros2('param', 'get', '/magnet_driver', 'enabled', '--hide-type')
    assert result.stdout == 'True\n'
    result = _ros2('param', 'list', '/magnet_driver')
    assert '  frequency_hz\n' in result.stdout and '  ramp_hz_per_s\n' in result.stdout
    result = _ros2('param', 'set', '/no_such_node', 'x', '1', '--timeout', '0.5')
    assert result.returncode == 1 and result.stderr == 'Node not found\n'


def test_topic_echo_once_and_list(live_driver):
    result = _ros2('topic', 'echo', '/magnets/frequency_hz', '--once')
    assert result.returncode == 0, result.stderr
    assert re.fullmatch(r'data: -?\d+(\.\d+)?(e-?\d+)?\n---\n', result.stdout), result.stdout
    result = _ros2('topic', 'echo', '/magnets/joint_states', 'sensor_msgs/msg/JointState',
                   '--once', '--no-arr')
    assert "frame_id: ''" in result.stdout  # joint states are in no frame
    assert "name: '<sequence type: string, length: 2>'" in result.stdout
    assert "effort: '<sequence type: double, length: 2>'" in result.stdout
    result = _ros2('topic', 'list', '-t')
    assert '/magnets/joint_states [sensor_msgs/msg/JointState]\n' in result.stdout


def test_help_says_what_it_is():
    result = procs.run(procs.ros2() + ['--help'], DOMAIN)
    assert 'stand-in' in result.stdout and 'param' in result.stdout
