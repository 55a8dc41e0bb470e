"""magnet_driver on real DDS: ramp after a live parameter change, φ advancing at 2πf, refusals."""

import math

import pytest
from rcl_interfaces.srv import SetParameters
from rclpy.node import Node
from rclpy.parameter import Parameter
from ros_domains import reserve_domain
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from clot_ros.nodes.magnet_driver_node import MagnetDriverNode
from clot_ros.rig.lockstep import TICK_PERIOD_S
from clot_ros.ros import qos, topics
from clot_ros.ros.parameters import ParameterError

pytestmark = pytest.mark.ros

DOMAIN = reserve_domain()


def _driver_rig(rig_factory, **params):
    rig = rig_factory(DOMAIN)
    overrides = [Parameter(k, value=v) for k, v in params.items()]
    driver = rig.add(MagnetDriverNode(context=rig.context, parameter_overrides=overrides))
    listener = rig.add(Node('test_listener', context=rig.context))
    joints, frequencies = [], []
    subs = [listener.create_subscription(JointState, topics.MAGNETS_JOINT_STATES,
                                         joints.append, qos.STATE_QOS),
            listener.create_subscription(Float64, topics.MAGNETS_FREQUENCY,
                                         lambda m: frequencies.append(m.data), qos.STATE_QOS)]
    assert rig.spin_until(lambda: rig.matched(topics.CLOCK) and
                          all(sub.get_publisher_count() >= 1 for sub in subs))
    return rig, driver, joints, frequencies


def _step(rig, joints, ticks: int) -> None:
    """Advance /clock tick by tick, each time waiting for the driver's joint state."""
    for _ in range(ticks):
        rig.publish_tick(rig.tick + 1)
        want = rig.tick
        assert rig.spin_until(lambda want=want: joints and _tick_of(joints[-1]) == want, 5.0), (
            f'no joint state for tick {want}')


def _tick_of(msg: JointState) -> int:
    ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
    return round(ns * 1e-9 / TICK_PERIOD_S)


def test_joint_angles_advance_at_two_pi_f(rig_factory):
    rig, _driver, joints, _ = _driver_rig(rig_factory, frequency_hz=35.0, ramp_hz_per_s=0.0)
    _step(rig, joints, 12)
    assert joints[-1].name == ['magnet_1', 'magnet_2']
    assert joints[-1].header.frame_id == ''  # joint states are in no frame
    assert list(joints[-1].effort) == [0.0, 0.0]  # no robot pose yet: no load
    steady = joints[-10:]
    for previous, current in zip(steady, steady[1:]):
        advance = (current.position[0] - previous.position[0]) % (2.0 * math.pi)
        expected = (2.0 * math.pi * 35.0 * TICK_PERIOD_S) % (2.0 * math.pi)
        assert advance == pytest.approx(expected, abs=1e-9)
        assert current.velocity[0] == pytest.approx(2.0 * math.pi * 35.0)
        assert current.position[0] == current.position[1]


def test_frequency_ramps_to_new_set_point_after_live_change(rig_factory):
    rig, driver, joints, frequencies = _driver_rig(rig_factory, frequency_hz=10.0,
                                                   ramp_hz_per_s=20.0)
    _step(rig, joints, 30)  # 0.6 s: 10 Hz reached after 0.5 s
    assert rig.spin_until(lambda: frequencies and frequencies[-1] == pytest.approx(10.0))
    # A live change through the parameter service, as `ros2 param set` does.
    client = rig.add(Node('test_param_client', context=rig.context)).create_client(
        SetParameters, '/magnet_driver/set_parameters')
    assert rig.spin_until(client.service_is_ready)
    future = client.call_async(SetParameters.Request(
        parameters=[Parameter('frequency_hz', value=30.0).to_parameter_msg()]))
    assert rig.spin_until(future.done)
    assert future.result().results[0].successful
    _step(rig, joints, 25)  # 0.5 s at 20 Hz/s: 10 -> 20 Hz
    midway = joints[-1].velocity[0] / (2.0 * math.pi)
    assert 15.0 < midway < 25.0, midway
    _step(rig, joints, 40)  # 1.3 s in all: at the set point
    assert joints[-1].velocity[0] / (2.0 * math.pi) == pytest.approx(30.0)
    assert driver.drive.frequency_hz == pytest.approx(30.0)
    assert rig.spin_until(lambda: frequencies[-1] == pytest.approx(30.0))
    # Monotonic ramp, never overshooting.
    speeds = [j.velocity[0] / (2.0 * math.pi) for j in joints]
    assert all(b >= a - 1e-9 for a, b in zip(speeds, speeds[1:]))
    assert max(speeds) <= 30.0 + 1e-9


@pytest.mark.parametrize('name, value, reason', [
    ('frequency_hz', 150.0, 'out of range'),
    ('frequency_hz', float('nan'), 'frequency_hz'),
    ('frequency_hz', float('inf'), 'frequency_hz'),
    ('frequency_hz', 'fast', 'Wrong parameter type'),
    ('ramp_hz_per_s', -1.0, 'out of range'),
    ('enabled', 1.0, 'Wrong parameter type'),
    ('magnet_distance_m', 0.05, 'read-only'),
])
def test_invalid_parameters_are_refused_and_value_unchanged(rig_factory, name, value, reason):
    rig = rig_factory(DOMAIN)
    driver = rig.add(MagnetDriverNode(context=rig.context))
    before = driver.get_parameter(name).value
    result = driver.set_parameters([Parameter(name, value=value)])[0]
    assert not result.successful
    assert reason in result.reason
    assert '\n' not in result.reason
    assert driver.get_parameter(name).value == before
    assert driver.params[name] == before


