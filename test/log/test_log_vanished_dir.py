"""The output directory removed while sim_node records (``rm -rf runs/``): reported, exit 1.

The open file stays writable but unreachable; before, the run ended "done" with exit 0 and a
summary naming a file that was gone. Now: one ERROR line, ``/diagnostics`` (the recorder's
ERROR status is in no log: there is no log), a ``recording stopped`` summary, exit status 1.
"""

from pathlib import Path
import shutil
import sys

import pytest
from ros_domains import reserve_domain

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'nodes'))
import node_procs as procs  # noqa: E402

pytestmark = pytest.mark.ros

DOMAIN = reserve_domain()


def test_sim_node_whose_output_dir_vanishes_says_so_and_exits_1(tmp_path):
    procs.require_built_package()
    out = tmp_path / 'runs'
    err = tmp_path / 'stderr.txt'
    with open(err, 'w') as stderr:
        proc, path = procs.start_recording_sim_node(out, stderr, DOMAIN, duration_s=600.0)
        try:
            shutil.rmtree(out)
            stdout, _ = proc.communicate(timeout=120.0)
        finally:
            procs.kill_if_running(proc)
    text = err.read_text()
    assert proc.returncode == 1, (proc.returncode, text[-3000:])
    assert 'Traceback' not in text
    errors = [line for line in text.splitlines() if '[ERROR]' in line]
    assert len(errors) == 1 and 'removed while recording' in errors[0], errors
    assert str(path) in errors[0]
    summary = [line for line in stdout.splitlines() if line.startswith('sim_node:')]
    assert len(summary) == 1, stdout
    assert summary[0].startswith('sim_node: recording stopped: the log file was removed'), \
        summary
    assert summary[0].endswith('log none'), summary
