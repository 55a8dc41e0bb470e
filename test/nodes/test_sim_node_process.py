"""sim_node as a user runs it: `ros2 run clot_ros sim_node --ros-args ...` in a subprocess."""

import os
from pathlib import Path
import re
import signal
import subprocess
import sys
import time

import node_procs as procs
import pytest
from ros_domains import reserve_domain

pytestmark = pytest.mark.ros

DOMAIN = reserve_domain()
SUMMARY = re.compile(
    r'^sim_node: (done|interrupted): (\d+\.\d+) s simulated in \d+\.\d+ s \(.*\); clot volume '
    r'(\d+\.\d+) -> (\d+\.\d+) mm3; mean removal rate (-?\d+\.\d+) mm3/min; log (\S+)$')


def _sim_node(*params: str) -> list[str]:
    args = procs.ros2() + ['run', 'clot_ros', 'sim_node', '--ros-args']
    for param in params:
        args += ['-p', param]
    return args


def test_sim_node_exits_zero_after_duration_with_one_summary_line(tmp_path):
    procs.require_built_package()
    result = procs.run(_sim_node('frequency_hz:=35.0', 'duration_s:=2.0',
                                 'real_time_factor:=0.0', f'output_dir:={tmp_path}'),
                       DOMAIN, timeout_s=300.0)
    assert result.returncode == 0, result.stderr[-3000:]
    assert 'Traceback' not in result.stderr
    lines = [line for line in result.stdout.splitlines() if line.startswith('sim_node:')]
    assert len(lines) == 1, result.stdout
    match = SUMMARY.match(lines[0])
    assert match, lines[0]
    assert match.group(1) == 'done' and float(match.group(2)) == 2.0
    assert 90.0 < float(match.group(3)) < 100.0
    log_path = match.group(6)
    if log_path != 'none':  # the recorder is part of sim_node once its module exists
        assert log_path.startswith(str(tmp_path)) and log_path.endswith('.mcap')
        with open(log_path, 'rb') as stream:
            assert stream.read(8) == b'\x89MCAP0\r\n'
        info = procs.run([sys.executable, '-m', 'clot_ros', 'info', log_path], DOMAIN,
                         timeout_s=120.0)
        assert 'inputs:    every tick had its inputs (deterministic)' in info.stdout, info


@pytest.mark.parametrize('signum', [signal.SIGINT, signal.SIGTERM])
@pytest.mark.parametrize('to_group', [False, True], ids=['process', 'process_group'])
@pytest.mark.parametrize('real_time_factor', ['1.0', '0.0'])
def test_sim_node_signal_exits_zero_without_traceback(tmp_path, signum, to_group,
                                                      real_time_factor):
    """Ctrl-C or SIGTERM, to sim_node or its process group (timeout, systemd), at any speed.

    At real_time_factor 0 the rig never idles: the stop must not wait for a quiet moment.
    """
    procs.require_built_package()
    err = tmp_path / 'stderr.txt'
    with open(err, 'w') as stderr, open(tmp_path / 'stdout.txt', 'w') as stdout:
        proc = subprocess.Popen(
            _sim_node(f'real_time_factor:={real_time_factor}', f'output_dir:={tmp_path}'),
            env=procs.env(DOMAIN), stdout=stdout, stderr=stderr, start_new_session=to_group)
        try:
            assert procs.wait_for_text(err, '[robot_sim]: running', 240.0, proc), (
                err.read_text()[-3000:])
            if to_group:  # the camera's worker process receives it too
                os.killpg(proc.pid, signum)
            else:
                proc.send_signal(signum)
            code = proc.wait(timeout=30.0)
        finally:
            procs.kill_if_running(proc)
    text = err.read_text()
    assert code == 0, text[-3000:]
    assert 'Traceback' not in text and 'FATAL' not in text, text[-3000:]
    summary = (tmp_path / 'stdout.txt').read_text().strip().splitlines()
    assert len(summary) == 1 and SUMMARY.match(summary[0]), summary
    assert SUMMARY.match(summary[0]).group(1) == 'interrupted'
    # A normal shutdown: nothing to complain about (the camera's worker outlives the signal).
    assert '[ERROR]' not in text, text[-3000:]
    assert not [line for line in text.splitlines() if '[WARN]' in line and (
        'worker' in line or 'closing' in line)], text[-3000:]


