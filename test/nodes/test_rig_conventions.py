"""ROS conventions of the rig (issue 15), with the installed executables as separate processes.

Namespaces and one rig per domain (two sim_nodes on one ROS domain), robot_sim waiting for its
peers (``wait_for``) and refusing a second ``/clock``, simulated time only, and a full sim_node
log that rosbags decodes message by message.

Every test runs on a ROS domain of its own (``domain``): a rig, node or participant that a
failed test left behind (or that DDS still lists after it was destroyed) never meets the next
test's rig.
"""

from collections.abc import Iterator
import contextlib
import json
from pathlib import Path
import signal
import subprocess
import threading
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from mcap.reader import make_reader
import node_procs as procs
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, QoSReliabilityPolicy
from rclpy.serialization import deserialize_message
from rosbags.highlevel import AnyReader
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64

from clot_ros.log.reader import LogReader
from clot_ros.ros import qos, topics

pytestmark = pytest.mark.ros


def _exe(name: str, *ros_args: str) -> list[str]:
    return procs.ros2() + ['run', 'clot_ros', name, '--ros-args', *ros_args]


def _params(*values: str) -> list[str]:
    args = []
    for value in values:
        args += ['-p', value]
    return args


def _start(args: list[str], tmp_path: Path, name: str,
           domain: int) -> tuple[subprocess.Popen, Path]:
    err = tmp_path / f'{name}.stderr'
    out = tmp_path / f'{name}.stdout'
    with open(err, 'w') as stderr, open(out, 'w') as stdout:
        proc = subprocess.Popen(args, env=procs.env(domain), stdout=stdout, stderr=stderr,
                                cwd=tmp_path)
    return proc, err


def _stop(*procs_: subprocess.Popen) -> None:
    for proc in procs_:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
    for proc in procs_:
        try:
            proc.wait(timeout=30.0)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def _error_lines(text: str) -> list[str]:
    return [line for line in text.splitlines() if ': error: ' in line]


# -- one rig per ROS domain; namespaces -------------------------------------------------------
def _level(level: bytes | int) -> int:
    return level[0] if isinstance(level, bytes) else int(level)


ERROR = _level(DiagnosticStatus.ERROR)


@contextlib.contextmanager
def _diagnostics(context: Context) -> Iterator[list[int]]:
    """Collect the levels of robot_sim's ``simulation`` status on /diagnostics meanwhile."""
    node = Node('test_diagnostics', context=context)
    levels: list[int] = []

    def on_diagnostics(msg: DiagnosticArray) -> None:
        levels.extend(_level(s.level) for s in msg.status
                      if s.name.endswith('robot_sim: simulation'))
    node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, on_diagnostics,
                             qos.of(topics.DIAGNOSTICS))
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    stop = threading.Event()

    def spin() -> None:
        while not stop.is_set():
            executor.spin_once(timeout_sec=0.05)
    thread = threading.Thread(target=spin, daemon=True)
    thread.start()
    try:
        yield levels
    finally:
        stop.set()
        thread.join(timeout=10.0)
        executor.shutdown()
        node.destroy_node()


def _topic_names(context: Context, expected: set[str], timeout_s: float) -> set[str]:
    """Return the topic names on the domain once they include ``expected`` (or at timeout)."""
    probe = Node('test_probe', context=context)
    try:
        end = time.monotonic() + timeout_s
        names: set[str] = set()
        # discovery is incremental: wait for every expected name, not only the first
        while time.monotonic() < end and not expected <= names:
            names = {n for n, _ in probe.get_topic_names_and_types()}
            time.sleep(0.2)
        return names
    finally:
        probe.destroy_node()


