"""sim_node with its Foxglove bridge on a free port, for tests with real clients."""

from collections.abc import Callable
from pathlib import Path
import re
import signal
import subprocess
from typing import Any

import node_procs as procs

SERVING = re.compile(r'\[foxglove_bridge\]: serving ws://127\.0\.0\.1:(\d+)')


def with_serving_sim_node(tmp_path: Path, domain: int, real_time_factor: float,
                          session: Callable[[int], Any], parameters: tuple[str, ...] = ()
                          ) -> tuple[int, Any, str]:
    """Run ``session(port)`` against a running sim_node, then stop it with Ctrl-C.

    Returns (sim_node's exit status, what ``session`` returned, its stderr). Asserts that the
    rig still ran when the session ended (nothing a client does may stop it).
    """
    procs.require_built_package()
    args = procs.ros2() + ['run', 'clot_ros', 'sim_node', '--ros-args', '-p',
                           'foxglove_port:=0', '-p', f'real_time_factor:={real_time_factor}',
                           '-p', f'output_dir:={tmp_path}']
    for parameter in parameters:  # NAME:=VALUE
        args += ['-p', parameter]
    err = tmp_path / 'stderr.txt'
    with open(err, 'w') as stderr, open(tmp_path / 'stdout.txt', 'w') as stdout:
        proc = subprocess.Popen(args, env=procs.env(domain), stdout=stdout, stderr=stderr)
        try:
            assert procs.wait_for_text(err, '[robot_sim]: running', 120.0, proc), (
                err.read_text()[-3000:])
            match = SERVING.search(err.read_text())
            assert match, err.read_text()[-3000:]
            result = session(int(match.group(1)))
            assert proc.poll() is None, err.read_text()[-3000:]  # the rig runs on
            proc.send_signal(signal.SIGINT)
            code = proc.wait(timeout=60.0)
        finally:
            procs.kill_if_running(proc)
    return code, result, err.read_text()
