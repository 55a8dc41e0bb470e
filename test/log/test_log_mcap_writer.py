"""The recorder's MCAP writer writes the same bytes as ``mcap.writer.Writer`` (random calls)."""

import io
import random

from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer
import pytest

from clot_ros.log.mcap_writer import McapWriter


def _calls(seed: int) -> list[tuple]:
    rng = random.Random(seed)
    calls: list[tuple] = [('start', 'ros2', 'clot_ros test')]
    schemas = channels = 0
    t = 1_000
    for _ in range(rng.randint(50, 1500)):
        r = rng.random()
        if r < 0.03 or not channels:
            if not schemas or rng.random() < 0.5:
                calls.append(('register_schema', f'pkg/msg/T{schemas}', 'ros2msg',
                              rng.randbytes(rng.randint(0, 300))))
                schemas += 1
            calls.append(('register_channel', f'/topic_{channels}', 'cdr',
                          rng.randint(1, schemas), {'offered_qos_profiles': 'x' * channels,
                                                    'topic_type_hash': 'RIHS01_ab'}))
            channels += 1
        elif r < 0.05:
            calls.append(('add_metadata', rng.choice(['parameters', 'clot_ros']),
                          {'k': str(rng.random()), 'n': 'v'}))
        elif r < 0.07:
            calls.append(('flush',))
        else:
            t += rng.randint(-5_000_000, 20_000_000)  # out-of-order times included
            size = rng.choice([0, 12, 60, 200, rng.randint(1000, 40_000)])
            calls.append(('add_message', rng.randint(1, channels), max(t, 0),
                          rng.randbytes(size),
                          max(t + rng.randint(-10, 10), 0), rng.randint(0, 2**32 - 1)))
    calls.append(('finish',))
    return calls


def _replay(writer, calls) -> None:
    for name, *args in calls:
        getattr(writer, name)(*args)


@pytest.mark.parametrize('compression', ['none', 'zstd', 'lz4'])
@pytest.mark.parametrize('seed', range(4))
def test_same_bytes_as_the_mcap_library(seed, compression):
    calls = _calls(seed)
    chunk_size = [4 * 1024 * 1024, 64 * 1024, 2000][seed % 3]
    ours, theirs = io.BytesIO(), io.BytesIO()
    _replay(McapWriter(ours, chunk_size=chunk_size, compression=compression), calls)
    _replay(Writer(theirs, chunk_size=chunk_size,
                   compression=CompressionType[compression.upper()]), calls)
    assert ours.getvalue() == theirs.getvalue()
    summary = make_reader(io.BytesIO(ours.getvalue())).get_summary()
    assert summary.statistics.message_count == sum(c[0] == 'add_message' for c in calls)


def test_unknown_compression_is_refused():
    with pytest.raises(ValueError, match='compression'):
        McapWriter(io.BytesIO(), compression='bz2')
