"""rate_controller on real DDS: idle when off, sim_node's trajectory equals the offline one.

The equivalence test runs ``sim_node`` as a user does (``ros2 run``, real_time_factor 0) with
the controller seeking from 25 Hz, reads the set points back from the recorder's MCAP log, and
runs ``clot-ros control``'s closed loop (:func:`clot_ros.rig.offline.run_closed_loop`) for
the same seed: both step in lock-step simulated time, so the set points are the same values at
the same simulated times. The camera's volumes reach the node a tick or two later than offline
(Float64 has no stamp; they are timed on arrival), which moves a measured rate by a few
hundredths of a mm³/min, far below what changes a decision; a tolerance of one update period
on the times covers a decision taken one update later.
"""

from dataclasses import replace
from pathlib import Path
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message
from ros_domains import reserve_domain
from std_msgs.msg import Bool

from clot_ros import cli
from clot_ros.camera.config import load_camera_config
from clot_ros.commands.info import float64_value
from clot_ros.log.reader import LogReader
from clot_ros.nodes.rate_controller_node import RateControllerNode
from clot_ros.physics.config import load_rig_config
from clot_ros.rig.offline import run_closed_loop
from clot_ros.rig.parameters import RateControllerParameters
from clot_ros.ros import qos, topics
from clot_ros.ros.parameters import ParameterError
from clot_ros.ros.sim_time import stop_clock_watch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'nodes'))
import node_procs as procs  # noqa: E402

pytestmark = pytest.mark.ros

DOMAIN = reserve_domain()
SEED = 201
DURATION_S = 110.0  # four set points: 25 Hz, then the climb's 28, 31, 34 Hz
START_HZ = 25.0


@pytest.fixture
def context():
    ctx = Context()
    rclpy.init(context=ctx, domain_id=DOMAIN)
    yield ctx
    rclpy.try_shutdown(context=ctx)


def test_off_has_no_subscription_and_no_timer_until_a_mode_is_set(context):
    node = RateControllerNode(context=context)
    try:
        # Standalone, its one timer is the "no /clock" notice (sim_node stops it, as here).
        assert len(list(node.timers)) == 1
        stop_clock_watch(node)
        assert list(node.subscriptions) == [] and list(node.timers) == []
        assert node.set_parameters([Parameter('control_mode', value='seek')])[0].successful
        subscribed = {s.topic_name for s in node.subscriptions}
        assert subscribed == {topics.CAMERA_VOLUME, topics.CAMERA_REMOVAL_RATE,
                              topics.MAGNETS_FREQUENCY, topics.ROBOT_STEPPED_OUT}
        assert len(list(node.timers)) == 1
        assert node.set_parameters([Parameter('control_mode', value='off')])[0].successful
        assert list(node.subscriptions) == [] and list(node.timers) == []
    finally:
        node.destroy_node()


@pytest.mark.parametrize('name, value, reason', [
    ('control_mode', 'seak', 'control_mode'),
    ('max_frequency_hz', 150.0, 'out of range'),
    ('min_frequency_hz', 60.0, 'min_frequency_hz 60 is above max_frequency_hz 50'),
    ('stop_at_volume_ratio', float('nan'), 'stop_at_volume_ratio'),
])
def test_bad_values_are_refused_live_in_one_line(context, name, value, reason):
    node = RateControllerNode(context=context)
    try:
        before = node.get_parameter(name).value
        result = node.set_parameters([Parameter(name, value=value)])[0]
        assert not result.successful and reason in result.reason and '\n' not in result.reason
        assert node.get_parameter(name).value == before
    finally:
        node.destroy_node()


def test_bad_start_up_value_is_one_line_error(context):
    with pytest.raises(ParameterError, match='min_frequency_hz 60 is above max_frequency_hz'):
        RateControllerNode(context=context,
                           parameter_overrides=[Parameter('min_frequency_hz', value=60.0)])


