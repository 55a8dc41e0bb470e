"""A full disk (or any I/O error) while recording stops the recording cleanly (issue 11, item 4).

The disk fills for real where this process may mount a small tmpfs (root); everywhere else the
full disk is a file that raises ``ENOSPC`` past a capacity (the writer's stream, through
``RecorderNode(open_log=...)``), and a real sim_node process runs into its file size limit
(``RLIMIT_FSIZE``: ``EFBIG``, another I/O error on the same path).
"""

from collections.abc import Iterator
import contextlib
import os
from pathlib import Path
import re
import resource
import signal
import subprocess
import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from fake_rig import DT_NS, FakeRig, make_context
from full_disk import FullDisk, full_disk
from mcap.exceptions import EndOfFile
from mcap.reader import make_reader
from mcap.records import Message
from mcap.stream_reader import StreamReader
import pytest
import rclpy
from rclpy.experimental import EventsExecutor
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message
from ros_domains import reserve_domain
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64

from clot_ros.log import run_file
from clot_ros.log.reader import LogReader
from clot_ros.log.writer import LogWriter
from clot_ros.nodes import recorder_node
from clot_ros.nodes.recorder_node import RecorderNode
from clot_ros.ros import qos

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'nodes'))
import node_procs as procs  # noqa: E402

pytestmark = pytest.mark.ros
DOMAIN_ID = reserve_domain()
MAGIC = b'\x89MCAP0\r\n'
ERROR_LINE = re.compile(r'\[ERROR\] \[[\d.]+\] \[recorder\]: recording stopped: (.+?); (\S+) '
                        r'reads to (\d+\.\d+) s of simulated time')
SUMMARY = re.compile(r'^sim_node: recording stopped: (.+?): (\d+\.\d+) s simulated in .*; '
                     r'log (\S+) \(reads to (\d+\.\d+) s\)$')




@contextlib.contextmanager
def tmpfs(directory: Path, size: str) -> Iterator[Path]:
    """Mount a tmpfs of ``size`` on ``directory`` (skip the test where that is not allowed)."""
    directory.mkdir()
    mounted = subprocess.run(['mount', '-t', 'tmpfs', '-o', f'size={size}', 'tmpfs',
                              str(directory)], capture_output=True, text=True, check=False)
    if mounted.returncode != 0:
        pytest.skip(f'cannot mount a tmpfs here: {mounted.stderr.strip()}')
    try:
        yield directory
    finally:
        subprocess.run(['umount', '-l', str(directory)], check=False)


def read_both(path: str) -> tuple[dict, list[int]]:
    """Read the log with LogReader and with the mcap library; return the scan, mcap's times.

    A log the writer had to leave cut (no room even for a bare footer: on a real file system
    the cut frees whole pages only, so it happens when the last whole record ends within a
    footer's length of a page's end) is read by the mcap library record by record, as a log
    cut by a SIGKILL is: its indexed reader needs the footer.
    """
    summary = LogReader(path).scan()
    with open(path, 'rb') as f:
        f.seek(-len(MAGIC), os.SEEK_END)
        ends_with_footer = f.read() == MAGIC
        f.seek(0)
        if ends_with_footer:
            times = [m.log_time
                     for _, _, m in make_reader(f).iter_messages(log_time_order=False)]
        else:
            assert not summary['complete']
            times = []
            with contextlib.suppress(EndOfFile):  # the cut: after the last whole record
                times.extend(record.log_time for record in StreamReader(f).records
                             if isinstance(record, Message))
    assert len(times) == summary['messages']
    return summary, times


# -- the writer --------------------------------------------------------------------------------
CLOCK = '/clock'
VOLUME = '/clot/volume_mm3'
STEPS = 2000


