"""Damaged and truncated logs: the reader recovers every intact chunk, and says what it lost.

The expected message counts come from two sources independent of the reader under test:

- an oracle written from the MCAP spec (https://mcap.dev/spec): it walks the intact original's
  records (opcode u8, length u64 LE, body), finds its chunks (opcode 0x06) and counts the
  message records (opcode 0x05) in each; a damaged copy yields at least the messages of the
  chunks whose bytes are unchanged, and at most all of them;
- the ``mcap`` library's own readers (seeking and streaming, without CRC checks): the reader
  reads at least as many messages as the better of them before it stops or fails.

The cases: truncations, bit flips in data, lengths, opcodes, CRCs and indexes, zeroed tails,
a power-loss tail (a cut followed by zeros), and concatenated files, on uncompressed, zstd and
lz4 chunks.
"""

import json
import os
from pathlib import Path
import random
import struct
import subprocess
import sys
import zlib

import lz4.frame
from mcap.reader import NonSeekingReader, SeekingReader
import pytest
import zstandard

from clot_ros.log.reader import LogReader
from clot_ros.log.writer import LogWriter, info_record, write_parameters

ROOT = Path(__file__).resolve().parents[2]
MAGIC = b'\x89MCAP0\r\n'
STEPS = 1200
IMAGE_EVERY = 10
FIRST_IMAGE = 400  # the camera topic is first defined in a chunk in the middle of the file
TOPICS = {'/clock': 'rosgraph_msgs/msg/Clock', '/clot/volume_mm3': 'std_msgs/msg/Float64',
          '/robot/pose': 'geometry_msgs/msg/PoseStamped'}
CAMERA = '/camera/image_raw'


def write_log(path: Path, compression: str = 'none', steps: int = STEPS, seed: int = 1) -> Path:
    """Write a rig-like log without DDS: small chunks, a topic that starts late."""
    rng = random.Random(seed)
    with open(path, 'wb') as f:
        writer = LogWriter(f, flush_interval_ns=200_000_000, chunk_size=16 * 1024,
                           compression=compression)
        writer.add_metadata('clot_ros', info_record())
        write_parameters(writer, {'/magnet_driver': {'frequency_hz': 35.0}})
        for topic, type_name in TOPICS.items():
            writer.add_channel(topic, type_name)
        for step in range(steps):
            t = step * 10_000_000
            writer.write('/clock', t, b'\x00\x01\x00\x00' + struct.pack('<Q', t))
            writer.write('/clot/volume_mm3', t, b'\x00\x01\x00\x00' + struct.pack('<d', step))
            writer.write('/robot/pose', t, rng.randbytes(60))
            if step == FIRST_IMAGE:
                writer.add_channel(CAMERA, 'sensor_msgs/msg/Image')
            if step >= FIRST_IMAGE and step % IMAGE_EVERY == 0:
                writer.write(CAMERA, t, rng.randbytes(2000))
        writer.close()
    return path


# -- the oracle (MCAP spec) ---------------------------------------------------------------------
def spec_chunks(data: bytes) -> list[tuple[int, int, int]]:
    """Return (start, end, messages) of every chunk record of an intact MCAP, from the spec."""
    assert data[:8] == MAGIC
    chunks = []
    pos = 8
    while True:
        opcode, length = struct.unpack_from('<BQ', data, pos)
        end = pos + 9 + length
        if opcode == 0x02:  # footer: the data and summary sections are done
            break
        if opcode == 0x06:
            body = pos + 9
            _start, _end, usize, crc, clen = struct.unpack_from('<QQQII', data, body)
            compression = data[body + 32:body + 32 + clen].decode()
            (rlen,) = struct.unpack_from('<Q', data, body + 32 + clen)
            records = data[body + 40 + clen:body + 40 + clen + rlen]
            if compression == 'zstd':
                records = zstandard.ZstdDecompressor().decompress(records, usize)
            elif compression == 'lz4':
                records = lz4.frame.decompress(records)
            assert compression in ('', 'zstd', 'lz4') and zlib.crc32(records) == crc
            count, i = 0, 0
            while i < len(records):
                inner, inner_length = struct.unpack_from('<BQ', records, i)
                count += inner == 0x05
                i += 9 + inner_length
            chunks.append((pos, end, count))
        pos = end
    return chunks


