"""Replay: record -> replay -> record again gives the same messages; /clock; subsets; bad input."""

import os
from pathlib import Path
import subprocess
import sys

from fake_rig import DT_NS, make_context, record_rig, spin_until
from mcap.writer import Writer
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from ros_domains import reserve_domain

from clot_ros.log.reader import LogReader
from clot_ros.nodes.recorder_node import RecorderNode
from clot_ros.nodes.replay_node import ReplayNode
from clot_ros.ros.topics import INPUT_TOPICS

pytestmark = pytest.mark.ros
DOMAIN_ID = reserve_domain()
ROOT = Path(__file__).resolve().parents[2]
STEPS = 1000  # 10 s of simulated time


@pytest.fixture(scope='module')
def original(tmp_path_factory):
    return record_rig(tmp_path_factory.mktemp('orig'), DOMAIN_ID, steps=STEPS, burst=50)[0]


def by_topic(path):
    out: dict[str, list] = {}
    for msg in LogReader(path).messages():
        out.setdefault(msg.channel.topic, []).append((msg.log_time_ns, msg.data))
    return out


def replay_into(path, output_dir, rate, **params):
    """Replay ``path`` into a fresh recorder in the same executor; return the new log + node."""
    context = make_context(DOMAIN_ID)
    executor = SingleThreadedExecutor(context=context)
    try:
        recorder = RecorderNode(context=context, parameter_overrides=[
            Parameter('output_dir', value=str(output_dir))])
        timeline = Node('sim_time_listener', context=context, parameter_overrides=[
            Parameter('use_sim_time', value=True)])
        executor.add_node(recorder)
        executor.add_node(timeline)
        overrides = [Parameter('path', value=str(path)), Parameter('rate', value=rate),
                     Parameter('delay_s', value=0.0)]
        overrides += [Parameter(k, value=v) for k, v in params.items()]
        replay = ReplayNode(context=context, parameter_overrides=overrides)
        executor.add_node(replay)
        assert spin_until(executor, replay.done.is_set, 60.0)
        assert replay.error is None

        def all_recorded():
            counts = recorder.counts()
            got = sum(counts.get(t, 0) for t in replay.topics)
            if '/diagnostics' in replay.topics:
                got -= recorder.diagnostics_published
            return got >= replay.published
        assert spin_until(executor, all_recorded, 20.0)
        spin_until(executor, lambda: timeline.get_clock().now().nanoseconds
                   >= replay.last_log_time_ns, 10.0)
        sim_now = timeline.get_clock().now().nanoseconds
        recorder.close()
        result = recorder.log_path, replay.published, sim_now
        for node in (replay, recorder, timeline):
            node.destroy_node()
    finally:
        executor.shutdown()
        rclpy.try_shutdown(context=context)
    return result


def test_record_replay_record_gives_the_same_messages(original, tmp_path):
    again, published, sim_now = replay_into(original, tmp_path, rate=10.0)
    first, second = by_topic(original), by_topic(again)
    assert set(first) == set(second)
    for topic, messages in first.items():
        if topic == '/diagnostics':  # the second recorder adds its own status messages
            assert {m[1] for m in messages} <= {m[1] for m in second[topic]}
            continue
        assert [m[1] for m in second[topic]] == [m[1] for m in messages], topic
        t0, u0 = messages[0][0], second[topic][0][0]
        drift = max(abs((a[0] - t0) - (b[0] - u0)) for a, b in zip(messages, second[topic]))
        assert drift <= 2 * DT_NS, topic
    # the replayed /clock drove sim-time subscribers along the original timeline
    assert sim_now == first['/clock'][-1][0]


def test_subset_offset_and_fast_replay(original, tmp_path):
    again, published, _ = replay_into(original, tmp_path, rate=0.0,
                                      topics=['/camera/image_raw'], start_offset_s=5.0)
    first = by_topic(original)['/camera/image_raw']
    start = first[0][0] + 5_000_000_000
    expected = [d for t, d in first if t >= start]
    got = by_topic(again)
    assert [d for _, d in got['/camera/image_raw']] == expected
    assert published == len(expected)
    # no /clock in the subset: the player synthesised it from the log times
    assert got['/clock'][0][0] == start
    assert set(got) == {'/camera/image_raw', '/clock', '/diagnostics'}


def test_loop_starts_over(original):
    context = make_context(DOMAIN_ID)
    executor = SingleThreadedExecutor(context=context)
    try:
        replay = ReplayNode(context=context, parameter_overrides=[
            Parameter('path', value=str(original)), Parameter('rate', value=0.0),
            Parameter('loop', value=True), Parameter('delay_s', value=0.0),
            Parameter('topics', value=['/camera/camera_info', '/camera/image_raw'])])
        executor.add_node(replay)
        assert spin_until(executor, lambda: replay.loops >= 3, 30.0)
        assert not replay.done.is_set()
        replay.destroy_node()  # stops the player thread
        assert replay.done.is_set()
        assert replay.published >= 3 * 101
    finally:
        executor.shutdown()
        rclpy.try_shutdown(context=context)


def run_replay(path, *extra):
    env = dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
               PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get('PYTHONPATH', ''))
    cmd = [sys.executable, '-m', 'clot_ros.nodes.replay_node', '--ros-args',
           '-p', f'path:={path}', '-p', 'rate:=0.0', '-p', 'delay_s:=0.0', *extra]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=60, env=env, check=False)


def one_error_line(result) -> str:
    assert 'Traceback' not in result.stderr + result.stdout
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, result.stderr
    return lines[0]


def test_missing_file(tmp_path):
    result = run_replay(tmp_path / 'nope.mcap')
    assert result.returncode == 2
    assert 'no such file' in one_error_line(result)


def test_a_fifo_is_refused_not_waited_on(tmp_path):
    fifo = tmp_path / 'fifo.mcap'
    os.mkfifo(fifo)
    result = run_replay(fifo)
    assert result.returncode == 2
    assert 'not a regular file' in one_error_line(result)


def test_not_an_mcap(tmp_path):
    path = tmp_path / 'notes.mcap'
    path.write_text('these are lab notes, not a log\n')
    result = run_replay(path)
    assert result.returncode == 2
    assert 'not an MCAP file' in one_error_line(result)


def test_mcap_without_ros2_schemas(tmp_path):
    path = tmp_path / 'json.mcap'
    with open(path, 'wb') as f:
        writer = Writer(f)
        writer.start(profile='', library='test')
        schema = writer.register_schema('Point', 'jsonschema', b'{}')
        channel = writer.register_channel('/points', 'json', schema)
        writer.add_message(channel, log_time=1, publish_time=1, data=b'{}')
        writer.finish()
    result = run_replay(path)
    assert result.returncode == 2
    assert 'no ROS 2 channels' in one_error_line(result)


def test_truncated_log_replays_its_readable_part(original, tmp_path):
    data = Path(original).read_bytes()
    path = tmp_path / 'cut.mcap'
    path.write_bytes(data[:len(data) // 2])
    result = run_replay(path, '-p', f'topics:={list(INPUT_TOPICS)!r}')
    assert result.returncode == 0, result.stderr
    assert 'Traceback' not in result.stderr
    assert 'incomplete' in result.stderr and 'replaying its readable part' in result.stderr


def test_garbage_after_the_header_is_an_error(tmp_path):
    path = tmp_path / 'garbage.mcap'
    path.write_bytes(b'\x89MCAP0\r\n' + os.urandom(3000))
    result = run_replay(path)
    assert result.returncode == 2
    assert 'error' in one_error_line(result)

