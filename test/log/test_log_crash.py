"""Hard kills and signals: a SIGKILLed recording stays readable; SIGINT/SIGTERM finalise it."""

import json
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

from mcap.reader import make_reader
import pytest
from ros_domains import reserve_domain

from clot_ros.log.reader import LogReader

pytestmark = pytest.mark.ros
DOMAIN_ID = reserve_domain()
HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]


def env() -> dict:
    return dict(os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID),
                ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
                PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get('PYTHONPATH', ''))


def wait_for(condition, timeout_s: float, what: str):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError(f'timed out waiting for {what}')


def test_sigkill_loses_at_most_about_a_second(tmp_path):
    proc = subprocess.Popen([sys.executable, str(HERE / 'rig_process.py'), str(tmp_path),
                             str(DOMAIN_ID), '--pause-after', '2500'],
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                            env=env())
    try:
        line = proc.stdout.readline()  # blocks until the rig has paused (or the process died)
        assert line.startswith('PAUSED'), line
        _, last_ns, path = line.split()
    finally:
        proc.kill()  # SIGKILL: no cleanup at all
        proc.wait(timeout=10)
        proc.stdout.close()
    log = LogReader(path)
    summary = log.scan()
    assert summary['complete'] is False
    counts = {t['topic']: t['count'] for t in summary['topics']}
    assert counts['/clock'] > 0
    lost_s = (int(last_ns) / 1e9) - summary['end_s']
    print(f'SIGKILL lost {lost_s:.3f} s of simulated data')
    assert lost_s <= 1.0, f'{lost_s:.3f} s of simulated data lost'
    assert summary['parameters']['/magnet_driver']['frequency_hz'] == 35.0
    # the CLI reads it too, and says it is incomplete
    result = subprocess.run([sys.executable, '-m', 'clot_ros', 'info', path, '--json'],
                            capture_output=True, text=True, env=env(), timeout=60, check=False)
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)['complete'] is False


@pytest.mark.parametrize('sig', [signal.SIGINT, signal.SIGTERM])
def test_recorder_executable_finalises_on_signal(tmp_path, sig):
    rig = subprocess.Popen([sys.executable, str(HERE / 'rig_process.py'), str(tmp_path),
                            str(DOMAIN_ID), '--no-recorder'],
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env())
    out = tmp_path / 'runs'
    recorder = subprocess.Popen(
        [sys.executable, '-m', 'clot_ros.nodes.recorder_node', '--ros-args',
         '-p', f'output_dir:={out}'], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
        text=True, env=env())
    try:
        path = wait_for(lambda: next(iter(out.glob('*.mcap')), None), 30.0,
                        'the log file')
        wait_for(lambda: path.stat().st_size > 20000, 30.0, 'recorded data')
        recorder.send_signal(sig)
        _, stderr = recorder.communicate(timeout=30)
    finally:
        for proc in (recorder, rig):
            if proc.poll() is None:
                proc.kill()
                proc.wait(timeout=10)
    assert recorder.returncode == 0, stderr
    assert 'Traceback' not in stderr
    assert f'recorder: log {path}' in stderr
    assert [p.name for p in out.iterdir()] == [path.name]
    with open(path, 'rb') as f:
        stats = make_reader(f).get_summary().statistics  # summary and index are there
    assert stats.message_count > 0
    log = LogReader(path)
    assert log.scan()['complete'] is True, (log.problems, stderr)