@pytest.mark.parametrize('ros_args, error', [
    (['--params-file', '/nonexistent/params.yaml'],
     "sim_node: error: Couldn't parse params file: '--params-file /nonexistent/params.yaml'"),
    (['-p', ':=3'], "sim_node: error: Couldn't parse parameter override rule: '-p :=3'"),
    (['--bogus'], 'sim_node: error: unknown ROS arguments: --bogus'),
    (['-p', 'seed:=-1'],
     'sim_node: error: robot_sim: invalid parameter: seed = -1 is out of range [0, 2147483647]'),
    (['-p', 'method:=foo'], 'sim_node: error: virtual_camera: invalid parameter: method must '
     'be one of optical_depth, silhouette'),
    (['-p', 'robot_optical_depth_low:=15.0'], 'sim_node: error: virtual_camera: invalid '
     'parameters: robot_optical_depth_low must not exceed robot_optical_depth'),
    # rclpy ignores a value that no node declares: the run would go at the default
    (['-p', 'frequncy_hz:=30.0'], 'sim_node: error: unknown parameter frequncy_hz (did you '
     'mean frequency_hz?): no node it was given to declares it'),
    (['-p', 'robot_sim:frequency_hz:=30.0', '-p', 'colour:=red'],
     'sim_node: error: unknown parameters colour, frequency_hz (given to robot_sim; it is a '
     'parameter of magnet_driver): no node they were given to declares them'),
    # rclpy reads these only for publishers made with QoSOverridingOptions: none here
    (['-p', 'qos_overrides./clock.publisher.depth:=10'], 'sim_node: error: unknown parameter '
     'qos_overrides./clock.publisher.depth (no clot_ros node takes QoS overrides)'),
])
def test_sim_node_bad_start_up_input_is_one_line_and_exit_2(tmp_path, ros_args, error):
    """Argument errors of rcl, and values refused only together, are start-up errors too."""
    procs.require_built_package()
    args = procs.ros2() + ['run', 'clot_ros', 'sim_node', '--ros-args', *ros_args,
                           '-p', 'duration_s:=0.5', '-p', f'output_dir:={tmp_path}']
    result = procs.run(args, DOMAIN, timeout_s=300.0)
    assert result.returncode == 2, result.stderr
    assert 'Traceback' not in result.stderr
    errors = [line for line in result.stderr.splitlines() if line.startswith('sim_node:')]
    assert len(errors) == 1 and errors[0].startswith(error), errors
    assert list(tmp_path.iterdir()) == []  # nothing recorded


def test_sim_node_bad_parameter_is_one_line_error():
    procs.require_built_package()
    result = procs.run(_sim_node('frequency_hz:=500.0', 'duration_s:=1.0'), DOMAIN,
                       timeout_s=300.0)
    assert result.returncode == 2
    assert 'Traceback' not in result.stderr
    errors = [line for line in result.stderr.splitlines() if 'error' in line]
    assert errors == [
        'sim_node: error: magnet_driver: invalid parameter: frequency_hz = 500.0 is out of '
        'range [-100, 100]']


def test_robot_sim_alone_exits_zero_after_duration():
    procs.require_built_package()
    result = procs.run(procs.ros2() + ['run', 'clot_ros', 'robot_sim', '--ros-args', '-p',
                                       'duration_s:=0.5', '-p', 'real_time_factor:=0.0'],
                       DOMAIN, timeout_s=300.0)
    assert result.returncode == 0, result.stderr[-3000:]
    assert 'finished after 0.50 s of simulated time' in result.stderr


