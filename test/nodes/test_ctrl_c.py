"""Ctrl-C on the launch file's node set during start-up: every process exits 0 (issue 23, 4).

A terminal's Ctrl-C reaches the whole process group and ``ros2 launch`` sends each node its own
SIGINT after it, so every node sees two. Each executable catches both stop signals from its
entry point's first line: a node stopped during its imports or while it builds its nodes exits
0 at once (idle: within 1 s, before launch's 5-s escalation to SIGTERM), and the second SIGINT,
during its shutdown or the interpreter's own, neither kills it (``process has died [exit code
-2]``) nor prints a traceback; nor does the camera's worker process, just started. (After the
clock started: test_parameter_dump.py.)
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
# launch escalates a SIGINT to SIGTERM after 5 s (an ERROR line, the node still exits 0: it
# catches SIGTERM too). Idle, every node is gone in 0.3-1 s; the bound allows a busy machine.
STOP_BOUND_S = 15.0
EXIT_TIMEOUT_S = 60.0


def _ctrl_c_twice(started: list[subprocess.Popen], cwd: Path) -> dict[str, float]:
    """SIGINT to the group, again 50 ms later; return each node's seconds until it exited."""
    group = started[0].pid
    t0 = time.monotonic()
    os.killpg(group, signal.SIGINT)
    time.sleep(0.05)  # the second SIGINT: launch's own, after the terminal's
    os.killpg(group, signal.SIGINT)
    stop_s: dict[str, float] = {}
    while len(stop_s) < len(started):
        for proc in started:
            name = Path(proc.args[0]).name
            if name not in stop_s and proc.poll() is not None:
                stop_s[name] = time.monotonic() - t0
        if time.monotonic() - t0 > EXIT_TIMEOUT_S:
            raise AssertionError(f'still running {EXIT_TIMEOUT_S} s after Ctrl-C: '
                                 f'{[p.args[0] for p in started if p.poll() is None]}')
        time.sleep(0.01)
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
    assert max(stop_s.values()) < STOP_BOUND_S, stop_s
    assert not list((tmp_path / 'runs').glob('*.mcap'))  # nothing had started


def test_ctrl_c_while_robot_sim_waits_for_its_peers(tmp_path):
    """Two SIGINTs once every node is in the graph, before the clock starts."""
    procs.require_built_package()
    namespace = f'ctrl_c_{os.getpid()}'  # a node of that name is one of these processes
    lines = launch_procs.command_lines(namespace=namespace)
    context = Context()
    rclpy.init(context=context, domain_id=DOMAIN)
    observer = Node('test_ctrl_c', context=context)
    started = launch_procs.start_group(list(lines.values()), tmp_path, DOMAIN)
    try:
        def all_in_graph() -> bool:
            names = {name for name, ns in observer.get_node_names_and_namespaces()
                     if ns == f'/{namespace}'}
            return names >= set(lines) and all(
                launch_procs.catches_stop_signals(p) for p in started)

        _wait(all_in_graph, started, 'every node in the graph')
        stop_s = _ctrl_c_twice(started, tmp_path)
    finally:
        procs.kill_if_running(*started)
        observer.destroy_node()
        rclpy.try_shutdown(context=context)
    assert max(stop_s.values()) < STOP_BOUND_S, stop_s
