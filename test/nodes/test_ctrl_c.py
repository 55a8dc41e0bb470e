"""Ctrl-C on the launch file's node set during start-up: every process exits 0 (issue 23, 4).

A terminal's Ctrl-C reaches the whole process group and ``ros2 launch`` sends each node its own
SIGINT after it, so every node sees two. Each executable catches both stop signals from its
entry point's first line: a node stopped during its imports or while it builds its nodes
exits 0 at once (before launch's 5-s escalation to SIGTERM), and the second SIGINT, during its
shutdown or the interpreter's own, neither kills it (``process has died [exit code -2]``) nor
prints a traceback. (After the clock started: test_parameter_dump.py.)
"""

import os
from pathlib import Path
import signal
import subprocess
import time

import launch_procs
import node_procs as procs
import pytest
import rclpy
from rclpy.context import Context
from rclpy.node import Node
from ros_domains import reserve_domain

pytestmark = pytest.mark.ros

DOMAIN = reserve_domain()
START_TIMEOUT_S = 240.0  # a busy 2-core machine: six processes import rclpy, numba, scipy
LAUNCH_SIGTERM_TIMEOUT_S = 5.0  # launch escalates a SIGINT to SIGTERM after this
EXIT_TIMEOUT_S = 60.0


def _ctrl_c_twice(started: list[subprocess.Popen], cwd: Path) -> float:
    """SIGINT to the group, again 50 ms later; return the seconds until the last one exited."""
    group = started[0].pid
    t0 = time.monotonic()
    os.killpg(group, signal.SIGINT)
    time.sleep(0.05)  # the second SIGINT: launch's own, after the terminal's
    os.killpg(group, signal.SIGINT)
    try:
        for proc in started:
            proc.wait(timeout=EXIT_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        raise AssertionError(f'{proc.args[0]} still running {EXIT_TIMEOUT_S} s after '
                             'Ctrl-C') from None
    stop_s = time.monotonic() - t0
    for i, proc in enumerate(started):
        output = (cwd / f'{i}.out').read_text(errors='replace')
        assert proc.returncode == 0, f'{proc.args[0]} exited {proc.returncode}:\n{output}'
        assert 'Traceback' not in output, output
    return stop_s


def _wait(condition, started: list[subprocess.Popen], what: str) -> None:
    end = time.monotonic() + START_TIMEOUT_S
    while not condition():
        for proc in started:
            assert proc.poll() is None, f'{proc.args[0]} exited {proc.returncode}'
        assert time.monotonic() < end, f'not {what} after {START_TIMEOUT_S} s'
        time.sleep(0.02)


def test_ctrl_c_while_the_nodes_import(tmp_path):
    """Two SIGINTs as soon as every process caught them: mid-imports (seconds of numba)."""
    procs.require_built_package()
    lines = launch_procs.command_lines()
    started = launch_procs.start_group(list(lines.values()), tmp_path, DOMAIN)
    try:
        _wait(lambda: all(launch_procs.catches_stop_signals(p) for p in started), started,
              'catching SIGINT')
        stop_s = _ctrl_c_twice(started, tmp_path)
    finally:
        procs.kill_if_running(*started)
    assert stop_s < LAUNCH_SIGTERM_TIMEOUT_S, f'stopped in {stop_s:.1f} s'
    assert not list((tmp_path / 'runs').glob('*.mcap'))  # nothing had started


def test_ctrl_c_while_robot_sim_waits_for_its_peers(tmp_path):
    """Two SIGINTs once every node is in the graph, before the clock starts."""
    procs.require_built_package()
    lines = launch_procs.command_lines()
    context = Context()
    rclpy.init(context=context, domain_id=DOMAIN)
    observer = Node('test_ctrl_c', context=context)
    started = launch_procs.start_group(list(lines.values()), tmp_path, DOMAIN)
    try:
        def all_in_graph() -> bool:
            names = {name for name, _ in observer.get_node_names_and_namespaces()}
            return names >= set(lines)

        _wait(all_in_graph, started, 'every node in the graph')
        stop_s = _ctrl_c_twice(started, tmp_path)
    finally:
        procs.kill_if_running(*started)
        observer.destroy_node()
        rclpy.try_shutdown(context=context)
    assert stop_s < LAUNCH_SIGTERM_TIMEOUT_S, f'stopped in {stop_s:.1f} s'