def write_until_full(path: Path, capacity: int) -> tuple[LogWriter | None, int | None, bool]:
    """Write STEPS steps of two streams to a disk of ``capacity``; return writer, last, failed."""
    stream = FullDisk(str(path), 'wb')
    stream.capacity = capacity
    try:
        writer = LogWriter(stream, flush_interval_ns=100_000_000, chunk_size=16 * 1024)
    except OSError:
        stream.close()
        return None, None, True
    try:
        writer.add_channel(CLOCK, 'rosgraph_msgs/msg/Clock')
        writer.add_channel(VOLUME, 'std_msgs/msg/Float64')
        writer.add_metadata('parameters', {'/robot_sim': '{"seed": 7}'})
        for k in range(STEPS):
            t = k * DT_NS
            clock = Clock()
            clock.clock.sec, clock.clock.nanosec = divmod(t, 1_000_000_000)
            writer.write(CLOCK, t, serialize_message(clock))
            writer.write(VOLUME, t, serialize_message(Float64(data=float(k))))
        writer.close()
    except OSError:
        return writer, writer.abort({'/robot_sim': {'seed': 7}}), True
    return writer, writer.last_log_time_in_file_ns, False


@pytest.mark.parametrize('capacity', [100, 700, 2_000, 9_000, 21_111, 60_000, 123_457,
                                      230_000, 10_000_000])
def test_writer_keeps_every_whole_record_and_reads_to_the_last_message(tmp_path, capacity):
    path = tmp_path / 'log.mcap'
    writer, last_ns, failed = write_until_full(path, capacity)
    assert path.stat().st_size <= capacity
    assert failed == (capacity < 10_000_000)
    if writer is None or last_ns is None:  # not even one chunk fitted
        assert not failed or path.stat().st_size < 30_000
        return
    summary, times = read_both(str(path))
    # a prefix of what was written: every message up to the last one in the file, in order
    written = [k * DT_NS for k in range(STEPS) for _ in (CLOCK, VOLUME)]
    count = summary['messages']
    assert count > 0 and times == written[:count]
    assert written[count - 1] == last_ns
    assert summary['end_s'] == pytest.approx(last_ns / 1e9)
    assert summary['damaged'] == []
    # complete only with its summary (README): a bare footer is a cut log
    assert summary['complete'] is writer.complete
    with open(path, 'rb') as f:
        data = f.read()
        assert data.endswith(MAGIC)
        f.seek(0)
        mcap_summary = make_reader(f).get_summary()
    if writer.complete:  # the summary fitted: it counts exactly what the file holds
        assert mcap_summary is not None
        assert mcap_summary.statistics.message_count == count
        assert mcap_summary.statistics.message_end_time == last_ns
        assert summary['parameters'] == {'/robot_sim': {'seed': 7}}
    else:
        assert mcap_summary is None
    if failed and capacity >= 60_000:
        # the disk was full: at most the chunk in progress (0.1 s of log time) and what did
        # not fit is lost
        assert path.stat().st_size > capacity - 16 * 1024 - 4096


# -- the recorder in-process: a full disk through its open_log seam ---------------------------
def test_recorder_stops_on_a_full_disk_with_one_error_and_a_diagnostic(tmp_path, capfd):
    capacity = 150_000
    context = make_context(DOMAIN_ID)
    executor = EventsExecutor(context=context)
    statuses: list[DiagnosticStatus] = []
    try:
        recorder = RecorderNode(open_log=full_disk(capacity), context=context,
                                parameter_overrides=[
                                    Parameter('output_dir', value=str(tmp_path))])
        rig = FakeRig(context)
        listener = rclpy.create_node('listener', context=context)
        listener.create_subscription(
            DiagnosticArray, '/diagnostics',
            lambda msg: statuses.extend(s for s in msg.status if s.name == 'recorder: log'),
            qos.RELIABLE_QOS)
        for node in rig.nodes + [recorder, listener]:
            executor.add_node(node)

        def tick():
            if not recorder.stopped_future.done():
                for _ in range(20):
                    rig.step()
        rig.sim.create_timer(0.001, tick)
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline and not recorder.stopped_future.done():
            executor.spin_once(timeout_sec=0.05)
        assert recorder.stopped_future.done(), 'the recorder never stopped'
        assert recorder.stopped_future.result() == 'No space left on device'
        end = time.monotonic() + 5.0
        while time.monotonic() < end and not any(
                s.level == DiagnosticStatus.ERROR for s in statuses):
            executor.spin_once(timeout_sec=0.05)
        steps = rig.step_index
        recorder.close()  # nothing more to do, no second error
        rig.destroy()
        recorder.destroy_node()
        listener.destroy_node()
    finally:
        executor.shutdown()
        rclpy.try_shutdown(context=context)
    err = capfd.readouterr().err
    assert 'Traceback' not in err and 'FATAL' not in err, err[-3000:]
    errors = [line for line in err.splitlines() if '[ERROR]' in line]
    assert len(errors) == 1, errors
    match = ERROR_LINE.search(errors[0])
    assert match, errors[0]
    reason, path, until_s = match.group(1), match.group(2), float(match.group(3))
    assert reason == 'No space left on device'
    assert path == recorder.log_path and path.startswith(str(tmp_path))
    assert recorder.written_until_ns is not None
    assert until_s == pytest.approx(recorder.written_until_ns / 1e9, abs=1e-3)
    assert 0.0 < until_s < steps * DT_NS / 1e9
    # the diagnostic names the file and the simulated time
    error = next(s for s in statuses if s.level == DiagnosticStatus.ERROR)
    values = {kv.key: kv.value for kv in error.values}
    assert values['path'] == path and values['error'] == 'No space left on device'
    assert float(values['written_until_s']) == pytest.approx(until_s, abs=1e-3)
    assert path in error.message and f'{until_s:.3f} s' in error.message
    # the file reads (both readers) to that time, every step of it
    assert Path(path).stat().st_size <= capacity
    summary, times = read_both(path)
    assert summary['end_s'] == pytest.approx(until_s, abs=1e-3)
    assert summary['damaged'] == []
    counts = {t['topic']: t['count'] for t in summary['topics']}
    assert counts['/clock'] == round(until_s * 1e9 / DT_NS) + 1
    assert max(times) == recorder.written_until_ns