def test_a_second_sim_node_on_the_domain_is_refused_before_it_publishes(tmp_path, domain):
    """RigA's topics are under /rigA; a second rig on the domain refuses to start (one /clock).

    The second rig (same namespace, another frequency, as a user who started it twice), and a
    standalone robot_sim after it, exit 2 with one line before they have created any rig node:
    nothing of them reaches rigA, whose
    diagnostics stay OK and whose log holds its own 35 Hz only, and rigA logs no ERROR or WARN.
    RigA's log holds the resolved names, which the readers and replay map back to rig names.
    """
    procs.require_built_package()
    a_dir = tmp_path / 'a'
    rig_a, a_err = _start(_exe('sim_node', '-r', '__ns:=/rigA', *_params(
        'real_time_factor:=1.0', 'camera:=false', f'output_dir:={a_dir}')), tmp_path, 'rigA',
        domain)
    context = Context()
    rclpy.init(context=context, domain_id=domain)
    try:
        assert procs.wait_for_text(a_err, 'running: real_time_factor', 240.0, rig_a), \
            a_err.read_text()[-3000:]
        expected = {'/rigA/robot/pose', '/rigA/magnets/joint_states',
                    '/rigA/pump/flow_rate_ml_per_h', '/clock', '/diagnostics'}
        names = _topic_names(context, expected, 60.0)
        assert expected <= names, sorted(names)
        assert '/robot/pose' not in names and '/rigA/clock' not in names

        with _diagnostics(context) as levels:
            b_dir = tmp_path / 'b'
            result = procs.run(_exe('sim_node', '-r', '__ns:=/rigA', *_params(
                'duration_s:=5.0', 'frequency_hz:=20.0', f'output_dir:={b_dir}')), domain,
                timeout_s=240.0, cwd=tmp_path)
            assert result.returncode == 2, result.stderr[-3000:] + a_err.read_text()[-3000:]
            assert 'Traceback' not in result.stderr
            errors = _error_lines(result.stderr)
            assert errors == [
                "sim_node: error: another rig's /clock ticks on this ROS domain "
                '(/rigA/robot_sim): one rig per ROS_DOMAIN_ID (simulated time is domain-wide); '
                'stop it or set ROS_DOMAIN_ID'], result.stderr
            assert 'sim_node: done' not in result.stdout  # no summary for a run that never ran
            assert not b_dir.exists()  # no recorder, no log
            # a standalone robot_sim (as the launch file starts it) too, before its node exists
            result = procs.run(_exe('robot_sim', *_params('duration_s:=5.0')), domain,
                               timeout_s=240.0, cwd=tmp_path)
            assert result.returncode == 2, result.stderr[-3000:]
            assert _error_lines(result.stderr) == [
                "robot_sim: error: another rig's /clock ticks on this ROS domain "
                '(/rigA/robot_sim): one rig per ROS_DOMAIN_ID (simulated time is domain-wide); '
                'stop it or set ROS_DOMAIN_ID'], result.stderr
            # rigA's 1 Hz diagnostics after rigB is gone: three more, then stop rigA
            seen = len(levels)
            end = time.monotonic() + 60.0
            while len(levels) < seen + 3:
                assert time.monotonic() < end and rig_a.poll() is None, \
                    a_err.read_text()[-3000:]
                time.sleep(0.1)
        assert levels and ERROR not in levels, levels  # (WARN: late inputs on a busy machine)
        rig_a.send_signal(signal.SIGINT)  # rigA ran all along (until stopped)
        assert rig_a.wait(timeout=240.0) == 0, a_err.read_text()[-3000:]
    finally:
        _stop(rig_a)
        rclpy.try_shutdown(context=context)
    a_text = a_err.read_text()
    reports = [line for line in a_text.splitlines()
               if '[ERROR]' in line or ('[WARN]' in line and '/clock' in line)]
    assert not reports, a_text[-3000:]
    logs = list(a_dir.glob('*.mcap'))
    assert len(logs) == 1
    log = LogReader(logs[0])
    summary = log.scan(keep_topics=[topics.CLOT_VOLUME, topics.MAGNETS_FREQUENCY])
    recorded = {t['topic'] for t in summary['topics']}
    assert '/rigA/robot/pose' in recorded and '/clock' in recorded
    assert not recorded & {'/robot/pose', '/rigB/robot/pose'}
    assert log.info()['namespace'] == '/rigA'
    assert summary['kept'][topics.CLOT_VOLUME]  # found under /rigA
    # rigA's driver ramps up to its 35 Hz and stays there: nothing of rigB's 20 Hz set point
    frequencies = [deserialize_message(m.data, Float64).data
                   for m in sorted(summary['kept'][topics.MAGNETS_FREQUENCY],
                                   key=lambda m: m.log_time_ns)]
    assert frequencies == sorted(frequencies) and frequencies[-1] == 35.0, frequencies
    assert set(summary['parameters']) >= {'/rigA/magnet_driver', '/rigA/robot_sim'}
    assert not any(n.startswith('/rigB') for n in summary['parameters'])
    info = procs.run(['clot-ros', 'info', str(logs[0]), '--json'], domain, timeout_s=120.0)
    assert info.returncode == 0, info.stderr
    assert json.loads(info.stdout)['end_s'] > 5.0

    # Replay maps the names back: into namespace /rigC, /rigA/clot/volume_mm3 comes out on
    # /rigC/clot/volume_mm3 (its warning about another /clock publisher:
    # test/log/test_log_replay_clock.py).
    context = Context()
    rclpy.init(context=context, domain_id=domain)
    replay = None
    listener = None
    try:
        listener = Node('test_listener', context=context)
        volumes: list[float] = []
        # as deep as the log (replay at rate 0 sends them at once; the test spins slowly)
        listener.create_subscription(Float64, '/rigC/clot/volume_mm3',
                                     lambda m: volumes.append(m.data),
                                     QoSProfile(depth=1000,
                                                reliability=QoSReliabilityPolicy.RELIABLE))
        replay, replay_err = _start(_exe('replay', '-r', '__ns:=/rigC', *_params(
            f'path:={logs[0]}', 'rate:=0.0', 'delay_s:=3.0',
            "topics:=['/clot/volume_mm3']")), tmp_path, 'replay', domain)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(listener)
        end = time.monotonic() + 120.0
        while time.monotonic() < end and replay.poll() is None:
            executor.spin_once(timeout_sec=0.1)
        expected_volumes = len(summary['kept'][topics.CLOT_VOLUME])
        end = time.monotonic() + 30.0  # what is still on its way
        while time.monotonic() < end and len(volumes) < expected_volumes:
            executor.spin_once(timeout_sec=0.05)
        assert replay.wait(timeout=60.0) == 0, replay_err.read_text()[-3000:]
        assert len(volumes) == expected_volumes, replay_err.read_text()[-2000:]
    finally:
        if replay is not None:
            _stop(replay)
        if listener is not None:
            listener.destroy_node()
        rclpy.try_shutdown(context=context)


