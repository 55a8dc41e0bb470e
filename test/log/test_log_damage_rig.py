"""The issue's three cases on a log written by the real recorder (over DDS).

Each channel of such a log is defined only in the first chunk that uses it; the oracle and the
damage generators are those of test_log_damage.py (from the MCAP spec, not from the reader).
"""

from pathlib import Path

from fake_rig import record_rig
import pytest
from ros_domains import reserve_domain
from test_log_damage import check, flip, recoverable, spec_chunks

from clot_ros.log.reader import LogReader

pytestmark = pytest.mark.ros
DOMAIN_ID = reserve_domain()
CAMERA = '/camera/image_raw'


@pytest.fixture(scope='module')
def log(tmp_path_factory) -> Path:
    # Uncompressed chunks: the cases below find and damage records inside them.
    return Path(record_rig(tmp_path_factory.mktemp('runs'), DOMAIN_ID, steps=1500,
                           compression='none')[0])


def test_recorded_log_damage(log, tmp_path):
    data = log.read_bytes()
    chunks = spec_chunks(data)
    intact = LogReader(log).scan()
    assert intact['complete'] is True and intact['messages'] == sum(c for _, _, c in chunks)
    topics = {t['topic'] for t in intact['topics']}
    # the camera's channel record: in the first chunk that holds the topic's name
    start, end, count = next(c for c in chunks if CAMERA.encode() in data[c[0]:c[1]])
    assert all(CAMERA.encode() not in data[c[0]:c[1]] for c in chunks if c[0] > start)
    # 1. one flipped byte in the chunk that defines the camera channel: no topic disappears,
    # and its records are read one by one (at most the one holding the byte is lost)
    _, summary = check(tmp_path, data, flip(data, (start + end) // 2), 'defining_chunk')
    assert {t['topic'] for t in summary['topics']} == topics
    [region] = summary['damaged']
    assert 'CRC mismatch' in region['reason'] and region['messages_lost'] <= 1
    assert summary['messages'] >= intact['messages'] - 1
    # 2. one flipped bit in a chunk's length, 3. its opcode changed: the index says where the
    # chunk ends, its CRC holds; nothing is lost, the damage is reported
    middle = chunks[len(chunks) // 2]
    for name, at, mask in (('length', middle[0] + 3, 0x08), ('opcode', middle[0], 0xFF)):
        _, summary = check(tmp_path, data, flip(data, at, mask), name)
        assert summary['messages'] == intact['messages'], name
        assert [r['messages_lost'] for r in summary['damaged']] == [0], name
    # its records' length damaged: only that chunk is lost, the statistics' count disagrees
    log_, summary = check(tmp_path, data, flip(data, middle[0] + 41, 0x10), 'records_length')
    assert summary['messages'] == intact['messages'] - middle[2]
    assert any('statistics' in p for p in log_.problems)
    # truncation at many points: as much as the oracle recovers
    for i in range(1, 12):
        cut = len(data) * i // 12
        _, summary = check(tmp_path, data, data[:cut], f'cut_{i}')
        assert summary['messages'] == recoverable(data, data[:cut])
