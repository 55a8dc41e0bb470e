"""Tolerant reader of run logs: reads what it can from complete, truncated or damaged MCAPs.

It streams the file record by record (it never needs the summary), checks every chunk's CRC,
skips a chunk that fails (and counts it), and stops quietly at a truncated tail. ``complete``
is true only for a file that ends with its footer and had no damaged records.

    log = LogReader('runs/x.mcap')
    for msg in log.messages(topics={'/clot/volume_mm3'}):
        ...
    log.summary()  # topics, counts, times, parameters, complete, problems
"""

from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
import heapq
import itertools
import json
import os
from pathlib import Path
import struct
from typing import Any

from mcap.exceptions import McapError
from mcap.records import Channel, Chunk, DataEnd, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk

from clot_ros.log import qos_yaml
from clot_ros.log.writer import INFO_RECORD, PARAMETERS_RECORD

MAGIC = b'\x89MCAP0\r\n'
ROS2_SCHEMA_ENCODINGS = ('ros2msg', 'ros2idl')
_READ_ERRORS = (McapError, ValueError, struct.error, EOFError, MemoryError, OSError,
                UnicodeDecodeError, IndexError, KeyError, OverflowError)


class LogError(Exception):
    """A log that cannot be read at all; the message is one line naming the file."""


@dataclass
class LogChannel:
    id: int
    topic: str
    type: str
    schema_encoding: str
    message_encoding: str
    metadata: dict[str, str] = field(default_factory=dict)

    @property
    def is_ros2(self) -> bool:
        return self.message_encoding == 'cdr' and self.schema_encoding in ROS2_SCHEMA_ENCODINGS

    def qos_profiles(self) -> list[dict[str, Any]]:
        """Return the recorded ``offered_qos_profiles`` (empty if absent or unreadable)."""
        try:
            return qos_yaml.parse_profiles(self.metadata.get('offered_qos_profiles', ''))
        except (ValueError, TypeError, AttributeError, ImportError):
            return []
        except Exception:  # noqa: BLE001 - yaml errors: treat as absent
            return []


@dataclass
class LogMessage:
    channel: LogChannel
    log_time_ns: int
    publish_time_ns: int
    sequence: int
    data: bytes


def check_file(path: str | os.PathLike) -> Path:
    """Raise LogError (one line) unless ``path`` is an existing file that starts as an MCAP."""
    path = Path(path)
    if not path.exists():
        raise LogError(f'{path}: no such file')
    if path.is_dir():
        raise LogError(f'{path}: is a directory, not an MCAP file')
    try:
        with open(path, 'rb') as f:
            head = f.read(len(MAGIC))
    except OSError as exc:
        raise LogError(f'{path}: cannot read ({exc.strerror})') from None
    if not head:
        raise LogError(f'{path}: empty file, not an MCAP log')
    if head != MAGIC[:len(head)] or len(head) < len(MAGIC):
        raise LogError(f'{path}: not an MCAP file (bad magic bytes)')
    return path