def test_step_out_arrives_as_the_typed_signal(context):
    """A std_msgs/Bool on /robot/stepped_out reaches the controller (no text parsed)."""
    node = RateControllerNode(context=context,
                              parameter_overrides=[Parameter('control_mode', value='seek')])
    stop_clock_watch(node)
    sender = rclpy.create_node('step_out_sender', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    executor.add_node(sender)
    reports: list[bool] = []
    node.controller.add_step_out = lambda time_s, stepped_out: reports.append(stepped_out)
    try:
        pub = sender.create_publisher(Bool, topics.ROBOT_STEPPED_OUT,
                                      qos.of(topics.ROBOT_STEPPED_OUT))
        deadline = time.monotonic() + 30.0
        while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        for value in (True, False):
            pub.publish(Bool(data=value))
        while len(reports) < 2 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
        assert reports == [True, False]
    finally:
        executor.shutdown()
        sender.destroy_node()
        node.destroy_node()


def _log_set_points(log: Path) -> tuple[list[tuple[float, float]], list[dict[str, str]]]:
    reader = LogReader(log)
    commands = [(m.log_time_ns * 1e-9, float64_value(m.data))
                for m in reader.messages([topics.MAGNETS_CMD_FREQUENCY])]
    states = []
    for m in reader.messages([topics.CONTROLLER_STATE]):
        status = deserialize_message(m.data, DiagnosticArray).status[0]
        assert status.name == 'rate_controller: state'
        states.append({kv.key: kv.value for kv in status.values})
    return commands, states


@pytest.mark.slow
def test_sim_node_and_offline_command_give_the_same_set_points(tmp_path):
    procs.require_built_package()
    args = procs.ros2() + ['run', 'clot_ros', 'sim_node', '--ros-args']
    for param in ('control_mode:=seek', f'frequency_hz:={START_HZ}', f'seed:={SEED}',
                  f'duration_s:={DURATION_S}', 'real_time_factor:=0.0',
                  f'output_dir:={tmp_path}'):
        args += ['-p', param]
    result = procs.run(args, DOMAIN, timeout_s=600.0)
    assert result.returncode == 0, result.stderr[-3000:]
    (log,) = tmp_path.glob('*.mcap')
    node_commands, states = _log_set_points(log)

    camera, estimator = load_camera_config()
    offline = run_closed_loop(load_rig_config(), replace(camera, seed=SEED), estimator,
                              RateControllerParameters(control_mode='seek'), SEED,
                              DURATION_S, START_HZ)
    assert len(offline.set_points) >= 4  # the start and three steps of the climb
    assert [f for _, f in node_commands] == [f for _, f in offline.set_points]
    for (t_node, _), (t_offline, _) in zip(node_commands, offline.set_points):
        assert abs(t_node - t_offline) <= RateControllerParameters().update_period_s
    last = states[-1]
    assert last['control_mode'] == 'seek' and last['converged'] in ('true', 'false')
    assert float(last['set_point_hz']) == offline.set_points[-1][1]
    assert float(last['measured_rate_mm3_per_min']) == pytest.approx(
        float(offline.final_state['measured_rate_mm3_per_min']), abs=0.1)
    assert float(last['volume_ratio']) == pytest.approx(
        float(offline.final_state['volume_ratio']), abs=0.01)
    # clot-ros report plots the controller's run from the log.
    assert cli.main(['report', str(log), '-o', str(tmp_path / 'report')]) == 0
    assert (tmp_path / 'report' / 'control.png').stat().st_size > 10_000


def test_off_given_as_yaml_reaches_the_node_as_the_mode_off(context):
    """``-p control_mode:=off`` and ``ros2 param set ... control_mode off`` arrive as false."""
    node = RateControllerNode(context=context,
                              parameter_overrides=[Parameter('control_mode', value=False)])
    try:
        assert node.get_parameter('control_mode').value == 'off'
        assert node.set_parameters([Parameter('control_mode', value='seek')])[0].successful
        assert node.set_parameters([Parameter('control_mode', value=False)])[0].successful
        assert node.get_parameter('control_mode').value == 'off'
        assert list(node.subscriptions) == []
    finally:
        node.destroy_node()
