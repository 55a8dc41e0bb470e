"""``clot-ros info`` and ``clot-ros report`` on complete, truncated, damaged and foreign files."""

import json
import os
from pathlib import Path
import subprocess
import sys

from fake_rig import record_rig
from mcap.reader import make_reader
import pytest
from ros_domains import reserve_domain

pytestmark = pytest.mark.ros
DOMAIN_ID = reserve_domain()
ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope='module')
def log(tmp_path_factory):
    return Path(record_rig(tmp_path_factory.mktemp('runs'), DOMAIN_ID, steps=1500)[0])


def clot_ros(*args):
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get('PYTHONPATH', ''))
    return subprocess.run([sys.executable, '-m', 'clot_ros', *map(str, args)],
                          capture_output=True, text=True, env=env, timeout=120, check=False)


def test_info_json_is_the_contract_form(log):
    result = clot_ros('info', log, '--json')
    assert result.returncode == 0, result.stderr
    info = json.loads(result.stdout)
    assert set(info) == {'topics', 'start_s', 'end_s', 'duration_s', 'complete', 'parameters',
                         'damaged'}
    assert info['complete'] is True and info['damaged'] == []
    assert info['start_s'] == 0.0 and info['end_s'] == pytest.approx(14.99)
    assert info['duration_s'] == pytest.approx(14.99)
    topics = {t['topic']: t for t in info['topics']}
    assert topics['/robot/pose'] == {
        'topic': '/robot/pose', 'type': 'geometry_msgs/msg/PoseStamped', 'count': 1500}
    assert info['parameters']['/syringe_pump']['flow_rate_ml_per_h'] == 10.0


def test_info_human_form(log):
    result = clot_ros('info', log)
    assert result.returncode == 0, result.stderr
    out = result.stdout
    assert 'frequency 35 Hz' in out and 'flow 10 ml/h (saline)' in out
    assert 'volume 94.250 mm3 -> 94.100 mm3' in out
    assert '/camera/image_raw' in out and 'complete' in out
    assert 'inputs:    unknown (no robot_sim: simulation status' in out  # a fake rig's log


def test_truncated_and_damaged_logs_read_as_far_as_they_go(log, tmp_path):
    data = log.read_bytes()
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(data[:len(data) * 2 // 3])
    result = clot_ros('info', cut, '--json')
    assert result.returncode == 0
    info = json.loads(result.stdout)
    assert info['complete'] is False and 0 < info['end_s'] < 14.99
    assert 'warning' in result.stderr and 'Traceback' not in result.stderr
    damaged = tmp_path / 'damaged.mcap'
    with open(log, 'rb') as f:
        chunks = make_reader(f).get_summary().chunk_indexes
    middle = chunks[len(chunks) // 2].chunk_start_offset + 200  # inside a chunk's records
    damaged.write_bytes(data[:middle] + bytes(b ^ 0xFF for b in data[middle:middle + 64])
                        + data[middle + 64:])
    result = clot_ros('info', damaged, '--json')
    assert result.returncode == 0, result.stderr
    info = json.loads(result.stdout)
    assert info['complete'] is False
    # a damaged chunk is skipped, the rest still reads
    original = json.loads(clot_ros('info', log, '--json').stdout)
    total = sum(t['count'] for t in original['topics'])
    assert 0.5 * total < sum(t['count'] for t in info['topics']) < total
    result = clot_ros('report', cut, '-o', tmp_path / 'cut_report')
    assert result.returncode == 0, result.stderr
    assert 'INCOMPLETE' in (tmp_path / 'cut_report' / 'summary.txt').read_text()


@pytest.mark.parametrize('content, message', [
    (None, 'no such file'), (b'', 'empty file'), (b'lab notes\n', 'not an MCAP file'),
    (b'\x89MCAP0\r\n' + bytes(range(256)) * 8, 'no readable MCAP records')])
def test_unreadable_inputs_give_one_error_line(tmp_path, content, message):
    path = tmp_path / 'bad.mcap'
    if content is not None:
        path.write_bytes(content)
    for command in ('info', 'report'):
        args = [command, path] + (['-o', tmp_path / 'r'] if command == 'report' else [])
        result = clot_ros(*args)
        assert result.returncode == 2
        lines = result.stderr.strip().splitlines()
        assert message in lines[-1] and 'Traceback' not in result.stderr
        assert len([line for line in lines if 'error' in line]) == 1



def test_paths_that_are_no_regular_file_give_one_error_line(tmp_path):
    fifo = tmp_path / 'fifo.mcap'
    os.mkfifo(fifo)  # no writer: opening it would wait forever
    loop = tmp_path / 'loop.mcap'
    loop.symlink_to(loop.name)
    for path, message in ((fifo, 'not a regular file'), (Path('/dev/zero'), 'not a regular file'),
                          (loop, 'Too many levels of symbolic links'),
                          (tmp_path / ('x' * 100_000), 'File name too long')):
        for command in ('info', 'report'):
            args = [command, path] + (['-o', tmp_path / 'r'] if command == 'report' else [])
            result = clot_ros(*args)
            lines = result.stderr.strip().splitlines()
            assert result.returncode == 2, (path.name[:20], command, result.stderr[-2000:])
            assert 'Traceback' not in result.stderr and len(lines) == 1, lines
            assert message in lines[0] and len(lines[0]) < 1000, lines[0][:300]


def test_report_of_two_runs_in_one_file(log, tmp_path):
    both = tmp_path / 'both.mcap'  # cat run.mcap run.mcap: every time twice
    both.write_bytes(log.read_bytes() * 2)
    result = clot_ros('report', both, '-o', tmp_path / 'both_report')
    assert result.returncode == 0 and 'Traceback' not in result.stderr, result.stderr[-2000:]
    assert (tmp_path / 'both_report' / 'summary.txt').exists()

def test_report_writes_labelled_plots_and_a_summary(log, tmp_path):
    out = tmp_path / 'report'
    result = clot_ros('report', log, '-o', out)
    assert result.returncode == 0, result.stderr
    for name in ('volume_ratio.png', 'removal_rate.png', 'speed_frequency.png'):
        assert (out / name).read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    summary = json.loads((out / 'summary.json').read_text())
    # the fake clot shrinks 1e-4 mm3 per 10 ms step: -0.6 mm3/min
    assert summary['fitted_removal_rate_mm3_per_min'] == pytest.approx(-0.6, rel=1e-6)
    assert summary['mean_speed_mm_per_s'] == pytest.approx(15.0)
    assert 'removal rate' in (out / 'summary.txt').read_text()