def test_recorder_removes_a_log_that_no_message_reached(tmp_path, capfd):
    context = make_context(DOMAIN_ID)
    executor = EventsExecutor(context=context)
    try:
        recorder = RecorderNode(open_log=full_disk(20), context=context, parameter_overrides=[
            Parameter('output_dir', value=str(tmp_path))])
        rig = FakeRig(context)
        for node in rig.nodes + [recorder]:
            executor.add_node(node)
        rig.sim.create_timer(0.001, lambda: None if recorder.stopped_future.done()
                             else [rig.step() for _ in range(20)])
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline and not recorder.stopped_future.done():
            executor.spin_once(timeout_sec=0.05)
        assert recorder.stopped_future.done()
        recorder.close()
        rig.destroy()
        recorder.destroy_node()
    finally:
        executor.shutdown()
        rclpy.try_shutdown(context=context)
    assert list(tmp_path.iterdir()) == []  # no 0-byte (or header-only) log left
    assert recorder.log_path is None
    err = capfd.readouterr().err
    errors = [line for line in err.splitlines() if '[ERROR]' in line]
    assert len(errors) == 1 and 'removed (no message had reached it)' in errors[0], errors
    assert 'Traceback' not in err


def test_recorder_does_not_start_without_space(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(run_file, 'MIN_FREE_BYTES', 1 << 62)
    out = tmp_path / 'runs'
    # run_nodes installs its own signal handlers: give pytest's back
    handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        code = recorder_node.main(['--ros-args', '-p', f'output_dir:={out}'])
    finally:
        for signum, handler in handlers.items():
            signal.signal(signum, handler)
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("recorder: error: output_dir '"), err
    assert 'no space to record' in err[0]
    assert list(out.iterdir()) == []


# -- sim_node as a user runs it ----------------------------------------------------------------
def _sim_node(output_dir: Path, duration_s: float = 60.0) -> list[str]:
    return procs.ros2() + ['run', 'clot_ros', 'sim_node', '--ros-args',
                           '-p', f'duration_s:={duration_s}', '-p', 'real_time_factor:=0.0',
                           '-p', f'output_dir:={output_dir}']


def _assert_stopped_with_one_error(result: subprocess.CompletedProcess,
                                   reason: str) -> re.Match[str]:
    """Check exit 1, no traceback, one ERROR line naming ``reason``; return its match."""
    assert result.returncode == 1, result.stderr[-3000:]
    assert 'Traceback' not in result.stderr and 'FATAL' not in result.stderr, \
        result.stderr[-3000:]
    errors = [line for line in result.stderr.splitlines() if '[ERROR]' in line]
    assert len(errors) == 1, errors
    match = ERROR_LINE.search(errors[0])
    assert match and match.group(1) == reason, errors[0]
    return match


def _check_stopped_run(result: subprocess.CompletedProcess, output_dir: Path,
                       reason: str) -> None:
    match = _assert_stopped_with_one_error(result, reason)
    lines = [line for line in result.stdout.splitlines() if line.startswith('sim_node:')]
    assert len(lines) == 1, result.stdout
    summary = SUMMARY.match(lines[0])
    assert summary, lines[0]
    assert summary.group(1) == reason
    path, until_s = summary.group(3), float(summary.group(4))
    assert path == match.group(2) and path.startswith(str(output_dir))
    assert until_s == pytest.approx(float(match.group(3)), abs=0.01)
    assert float(summary.group(2)) < 60.0  # the run ended with the recording
    scan, times = read_both(path)
    assert scan['end_s'] == pytest.approx(float(match.group(3)), abs=1e-3)
    assert scan['damaged'] == [] and scan['messages'] > 0
    assert scan['parameters']['/magnet_driver']['frequency_hz'] == 35.0


def test_sim_node_on_a_full_disk_exits_1_with_the_reason(tmp_path):
    procs.require_built_package()
    with tmpfs(tmp_path / 'disk', '3m') as disk:
        result = procs.run(_sim_node(disk), DOMAIN_ID, timeout_s=300.0)
        _check_stopped_run(result, disk, 'No space left on device')
        assert len(list(disk.iterdir())) == 1


def test_sim_node_on_a_write_error_exits_1_with_the_reason(tmp_path):
    """No root needed: the process's file size limit makes the log's writes fail (EFBIG)."""
    procs.require_built_package()
    limit = 2_000_000

    def limit_file_size() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    result = subprocess.run(_sim_node(tmp_path), env=procs.env(DOMAIN_ID), capture_output=True,
                            text=True, timeout=300.0, check=False, preexec_fn=limit_file_size)
    _check_stopped_run(result, tmp_path, 'File too large')


def test_sim_node_without_space_at_start_exits_2_with_one_line(tmp_path):
    procs.require_built_package()
    with tmpfs(tmp_path / 'disk', '512k') as disk:
        result = procs.run(_sim_node(disk), DOMAIN_ID, timeout_s=300.0)
        assert result.returncode == 2, result.stderr[-3000:]
        assert 'Traceback' not in result.stderr
        lines = [line for line in result.stderr.splitlines() if 'error' in line.lower()]
        assert lines == [line for line in lines if line.startswith('sim_node: error: ')]
        assert len(lines) == 1 and 'no space to record' in lines[0], result.stderr[-3000:]
        assert list(disk.iterdir()) == []
        assert result.stdout.strip() == ''


# -- the standalone recorder -------------------------------------------------------------------
def test_recorder_executable_exits_1_on_a_write_error(tmp_path):
    """A recorder process next to the rig; its file size limit makes its writes fail (EFBIG)."""
    here = Path(__file__).resolve().parent
    env = procs.env(DOMAIN_ID)
    env['PYTHONPATH'] = str(here.parents[1]) + os.pathsep + env.get('PYTHONPATH', '')
    limit = 150_000

    def limit_file_size() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    rig = subprocess.Popen([sys.executable, str(here / 'rig_process.py'), str(tmp_path),
                            str(DOMAIN_ID), '--no-recorder'],
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
    out = tmp_path / 'runs'
    try:
        result = subprocess.run(
            [sys.executable, '-m', 'clot_ros.nodes.recorder_node', '--ros-args',
             '-p', f'output_dir:={out}'], env=env, capture_output=True, text=True,
            timeout=120.0, check=False, preexec_fn=limit_file_size)
    finally:
        rig.terminate()
        rig.wait(timeout=30)
    match = _assert_stopped_with_one_error(result, 'File too large')
    path = match.group(2)
    assert f'recorder: log {path}' in result.stderr.splitlines()
    scan, _ = read_both(path)
    assert scan['end_s'] == pytest.approx(float(match.group(3)), abs=1e-3)
    assert scan['damaged'] == [] and scan['messages'] > 0