def test_integer_accepted_for_a_double_and_applied_live(rig_factory):
    rig = rig_factory(DOMAIN)
    driver = rig.add(MagnetDriverNode(context=rig.context))
    assert driver.set_parameters([Parameter('frequency_hz', value=40)])[0].successful
    assert driver.get_parameter('frequency_hz').value == 40.0
    assert driver.params['frequency_hz'] == 40.0


def test_descriptors_have_descriptions_and_ranges(rig_factory):
    rig = rig_factory(DOMAIN)
    driver = rig.add(MagnetDriverNode(context=rig.context))
    for name in ('frequency_hz', 'ramp_hz_per_s', 'magnet_distance_m'):
        descriptor = driver.describe_parameter(name)
        assert descriptor.description
        assert descriptor.floating_point_range
    ranged = driver.describe_parameter('frequency_hz').floating_point_range[0]
    assert (ranged.from_value, ranged.to_value) == (-100.0, 100.0)
    assert driver.describe_parameter('magnet_distance_m').read_only
    assert 0.06 < driver.get_parameter('magnet_distance_m').value < 0.07


def test_invalid_start_up_override_is_one_line_error(rig_factory):
    rig = rig_factory(DOMAIN)
    with pytest.raises(ParameterError, match=r'frequency_hz = 500.0 is out of range'):
        MagnetDriverNode(context=rig.context,
                         parameter_overrides=[Parameter('frequency_hz', value=500.0)])


def test_effort_is_the_motor_load_from_the_robot_pose(rig_factory):
    """Effort = each motor's load torque against the robot's reaction at its latest pose."""
    from geometry_msgs.msg import PoseStamped
    import numpy as np

    from clot_ros.physics.config import load_rig_config
    from clot_ros.physics.model import magnet_pair, robot_properties
    from clot_ros.physics.reaction import motor_load_torques_nm, robot_moment_a_m2

    rig, driver, joints, _ = _driver_rig(rig_factory, frequency_hz=35.0, ramp_hz_per_s=0.0)
    publisher = rig.clock_publisher().create_publisher(PoseStamped, topics.ROBOT_POSE,
                                                       qos.STATE_QOS)
    pose = PoseStamped()
    pose.header.frame_id = topics.FRAME_ID
    pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = 0.004, 3e-4, -2e-4
    o = pose.pose.orientation
    o.x, o.y, o.z, o.w = 0.0, 0.0, math.sin(0.4), math.cos(0.4)
    assert rig.spin_until(lambda: publisher.get_subscription_count() >= 1)
    publisher.publish(pose)
    assert rig.spin_until(lambda: driver.load_torques_nm(0.0) != (0.0, 0.0))
    _step(rig, joints, 3)
    rig_config = load_rig_config()
    last = joints[-1]
    moment = robot_moment_a_m2(np.array([o.x, o.y, o.z, o.w]),
                               robot_properties(rig_config).moment_a_m2)
    expected = motor_load_torques_nm(last.position[0], magnet_pair(rig_config),
                                     np.array([0.004, 3e-4, -2e-4]), moment)
    assert list(last.effort) == pytest.approx(list(expected), rel=1e-12)
    assert 1e-8 < abs(last.effort[0]) < 1e-4  # N·m: µN·m from a 1 mm head at 67 mm


def test_frequency_command_sets_the_parameter_and_a_refusal_is_reported(rig_factory):
    """/magnets/cmd_frequency_hz (the rate controller's set point) goes through frequency_hz."""
    from diagnostic_msgs.msg import DiagnosticArray

    rig, driver, joints, _ = _driver_rig(rig_factory, frequency_hz=30.0, ramp_hz_per_s=0.0)
    commander = rig.add(Node('test_commander', context=rig.context))
    command = commander.create_publisher(Float64, topics.MAGNETS_CMD_FREQUENCY,
                                         qos.RELIABLE_QOS)
    diagnostics = []
    commander.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, diagnostics.append,
                                  qos.RELIABLE_QOS)
    assert rig.spin_until(lambda: command.get_subscription_count() >= 1)
    command.publish(Float64(data=37.5))
    assert rig.spin_until(lambda: driver.get_parameter('frequency_hz').value == 37.5)
    _step(rig, joints, 3)
    assert joints[-1].velocity[0] / (2.0 * math.pi) == pytest.approx(37.5)
    command.publish(Float64(data=500.0))  # beyond the parameter's range: refused
    assert rig.spin_until(lambda: any(
        s.level == b'\x01' and 'frequency command refused' in s.message
        and 'out of range' in s.message for d in diagnostics for s in d.status)), diagnostics
    assert driver.get_parameter('frequency_hz').value == 37.5
    _step(rig, joints, 2)
    assert joints[-1].velocity[0] / (2.0 * math.pi) == pytest.approx(37.5)