class LogReader:
    """Read one log; see the module docstring. Raises LogError only if nothing is readable."""

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = check_file(path)
        self.profile: str | None = None
        self.library: str | None = None
        self.channels: dict[int, LogChannel] = {}
        self.metadata: list[tuple[str, dict[str, str]]] = []
        self.complete = False
        self.problems: list[str] = []
        self._schemas: dict[int, Schema] = {}
        self._scanned: dict[str, Any] | None = None

    # -- streaming -------------------------------------------------------------------------
    def _channel(self, record: Channel) -> None:
        if record.id in self.channels:
            return
        schema = self._schemas.get(record.schema_id)
        self.channels[record.id] = LogChannel(
            id=record.id, topic=record.topic,
            type=schema.name if schema else '',
            schema_encoding=schema.encoding if schema else '',
            message_encoding=record.message_encoding, metadata=dict(record.metadata))

    def _inner(self, record: Any) -> Iterator[Message]:
        if isinstance(record, Schema):
            self._schemas.setdefault(record.id, record)
        elif isinstance(record, Channel):
            self._channel(record)
        elif isinstance(record, Message):
            yield record

    def _records(self) -> Iterator[Message]:
        """All messages in file order; fills channels/metadata/complete/problems as it goes."""
        self.channels.clear()
        self._schemas.clear()
        self.metadata.clear()
        self.problems.clear()
        self.complete = False
        damaged = False
        in_summary = False
        with open(self.path, 'rb') as f:
            size = os.fstat(f.fileno()).st_size
            reader = StreamReader(f, emit_chunks=True, record_size_limit=max(size, 1))
            records = reader.records
            while True:
                try:
                    record = next(records)
                except StopIteration:
                    break
                except _READ_ERRORS as exc:
                    where = f.tell()
                    reason = 'truncated' if where >= size or isinstance(exc, EOFError) \
                        or 'EndOfFile' in type(exc).__name__ else 'damaged'
                    self.problems.append(
                        f'{reason} after byte {where} of {size} ({type(exc).__name__})')
                    return
                if isinstance(record, Header):
                    self.profile, self.library = record.profile, record.library
                elif isinstance(record, Chunk):
                    try:
                        inner = breakup_chunk(record, validate_crc=True)
                    except _READ_ERRORS as exc:
                        damaged = True
                        self.problems.append(f'skipped a damaged chunk ({type(exc).__name__})')
                        continue
                    for item in inner:
                        yield from self._inner(item)
                elif isinstance(record, Metadata):
                    self.metadata.append((record.name, dict(record.metadata)))
                elif isinstance(record, DataEnd):
                    in_summary = True
                elif isinstance(record, Footer):
                    self.complete = not damaged
                    return
                elif not in_summary:
                    yield from self._inner(record)
                elif isinstance(record, (Schema, Channel)):
                    self._inner(record)

    def messages(self, topics: Iterable[str] | None = None,
                 reorder_window_ns: int | None = None) -> Iterator[LogMessage]:
        """Yield messages (of ``topics``, or all), in file order or sorted by log time.

        With ``reorder_window_ns`` they come in log-time order, exact for any message that was
        written less than that much log time after a later one (the recorder's log times of
        messages without a header can run a little behind the file order).
        """
        wanted = None if topics is None else set(topics)
        stream = (LogMessage(self.channels[m.channel_id], m.log_time, m.publish_time,
                             m.sequence, m.data)
                  for m in self._records()
                  if m.channel_id in self.channels
                  and (wanted is None or self.channels[m.channel_id].topic in wanted))
        if reorder_window_ns is None:
            yield from stream
            return
        heap: list[tuple[int, int, LogMessage]] = []
        counter = itertools.count()
        newest = None
        for msg in stream:
            heapq.heappush(heap, (msg.log_time_ns, next(counter), msg))
            newest = msg.log_time_ns if newest is None else max(newest, msg.log_time_ns)
            while heap and heap[0][0] <= newest - reorder_window_ns:
                yield heapq.heappop(heap)[2]
        while heap:
            yield heapq.heappop(heap)[2]

    # -- summaries -------------------------------------------------------------------------
    def parameters(self) -> dict[str, dict[str, Any]]:
        """Return the run's parameters per node (the last ``parameters`` record that reads)."""
        for name, data in reversed(self.metadata):
            if name != PARAMETERS_RECORD:
                continue
            try:
                return {node: json.loads(text) for node, text in sorted(data.items())}
            except ValueError:
                continue
        return {}

    def info(self) -> dict[str, str]:
        for name, data in reversed(self.metadata):
            if name == INFO_RECORD:
                return data
        return {}

    def scan(self, keep_topics: Iterable[str] = ()) -> dict[str, Any]:
        """One pass over the file: counts per topic, times, and the messages of keep_topics."""
        keep = set(keep_topics)
        counts: dict[int, int] = {}
        kept: dict[str, list[LogMessage]] = {t: [] for t in keep}
        start = end = None
        for m in self._records():
            counts[m.channel_id] = counts.get(m.channel_id, 0) + 1
            start = m.log_time if start is None else min(start, m.log_time)
            end = m.log_time if end is None else max(end, m.log_time)
            channel = self.channels.get(m.channel_id)
            if channel is not None and channel.topic in keep:
                kept[channel.topic].append(LogMessage(channel, m.log_time, m.publish_time,
                                                      m.sequence, m.data))
        if self.profile is None and not self.channels:
            raise LogError(f'{self.path}: no readable MCAP records '
                           f'({"; ".join(self.problems) or "empty"})')
        topics = []
        for channel in sorted(self.channels.values(), key=lambda c: c.id):
            topics.append({'topic': channel.topic, 'type': channel.type,
                           'count': counts.get(channel.id, 0)})
        self._scanned = {
            'topics': topics,
            'start_s': None if start is None else start / 1e9,
            'end_s': None if end is None else end / 1e9,
            'duration_s': 0.0 if start is None or end is None else (end - start) / 1e9,
            'complete': self.complete,
            'parameters': self.parameters(),
            'messages': sum(counts.values()),
            'kept': kept,
        }
        return self._scanned
