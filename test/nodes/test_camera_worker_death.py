"""The camera's worker process killed while sim_node runs: reported, and the run says incomplete.

The camera goes on in its node thread (one frame skipped, recalibrated on its last estimate),
so the log keeps every topic to the end; but a frame is missing, so the summary line says
``incomplete`` with the simulated time the worker died, and the exit status is 1 (a script
running a study must not take the run as a clean one).
"""

import os
from pathlib import Path
import signal
import sys

import pytest
from ros_domains import reserve_domain

sys.path.insert(0, str(Path(__file__).resolve().parent))
import node_procs as procs  # noqa: E402

pytestmark = pytest.mark.ros

DOMAIN = reserve_domain()
WORKER_MODULE = 'clot_ros.camera.worker'


def descendants(pid: int) -> list[int]:
    """Return the process ids below ``pid`` (children first), read from /proc."""
    found: list[int] = []
    queue = [pid]
    while queue:
        parent = queue.pop(0)
        for children in Path(f'/proc/{parent}/task').glob('*/children'):
            try:
                kids = [int(k) for k in children.read_text().split()]
            except OSError:
                continue  # the task ended meanwhile
            found += kids
            queue += kids
    return found


def camera_worker_of(pid: int) -> int | None:
    """Return the camera worker process started under ``pid`` (None: not started yet)."""
    for child in descendants(pid):
        try:
            cmdline = Path(f'/proc/{child}/cmdline').read_bytes().split(b'\0')
        except OSError:
            continue
        if WORKER_MODULE.encode() in cmdline:
            return child
    return None


def test_sim_node_whose_camera_worker_dies_reports_an_incomplete_run(tmp_path):
    procs.require_built_package()
    out = tmp_path / 'runs'
    err = tmp_path / 'stderr.txt'
    with open(err, 'w') as stderr:
        proc, _ = procs.start_recording_sim_node(out, stderr, DOMAIN, duration_s=20.0)
        try:
            worker = camera_worker_of(proc.pid)
            assert worker is not None, descendants(proc.pid)
            os.kill(worker, signal.SIGKILL)
            stdout, _ = proc.communicate(timeout=180.0)
        finally:
            procs.kill_if_running(proc)
    text = err.read_text()
    assert proc.returncode == 1, (proc.returncode, text[-3000:])
    assert 'Traceback' not in text
    errors = [line for line in text.splitlines() if '[ERROR]' in line]
    assert any('camera worker process' in line for line in errors), text[-3000:]
    summary = [line for line in stdout.splitlines() if line.startswith('sim_node:')]
    assert len(summary) == 1, stdout
    assert summary[0].startswith('sim_node: incomplete: the camera worker process died at t = '), \
        summary
    assert '20.00 s simulated' in summary[0], summary  # the run went on to its end
    assert summary[0].split('log ')[-1].endswith('.mcap'), summary
