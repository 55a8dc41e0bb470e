"""Re-simulation: a run's inputs replayed into a fresh robot_sim (same seed) reproduce it."""

from fake_rig import spin_until
import pytest
import rclpy
from rclpy.context import Context
from rclpy.parameter import Parameter
from ros_domains import reserve_domain

from clot_ros.log.reader import LogReader
from clot_ros.nodes import sim_node
from clot_ros.nodes.recorder_node import RecorderNode
from clot_ros.nodes.replay_node import ReplayNode
from clot_ros.nodes.robot_sim_node import RobotSimNode
from clot_ros.ros import runner
from clot_ros.ros.topics import INPUT_TOPICS

pytestmark = pytest.mark.ros
DOMAIN_ID = reserve_domain()
OUTPUTS = ('/robot/pose', '/robot/twist', '/robot/magnetic_wrench', '/robot/contact_wrench',
           '/clot/volume_mm3', '/clot/removal_rate_mm3_per_min', '/clot/shape')
RUN = ['-p', 'seed:=3', '-p', 'duration_s:=2.0', '-p', 'real_time_factor:=0.0']


def context_with(args):
    context = Context()
    rclpy.init(args=['resim', '--ros-args', *args], context=context, domain_id=DOMAIN_ID)
    return context


def finish(executor, context, nodes, recorder):
    runner.drain(executor, context)
    recorder.close()
    for node in nodes:
        node.destroy_node()
    executor.shutdown()
    rclpy.try_shutdown(context=context)
    return recorder.log_path


def original_run(output_dir):
    """Run the whole rig (sim_node's nodes and executor) for 2 s of simulated time."""
    context = context_with(RUN + ['-p', f'output_dir:={output_dir}'])
    nodes = sim_node.build(context)
    executor = runner.make_executor(context)
    for node in nodes:
        executor.add_node(node)
    robot = sim_node.robot_of(nodes)
    assert spin_until(executor, lambda: robot.finished, 120.0)
    recorder = next(n for n in nodes if isinstance(n, RecorderNode))
    return finish(executor, context, nodes, recorder)


def resimulation(log_path, output_dir):
    """Run a fresh robot_sim fed only the log's inputs, the player following its /clock."""
    context = context_with(RUN)
    robot = RobotSimNode(autostart=False, context=context)
    replay = ReplayNode(context=context, parameter_overrides=[
        Parameter('path', value=log_path), Parameter('topics', value=list(INPUT_TOPICS)),
        Parameter('follow_clock', value=True), Parameter('delay_s', value=0.0)])
    recorder = RecorderNode(context=context, parameter_overrides=[
        Parameter('output_dir', value=str(output_dir))])
    nodes = [robot, replay, recorder]
    robot.start(ready=lambda: sim_node.all_matched(nodes))
    executor = runner.make_executor(context)
    for node in nodes:
        executor.add_node(node)
    assert spin_until(executor, lambda: robot.finished, 120.0)
    assert replay.error is None and replay.published > 0
    return finish(executor, context, nodes, recorder)


def outputs(path):
    out: dict[str, list[bytes]] = {}
    for msg in LogReader(path).messages(topics=set(OUTPUTS)):
        out.setdefault(msg.channel.topic, []).append(msg.data)
    return out


@pytest.fixture(scope='module')
def original(tmp_path_factory):
    return original_run(tmp_path_factory.mktemp('original'))


def stamps(path, topic):
    return [msg.log_time_ns for msg in LogReader(path).messages(topics={topic})]


def test_the_whole_rig_at_full_speed_loses_nothing(original):
    # sim_node's nodes, real_time_factor 0, camera included: every tick and frame is there
    assert LogReader(original).scan()['complete']
    tick = 20_000_000  # robot_sim's 50 Hz tick
    clock = stamps(original, '/clock')
    assert clock == [k * tick for k in range(len(clock))] and clock[-1] == 2_000_000_000
    for topic in ('/robot/pose', '/robot/twist', '/robot/contact_wrench'):
        assert stamps(original, topic) == clock, topic
    joints = stamps(original, '/magnets/joint_states')
    assert joints == clock[1:]  # the driver's timer first fires at the first tick
    frames = stamps(original, '/camera/image_raw')
    period = frames[1] - frames[0]
    assert len(frames) >= 10 and all(b - a == period for a, b in zip(frames, frames[1:]))


def test_replaying_the_inputs_reproduces_the_outputs(original, tmp_path):
    first = original
    again = resimulation(first, tmp_path / 'resim')
    original, reproduced = outputs(first), outputs(again)
    assert original['/clot/volume_mm3'], 'the original run has no outputs'
    assert set(reproduced) == set(original)
    for topic in original:
        assert len(reproduced[topic]) == len(original[topic]), topic
        assert reproduced[topic] == original[topic], f'{topic} differs'