def test_a_silent_clock_publisher_does_not_stop_a_rig(tmp_path, domain):
    """A /clock publisher that sends nothing is no rig: robot_sim runs beside it, no ERROR.

    What a destroyed participant that DDS still lists looks like (issue 25: a failed test's
    node refused every later rig of the module): the graph lists it, no tick ever comes.
    robot_sim waits for a peer (``wait_for``) that the test starts only once robot_sim has
    discovered the silent publisher (its /clock watch matched it): however slow discovery is,
    robot_sim has seen it before it may start. (sim_node's check before its nodes:
    test/ros/test_other_rig.py.)
    """
    procs.require_built_package()
    context = Context()
    rclpy.init(context=context, domain_id=domain)
    nodes: list[Node] = []
    robot = None
    try:
        nodes.append(Node('test_silent_clock', context=context))
        silent = nodes[0].create_publisher(Clock, topics.CLOCK, qos.of(topics.CLOCK))
        robot, robot_err = _start(_exe('robot_sim', *_params(
            "wait_for:=['test_peer']", 'wait_for_timeout_s:=600.0', 'duration_s:=1.0',
            'real_time_factor:=0.0')), tmp_path, 'robot_sim', domain)
        end = time.monotonic() + 240.0
        while silent.get_subscription_count() < 1:  # robot_sim's watch has found it
            assert time.monotonic() < end and robot.poll() is None, robot_err.read_text()
            time.sleep(0.05)
        nodes.append(Node('test_peer', context=context))
        assert robot.wait(timeout=240.0) == 0, robot_err.read_text()[-3000:]
    finally:
        if robot is not None:
            _stop(robot)
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=context)
    text = robot_err.read_text()
    assert 'finished after 1.00 s of simulated time' in text, text[-3000:]
    assert '[ERROR]' not in text, text[-3000:]
    assert '/clock publisher /test_silent_clock sent nothing for 3 s' in text, text[-3000:]


# -- robot_sim waits for its peers; the others outlive it ------------------------------------
def test_robot_sim_waits_for_peers_started_late(tmp_path, domain):
    """wait_for: no clock until the named nodes run; then a normal run, no late inputs.

    After robot_sim has finished, the other nodes stay up (as ROS nodes do; ``ros2 launch``
    shuts them down with it) and say once that no /clock comes.
    """
    procs.require_built_package()
    robot, robot_err = _start(_exe('robot_sim', *_params(
        "wait_for:=['magnet_driver', 'syringe_pump']", 'duration_s:=3.0',
        'real_time_factor:=0.0')), tmp_path, 'robot_sim', domain)
    others: list[subprocess.Popen] = []
    try:
        time.sleep(8.0)  # the peers' 8-s head start of the issue, the other way round
        assert robot.poll() is None, robot_err.read_text()
        assert 'running:' not in robot_err.read_text()
        driver, driver_err = _start(_exe('magnet_driver'), tmp_path, 'magnet_driver', domain)
        pump, _ = _start(_exe('syringe_pump'), tmp_path, 'syringe_pump', domain)
        others = [driver, pump]
        assert robot.wait(timeout=240.0) == 0, robot_err.read_text()[-3000:]
        text = robot_err.read_text()
        assert 'running:' in text and 'finished after 3.00 s of simulated time' in text
        assert 'no input on' not in text  # every tick had its inputs: nothing went ahead
        assert procs.wait_for_text(driver_err, 'no /clock for 5 s', 60.0, driver), \
            driver_err.read_text()[-2000:]
        time.sleep(6.0)
        notice = driver_err.read_text()
        assert notice.count('no /clock for') == 1  # said once
        assert 'ros2 run clot_ros robot_sim' in notice
        assert 'use_sim_time:=false' not in notice  # no advice the package refuses
        assert all(p.poll() is None for p in others)  # still up
    finally:
        _stop(robot, *others)