def test_magnet_driver_alone_stops_on_sigint(tmp_path):
    procs.require_built_package()
    err = tmp_path / 'stderr.txt'
    with open(err, 'w') as stderr:
        proc = subprocess.Popen(procs.ros2() + ['run', 'clot_ros', 'magnet_driver'],
                                env=procs.env(DOMAIN), stdout=subprocess.DEVNULL,
                                stderr=stderr)
        try:
            # Up when its parameter services answer (the stand-in ros2 polls for the node).
            got = procs.run(procs.ros2() + ['param', 'get', '/magnet_driver', 'frequency_hz',
                                            '--timeout', '120'], DOMAIN, timeout_s=180.0)
            assert got.stdout == 'Double value is: 35.0\n', got.stderr
            proc.send_signal(signal.SIGINT)
            code = proc.wait(timeout=30.0)
        finally:
            procs.kill_if_running(proc)
    assert code == 0
    assert 'Traceback' not in err.read_text()


def _catches(pid: int, signum: int) -> bool:
    """Whether process ``pid`` has a handler for ``signum`` (its /proc status SigCgt)."""
    try:
        status = Path(f'/proc/{pid}/status').read_text()
    except OSError:
        return False
    caught = int(next(line.split()[1] for line in status.splitlines()
                      if line.startswith('SigCgt:')), 16)
    return bool(caught >> (signum - 1) & 1)


@pytest.mark.parametrize('signum, when', [(signal.SIGHUP, 'running'),
                                          (signal.SIGTERM, 'start-up')])
def test_sighup_and_a_sigterm_during_start_up_end_the_run_like_ctrl_c(tmp_path, signum, when):
    """A closed terminal (SIGHUP to the session) or a SIGTERM while sim_node still imports.

    Both: exit 0 without a traceback. Running: one summary line (interrupted) and a log
    `clot-ros info` reads complete; still importing, nothing had started (no summary, no log).
    """
    procs.require_built_package()
    err = tmp_path / 'stderr.txt'
    with open(err, 'w') as stderr, open(tmp_path / 'stdout.txt', 'w') as stdout:
        proc = subprocess.Popen(
            _sim_node('real_time_factor:=1.0', f'output_dir:={tmp_path}'),
            env=procs.env(DOMAIN), stdout=stdout, stderr=stderr, start_new_session=True)
        try:
            if when == 'running':
                assert procs.wait_for_text(err, '[robot_sim]: running', 240.0, proc), (
                    err.read_text()[-3000:])
                os.killpg(proc.pid, signum)  # the whole session, camera worker included
            else:  # as soon as its handler is in: during the imports, before any node
                deadline = time.monotonic() + 60.0
                while not _catches(proc.pid, signum):
                    assert time.monotonic() < deadline and proc.poll() is None
                    time.sleep(0.005)
                # before rclpy is even loaded (the runner's handlers come after it)
                assert '_rclpy_pybind11' not in Path(f'/proc/{proc.pid}/maps').read_text()
                proc.send_signal(signum)
            code = proc.wait(timeout=120.0)
        finally:
            procs.kill_if_running(proc)
    text = err.read_text()
    assert code == 0, (code, text[-3000:])
    assert 'Traceback' not in text and '[ERROR]' not in text, text[-3000:]
    summary = (tmp_path / 'stdout.txt').read_text().strip().splitlines()
    if when == 'start-up':
        assert summary == [] and not list(tmp_path.rglob('*.mcap')), summary
        return
    assert len(summary) == 1 and SUMMARY.match(summary[0]), summary
    assert SUMMARY.match(summary[0]).group(1) == 'interrupted'
    log_path = SUMMARY.match(summary[0]).group(6)
    if log_path != 'none':  # a stop before the first message leaves no log
        info = procs.run([sys.executable, '-m', 'clot_ros', 'info', log_path, '--json'],
                         DOMAIN, timeout_s=120.0)
        assert info.returncode == 0 and '"complete": true' in info.stdout, info