_CHUNKS: dict[bytes, list[tuple[int, int, int]]] = {}


def recoverable(original: bytes, damaged: bytes) -> int:
    """Count the messages in the chunks whose bytes ``damaged`` still holds unchanged."""
    if original not in _CHUNKS:
        _CHUNKS[original] = spec_chunks(original)
    return sum(count for start, end, count in _CHUNKS[original]
               if damaged[start:end] == original[start:end])


def mcap_reads(path: Path) -> int:
    """Count the messages the ``mcap`` library reads from ``path`` before it stops or fails."""
    best = 0
    for reader in (SeekingReader, NonSeekingReader):
        count = 0
        try:
            with open(path, 'rb') as f:
                for _ in reader(f).iter_messages():
                    count += 1
        except Exception:  # noqa: BLE001 - any error of the library ends its read
            pass
        best = max(best, count)
    return best


# -- fixtures -----------------------------------------------------------------------------------
@pytest.fixture(scope='module')
def original(tmp_path_factory) -> Path:
    return write_log(tmp_path_factory.mktemp('damage') / 'intact.mcap')


@pytest.fixture(scope='module')
def data(original) -> bytes:
    return original.read_bytes()


@pytest.fixture(scope='module')
def chunks(data) -> list[tuple[int, int, int]]:
    found = spec_chunks(data)
    assert len(found) >= 30  # enough chunks for damage in the middle to matter
    return found


def flip(data: bytes, offset: int, mask: int = 0x01) -> bytes:
    return data[:offset] + bytes([data[offset] ^ mask]) + data[offset + 1:]


def summary_start(data: bytes) -> int:
    return struct.unpack_from('<Q', data, len(data) - 8 - 20)[0]


def read(path: Path, content: bytes) -> tuple[LogReader, dict]:
    path.write_bytes(content)
    log = LogReader(path)
    return log, log.scan()


def check(tmp_path: Path, original: bytes, damaged: bytes, name: str) -> tuple[LogReader, dict]:
    """Read ``damaged``: at least what the oracle and the mcap library read, and not complete."""
    log, summary = read(tmp_path / f'{name}.mcap', damaged)
    intact = recoverable(original, damaged)
    library = mcap_reads(tmp_path / f'{name}.mcap')
    total = sum(c for _, _, c in _CHUNKS[original])
    assert max(intact, library) <= summary['messages'] <= total, \
        (name, intact, library, log.problems)
    # messages() yields those of known channels: all of them unless the only channel record
    # of one was in damaged data of a file without a summary (then a problem says so)
    known = sum(t['count'] for t in summary['topics'])
    assert sum(1 for _ in log.messages()) == known, name
    assert known == summary['messages'] or \
        any('definitions were lost' in p for p in log.problems), name
    assert summary['complete'] is False and log.problems, name
    assert summary['damaged'], name
    return log, summary