def test_robot_sim_wait_for_timeout_is_one_line(domain):
    procs.require_built_package()
    result = procs.run(_exe('robot_sim', *_params("wait_for:=['nobody']",
                                                  'wait_for_timeout_s:=2.0')),
                       domain, timeout_s=240.0)
    assert result.returncode == 2, result.stderr[-3000:]
    assert 'Traceback' not in result.stderr
    assert _error_lines(result.stderr) == [
        'robot_sim: error: wait_for: /nobody not running after 2 s (wait_for_timeout_s)']


def test_wall_clock_mode_is_refused_in_one_line(domain):
    """-p use_sim_time:=false would stamp in another time than the rig: refused, exit 2."""
    procs.require_built_package()
    for name in ('magnet_driver', 'sim_node'):
        result = procs.run(_exe(name, *_params('use_sim_time:=false', 'duration_s:=1.0')),
                           domain, timeout_s=240.0)
        assert result.returncode == 2, result.stderr[-3000:]
        assert 'Traceback' not in result.stderr
        errors = _error_lines(result.stderr)
        assert len(errors) == 1 and 'use_sim_time:=false is not supported' in errors[0], \
            result.stderr


# -- a full sim_node log that every reader opens ---------------------------------------------
def test_full_sim_node_log_decodes_with_rosbags(tmp_path, domain):
    """A 60-s sim_node log: rosbags decodes every message; camera rate and top view in it.

    During the run ``ros2 param get`` (a hidden ``/_ros2cli_*`` node) talks to the rig: the log's
    parameters hold only the rig's nodes.
    """
    procs.require_built_package()
    rig, err = _start(_exe('sim_node', *_params('duration_s:=60.0', 'real_time_factor:=5.0',
                                                 f'output_dir:={tmp_path}')), tmp_path, 'sim',
                      domain)
    try:
        assert procs.wait_for_text(err, 'running: real_time_factor', 240.0, rig), \
            err.read_text()[-3000:]
        got = procs.run(procs.ros2() + ['param', 'get', '/sim_node', 'record'], domain,
                        timeout_s=120.0)
        assert got.stdout == 'Boolean value is: True\n', got.stderr
        assert rig.wait(timeout=300.0) == 0, err.read_text()[-3000:]
    finally:
        _stop(rig)
    logs = list(tmp_path.glob('*.mcap'))
    assert len(logs) == 1
    log = LogReader(logs[0])
    summary = log.scan()
    ours = {t['topic']: t['count'] for t in summary['topics'] if t['count']}
    assert summary['complete']
    for topic in (topics.CAMERA_TOP_IMAGE, topics.CAMERA_TOP_INFO, topics.CAMERA_REMOVAL_RATE):
        assert ours.get(topic), f'{topic} not recorded'
    assert not any(node.rsplit('/', 1)[-1].startswith('_') for node in summary['parameters'])
    assert summary['parameters']['/sim_node']['record'] is True
    with open(logs[0], 'rb') as stream:
        chunks = make_reader(stream).get_summary().chunk_indexes
    assert chunks and {c.compression for c in chunks} == {'zstd'}

    counts: dict[str, int] = {}
    statuses: dict[str, list] = {}
    with AnyReader([logs[0]]) as reader:
        for connection, _, raw in reader.messages():
            msg = reader.deserialize(raw, connection.msgtype)  # every message: none fails
            counts[connection.topic] = counts.get(connection.topic, 0) + 1
            if connection.topic == topics.MAGNETS_JOINT_STATES:
                assert msg.header.frame_id == '' and len(msg.effort) == 2
            if connection.topic == topics.DIAGNOSTICS:
                for status in msg.status:
                    statuses.setdefault(status.name, []).extend(kv.value for kv in status.values)
    assert counts == ours
    assert counts[topics.MAGNETS_JOINT_STATES] >= 3000  # 60 s at 50 Hz
    assert set(statuses) >= {'magnet_driver: motors', 'syringe_pump: syringe',
                             'robot_sim: simulation', 'robot_sim: robot',
                             'virtual_camera: camera', 'recorder: log'}
    assert all(': ' in name for name in statuses)  # `node: task` everywhere
    values = {v for vs in statuses.values() for v in vs}
    assert not values & {'True', 'False'}  # booleans spelt true / false
    print(f'log: {logs[0].stat().st_size / 1e6:.2f} MB for 60 s simulated')