def damage_cases(data: bytes, chunks: list[tuple[int, int, int]]) -> dict[str, bytes]:
    """Name -> damaged copy: truncations, flips in data, lengths, opcodes, CRCs, zeroed tails."""
    rng = random.Random(11)
    cases: dict[str, bytes] = {}
    size = len(data)
    middle = [chunks[i] for i in (1, len(chunks) // 3, len(chunks) // 2, -2)]
    for i in range(40):  # truncation at many points, and at the chunk edges
        cut = 9 + (size - 10) * i // 40 + rng.randrange(100)
        cases[f'truncated at {cut}'] = data[:cut]
    for start, end, _ in middle:
        for cut in (start, start + 1, start + 9, end - 1, end, end + 20):
            cases[f'truncated at {cut}'] = data[:cut]
    for cut in (size - 1, size - 8, size - 37, summary_start(data) + 3):
        cases[f'truncated at {cut}'] = data[:cut]
    for start, end, _ in middle:
        for _ in range(4):  # message data (the chunk's records)
            at = rng.randrange(start + 60, end)
            cases[f'flipped data byte {at}'] = flip(data, at, 1 << rng.randrange(8))
        for byte in (1, 2, 3, 4, 8):  # the chunk record's length (u64 after the opcode)
            cases[f'flipped length byte {start + byte}'] = flip(data, start + byte,
                                                                1 << rng.randrange(8))
        for mask in (0xFF, 0x06, 0x03):  # opcode 0x06 -> 0xF9 (a private record), 0x00, 0x05
            cases[f'opcode at {start} ^ {mask:#x}'] = flip(data, start, mask)
        for byte in (33, 36):  # the uncompressed CRC (u32 at body offset 24)
            cases[f'flipped CRC byte {start + byte}'] = flip(data, start + byte)
        cases[f'flipped records length at {start + 41}'] = flip(data, start + 41, 0x10)
        cases[f'flipped start time at {start + 9}'] = flip(data, start + 9)
        index_at = end + 10  # the message index records after the chunk
        cases[f'flipped message index byte {index_at}'] = flip(data, index_at)
        cases[f'flipped message index entry {end + 20}'] = flip(data, end + 20)
    for i in range(8):  # zeroed tails (a file system that kept the size, not the data)
        at = 9 + (size - 10) * (2 * i + 1) // 16
        cases[f'zeroed from {at}'] = data[:at] + bytes(size - at)
    cases['zeroed footer'] = data[:size - 37] + bytes(37)
    cases['flipped summary byte'] = flip(data, summary_start(data) + 50)
    cases['flipped footer magic'] = flip(data, size - 3)
    cases['flipped footer summary start'] = flip(data, size - 8 - 20, 0x40)
    # two kinds at once: no summary, and a damaged chunk before the cut (resynchronisation)
    for start, end, _ in middle[:3]:
        cut = (end + size) // 2
        cases[f'chunk at {start} damaged, cut at {cut}'] = flip(data, start + 200, 0x80)[:cut]
        cases[f'length at {start} damaged, cut at {cut}'] = flip(data, start + 3, 0x20)[:cut]
    return cases


# -- tests --------------------------------------------------------------------------------------
def test_intact_log_is_complete(original, data, chunks):
    log = LogReader(original)
    summary = log.scan()
    assert summary['complete'] is True and log.problems == [] and summary['damaged'] == []
    assert summary['messages'] == sum(c for _, _, c in chunks) == summary['messages_expected']
    assert {t['topic'] for t in summary['topics']} == set(TOPICS) | {CAMERA}
    assert summary['parameters'] == {'/magnet_driver': {'frequency_hz': 35.0}}


@pytest.fixture(scope='module', params=['none', 'zstd', 'lz4'])
def any_compression(request, tmp_path_factory) -> tuple[bytes, list[tuple[int, int, int]]]:
    path = write_log(tmp_path_factory.mktemp('damage') / f'{request.param}.mcap',
                     compression=request.param)
    data = path.read_bytes()
    return data, spec_chunks(data)


def test_every_damage_reads_what_the_oracle_recovers(tmp_path, any_compression):
    data, chunks = any_compression
    assert LogReader(write_to(tmp_path / 'intact.mcap', data)).scan()['complete'] is True
    cases = damage_cases(data, chunks)
    assert len(cases) >= 120
    total = sum(c for _, _, c in chunks)
    for name, damaged in cases.items():
        if damaged == data[:len(damaged)] and len(damaged) == len(data):
            continue  # a flip that changed nothing (cannot happen with these masks)
        log, summary = check(tmp_path, data, damaged, name.replace(' ', '_'))
        with_summary = len(damaged) == len(data) and damaged[summary_start(data):] == \
            data[summary_start(data):]
        if with_summary:  # the summary tells every loss exactly
            lost = [r['messages_lost'] for r in summary['damaged']]
            assert None not in lost and summary['messages'] + sum(lost) == total, name
            assert {t['topic'] for t in summary['topics']} == set(TOPICS) | {CAMERA}, name


def write_to(path: Path, data: bytes) -> Path:
    path.write_bytes(data)
    return path


def test_power_loss_tail_reads_what_the_mcap_library_reads(tmp_path):
    # The first 2 MB of a log followed by 64 KiB of zeros (a file system that kept the size
    # after a power loss, not the data): every chunk before the cut is read.
    for compression in ('zstd', 'lz4', 'none'):
        data = write_log(tmp_path / f'big_{compression}.mcap', compression,
                         steps=9000).read_bytes()
        assert len(data) > 2_200_000
        chunks = spec_chunks(data)
        damaged = data[:2_000_000] + bytes(64 * 1024)
        log, summary = check(tmp_path, data, damaged, f'power_loss_{compression}')
        before_cut = sum(c for _, e, c in chunks if e <= 2_000_000)
        assert summary['messages'] >= before_cut > 4000, compression
        assert summary['damaged'][-1]['end_byte'] == len(damaged)
    for i in range(6):  # and at other cuts, on the small logs
        for compression in ('zstd', 'lz4', 'none'):
            data = write_log(tmp_path / f'{compression}.mcap', compression).read_bytes()
            cut = len(data) * (2 * i + 1) // 12
            check(tmp_path, data, data[:cut] + bytes(64 * 1024), f'zeros_{compression}_{i}')


def test_concatenated_logs_are_read_whole(tmp_path):
    a = write_log(tmp_path / 'a.mcap', 'zstd').read_bytes()
    b = write_log(tmp_path / 'b.mcap', 'lz4', steps=700, seed=2).read_bytes()
    total_a = sum(c for _, _, c in spec_chunks(a))
    total_b = sum(c for _, _, c in spec_chunks(b))
    log, summary = read(tmp_path / 'ab.mcap', a + b)
    assert summary['messages'] == total_a + total_b
    assert summary['complete'] is False
    assert any(f'another MCAP file starts at byte {len(a)}' in p for p in log.problems)
    assert sum(t['count'] for t in summary['topics']) == total_a + total_b
    # the second one cut short: what of it is there is read, and its loss is reported
    log, summary = read(tmp_path / 'ab_cut.mcap', a + b[:len(b) // 2])
    assert total_a < summary['messages'] < total_a + total_b
    assert summary['damaged'][-1]['reason'] == 'truncated'
    # never "0 messages lost" for a file that silently drops the second part
    assert sum(1 for _ in log.messages()) == summary['messages']


def test_a_log_closed_without_summary_is_not_complete(tmp_path, data):
    # A full disk: the recorder ends the file with a footer that points to no summary.
    footer = struct.pack('<BQQQI', 0x02, 20, 0, 0, 0) + MAGIC
    log, summary = read(tmp_path / 'no_summary.mcap', data[:summary_start(data)] + footer)
    assert summary['messages'] == summary['messages_expected'] or \
        summary['messages_expected'] is None
    assert summary['complete'] is False
    assert any('without a summary' in p for p in log.problems)


def test_a_chunk_with_the_only_channel_record_keeps_its_topic(tmp_path, original, data, chunks):
    # The chunk where /camera/image_raw is first defined; the channel still comes from the
    # summary, and the later chunks' camera messages are all read.
    log = LogReader(original)
    intact = log.scan()
    first = next(m for m in log.messages(topics={CAMERA}))
    start, end, count = next(c for c in chunks if c[0] <= first_offset(data, chunks, first)
                             < c[1])
    damaged = flip(data, start + 41, 0x10)  # its records' length: the chunk does not read
    log, summary = check(tmp_path, data, damaged, 'camera_chunk')
    counts = {t['topic']: t['count'] for t in summary['topics']}
    assert set(counts) == {t['topic'] for t in intact['topics']}
    assert 0 < counts[CAMERA] < (STEPS - FIRST_IMAGE) // IMAGE_EVERY
    [region] = summary['damaged']
    assert region['start_byte'] == start and region['end_byte'] == end
    assert region['messages_lost'] == count
    assert CAMERA in region['topics'] and region['start_s'] <= FIRST_IMAGE / 100 <= \
        region['end_s']


def first_offset(data: bytes, chunks: list[tuple[int, int, int]], message) -> int:
    """Return an offset inside the chunk holding ``message`` (found by its payload)."""
    at = data.index(message.data)
    assert any(s <= at < e for s, e, _ in chunks)
    return at


def test_the_issues_cases(tmp_path, data, chunks):
    start, end, count = chunks[len(chunks) // 4]
    total = sum(c for _, _, c in chunks)
    # one flipped bit in a chunk's length or opcode: the (CRC-checked) index says where it
    # ends, its CRC holds, so nothing is lost; the damage is still reported
    for name, damaged in (('length', flip(data, start + 2, 0x04)),
                          ('opcode', flip(data, start, 0xFF))):
        log, summary = check(tmp_path, data, damaged, name)
        assert summary['messages'] == total, name
        [region] = summary['damaged']
        assert (region['start_byte'], region['end_byte'], region['messages_lost']) == \
            (start, end, 0) and 'read where its index says' in region['reason'], name
    # its records' length damaged: only that chunk is lost, and the statistics' count is named
    log, summary = check(tmp_path, data, flip(data, start + 41, 0x10), 'records_length')
    assert summary['messages'] == total - count
    assert summary['damaged'][0]['messages_lost'] == count
    assert any('statistics' in p for p in log.problems)
    assert summary['messages_expected'] == total
    # a truncated file (no summary) with a damaged chunk: the reader resynchronises after it
    cut = chunks[-3][1] + 5
    damaged = flip(data, start + 41, 0x10)[:cut]
    log, summary = check(tmp_path, data, damaged, 'resync')
    assert summary['messages'] == sum(c for s, e, c in chunks if e <= cut) - count
    assert [r['start_byte'] for r in summary['damaged']] == [start, chunks[-3][1]]
    assert summary['damaged'][-1]['reason'] == 'truncated'


def test_compressed_chunks(tmp_path, data):
    zdata = write_log(tmp_path / 'zstd.mcap', compression='zstd').read_bytes()
    zchunks = spec_chunks(zdata)
    assert LogReader(tmp_path / 'zstd.mcap').scan()['complete'] is True
    for start, end, _ in zchunks[2:-2:7]:
        check(tmp_path, zdata, flip(zdata, (start + end) // 2), f'zstd_{start}')
        check(tmp_path, zdata, zdata[:(start + end) // 2], f'zstd_cut_{start}')


def test_info_lists_the_damaged_regions(tmp_path, data, chunks):
    start, end, count = chunks[len(chunks) // 2]
    path = tmp_path / 'damaged.mcap'
    path.write_bytes(flip(data, start + 41, 0x10))
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get('PYTHONPATH', ''))
    result = subprocess.run([sys.executable, '-m', 'clot_ros', 'info', path, '--json'],
                            capture_output=True, text=True, env=env, timeout=60, check=False)
    assert result.returncode == 0, result.stderr
    info = json.loads(result.stdout)
    assert {'topics', 'start_s', 'end_s', 'duration_s', 'complete', 'parameters'} < set(info)
    assert info['complete'] is False and 'warning' in result.stderr
    [region] = info['damaged']
    assert region['start_byte'] == start and region['end_byte'] == end
    assert region['messages_lost'] == count and region['topics']
    assert region['start_s'] is not None and region['end_s'] is not None
    result = subprocess.run([sys.executable, '-m', 'clot_ros', 'info', path],
                            capture_output=True, text=True, env=env, timeout=60, check=False)
    assert result.returncode == 0, result.stderr
    assert f'bytes {start}-{end}' in result.stdout and f'{count} messages lost' in result.stdout
