"""Tolerant reader of run logs: recovers everything readable from complete or damaged MCAPs.

How a file is read (MCAP spec, https://mcap.dev/spec), one record and one chunk at a time:

- The footer gives the summary section. When its CRC checks, the summary's schemas and channels
  define every topic (also those first defined in a damaged chunk), its chunk indexes say where
  every chunk is and how long it is, and its statistics how many messages the file holds.
- The data section is walked record by record. A chunk is used only if its opcode, length and
  header agree with its chunk index (when there is one) and its CRC checks.
- After a damaged record the walk goes on at the next record the indexes name; without a summary
  (a truncated file) it scans forward for the next valid chunk (opcode 0x06, a consistent length,
  a matching CRC) instead of stopping.
- Each damaged region is reported (:attr:`LogReader.damaged`, ``scan()['damaged']``): its byte
  range, the topics and log-time span it covered and the messages lost, where the chunk and
  message indexes, the neighbouring chunks or the statistics tell.

``complete`` is true only when the footer, the summary and its CRC, every chunk's CRC and the
statistics' message counts all agree with what was read.

    log = LogReader('runs/x.mcap')
    for msg in log.messages(topics={'/clot/volume_mm3'}):
        ...
    log.scan()  # topics, counts, times, parameters, complete, damaged
"""

from bisect import bisect_right
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
import heapq
import io
import itertools
import json
import os
from pathlib import Path
import stat
import struct
from typing import Any, BinaryIO
import zlib

from mcap.data_stream import ReadDataStream
from mcap.exceptions import EndOfFile, McapError
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    ChunkIndex,
    Header,
    Message,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
)

from clot_ros.log import qos_yaml
from clot_ros.log.writer import INFO_RECORD, PARAMETERS_RECORD

MAGIC = b'\x89MCAP0\r\n'
ROS2_SCHEMA_ENCODINGS = ('ros2msg', 'ros2idl')
try:
    from zstandard import ZstdError
except ImportError:  # pragma: no cover - zstandard is a dependency; without it zstd is unreadable
    class ZstdError(Exception):  # type: ignore[no-redef]
        pass
# lz4.frame raises RuntimeError ('LZ4F_decompress failed ...') on damaged frames.
_DECOMPRESSION_ERRORS = (ZstdError, RuntimeError, ImportError)
_READ_ERRORS = (McapError, ValueError, struct.error, EOFError, MemoryError, OSError,
                UnicodeDecodeError, IndexError, KeyError, OverflowError, *_DECOMPRESSION_ERRORS)
_RECORD = struct.Struct('<BQ')  # opcode, body length
_CHUNK_HEAD = struct.Struct('<BQQQQII')  # + start, end, uncompressed size, CRC, compression len
_MESSAGE_HEAD = struct.Struct('<HIQQ')  # channel id, sequence, log time, publish time
_FOOTER = struct.Struct('<BQQQI')  # opcode, length, summary start, summary offset start, CRC
_FOOTER_SIZE = _FOOTER.size + len(MAGIC)
_MAX_COMPRESSION_NAME = 16
_SCAN_BLOCK = 1 << 20
_MAX_RECORD = 1 << 30  # a longer record is taken for a damaged length (not read into memory)
_MAX_SUMMARY_RECORD = 1 << 26
_MAX_PROBLEM_LINES = 8
_SUMMARY_OPCODES = (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.STATISTICS, Opcode.CHUNK_INDEX,
                    Opcode.ATTACHMENT_INDEX, Opcode.METADATA_INDEX, Opcode.SUMMARY_OFFSET)
_SKIPPED_OPCODES = (Opcode.ATTACHMENT, Opcode.ATTACHMENT_INDEX, Opcode.CHUNK_INDEX,
                    Opcode.STATISTICS, Opcode.METADATA_INDEX, Opcode.SUMMARY_OFFSET)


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


def wanted_name(topic: str, wanted: 'set[str] | dict[str, Any]') -> str | None:
    """Return the name among ``wanted`` that the recorded ``topic`` is, or None.

    A rig in a namespace is logged under its resolved names (``/rigA/clot/volume_mm3``); asked
    for ``/clot/volume_mm3``, readers find it there: the exact name first, else a wanted name
    that ``topic`` ends with after a namespace prefix.
    """
    if topic in wanted:
        return topic
    for name in wanted:
        if name.startswith('/') and topic.endswith(name) and len(topic) > len(name) \
                and topic.startswith('/'):
            return name
    return None


@dataclass
class LogMessage:
    channel: LogChannel
    log_time_ns: int
    publish_time_ns: int
    sequence: int
    data: bytes


def check_file(path: str | os.PathLike) -> Path:
    """Raise LogError (one line) unless ``path`` is a regular file that starts as an MCAP.

    A FIFO, a device or a socket is refused before it is opened (opening a FIFO without a
    writer waits forever); so is a path the system cannot look up (a symlink loop, a name too
    long), with the system's reason.
    """
    path = Path(path)
    try:
        mode = path.stat().st_mode
    except FileNotFoundError:
        raise LogError(f'{path}: no such file') from None
    except OSError as exc:
        raise LogError(f'{_shown(path)}: cannot read ({exc.strerror or exc})') from None
    if stat.S_ISDIR(mode):
        raise LogError(f'{path}: is a directory, not an MCAP file')
    if not stat.S_ISREG(mode):
        raise LogError(f'{path}: not a regular file (a FIFO, a device or a socket), '
                       'not an MCAP file')
    try:
        with open(path, 'rb') as f:
            head = f.read(len(MAGIC))
    except OSError as exc:
        raise LogError(f'{path}: cannot read ({exc.strerror or exc})') from None
    if not head:
        raise LogError(f'{path}: empty file, not an MCAP log')
    if head != MAGIC[:len(head)] or len(head) < len(MAGIC):
        raise LogError(f'{path}: not an MCAP file (bad magic bytes)')
    return path


def _shown(path: Path, limit: int = 200) -> str:
    """``path`` as an error line shows it: its start and length when it is very long."""
    text = str(path)
    return text if len(text) <= limit else f'{text[:limit]}... ({len(text)} characters)'


@dataclass
class DamagedRegion:
    """A byte range of the file that could not be read, and what it held where that is known."""

    start_byte: int
    end_byte: int
    reason: str
    topics: list[str] = field(default_factory=list)
    start_s: float | None = None
    end_s: float | None = None
    messages_lost: int | None = None

    def as_dict(self) -> dict[str, Any]:
        """Return the JSON form (``clot-ros info --json``'s ``damaged`` entries)."""
        return {'start_byte': self.start_byte, 'end_byte': self.end_byte,
                'topics': list(self.topics), 'start_s': self.start_s, 'end_s': self.end_s,
                'messages_lost': self.messages_lost, 'reason': self.reason}

    def describe(self) -> str:
        """Return one line: reason, byte range, messages lost, topics and time span."""
        lost = 'messages lost: unknown' if self.messages_lost is None \
            else f'{self.messages_lost} messages lost'
        text = f'{self.reason} at bytes {self.start_byte}-{self.end_byte}: {lost}'
        if self.topics:
            text += f' on {", ".join(self.topics)}'
        if self.start_s is not None or self.end_s is not None:
            start = '?' if self.start_s is None else f'{self.start_s:.3f}'
            end = '?' if self.end_s is None else f'{self.end_s:.3f}'
            text += f' ({start} s to {end} s)'
        return text


class _Damage(Exception):
    """A record that does not read; ``end`` is where it ends when its framing is trustworthy."""

    def __init__(self, reason: str, end: int | None = None, past_eof: bool = False) -> None:
        super().__init__(reason)
        self.reason = reason
        self.end = end
        self.past_eof = past_eof


class _StrictStream(ReadDataStream):
    """A ReadDataStream that fails on a short read (mcap's returns what there is)."""

    def read(self, length: int) -> bytes:
        data = super().read(length)
        if len(data) != length:
            raise EndOfFile()
        return data


def _parse(reader: Any, body: bytes) -> Any:
    """Parse one record body with an ``mcap.records`` class's ``read``; raise on any error."""
    stream = _StrictStream(io.BytesIO(body))
    return reader(stream)


@dataclass
class _ChunkHead:
    length: int  # record body length
    start_time: int
    end_time: int
    uncompressed_size: int
    crc: int
    compression: str
    data_offset: int  # of the records, from the record's opcode byte

    @property
    def record_length(self) -> int:
        return 9 + self.length


def _chunk_head(buf: bytes, i: int = 0) -> _ChunkHead | None:
    """Read a chunk record's header at ``buf[i:]``; None unless its lengths are consistent."""
    if len(buf) - i < _CHUNK_HEAD.size:
        return None
    op, length, start, end, usize, crc, clen = _CHUNK_HEAD.unpack_from(buf, i)
    if op != Opcode.CHUNK or clen > _MAX_COMPRESSION_NAME:
        return None
    at = i + _CHUNK_HEAD.size
    if len(buf) - at < clen + 8:
        return None
    try:
        compression = bytes(buf[at:at + clen]).decode()
    except UnicodeDecodeError:
        return None
    (records_length,) = struct.unpack_from('<Q', buf, at + clen)
    data_offset = _CHUNK_HEAD.size + clen + 8
    if data_offset + records_length != 9 + length or compression not in ('', 'lz4', 'zstd'):
        return None
    return _ChunkHead(length, start, end, usize, crc, compression, data_offset)


def _decompress(head: _ChunkHead, data: bytes) -> bytes:
    """Return a chunk's records, uncompressed; raise a _DECOMPRESSION_ERRORS on damage."""
    if head.compression == 'zstd':
        import zstandard
        return zstandard.ZstdDecompressor().decompress(data,
                                                      max_output_size=head.uncompressed_size)
    if head.compression == 'lz4':
        import lz4.frame
        return lz4.frame.decompress(data)
    return data


@dataclass
class _Salvage:
    """A chunk read although its CRC (or its records' framing) failed."""

    reason: str
    whole: bool  # every record's framing held up to the chunk's end


def _chunk_records(head: _ChunkHead, data: bytes, salvage: bool = False,
                   hints: Iterable[int] = ()
                   ) -> tuple[list[Any], dict[int, list[tuple[int, int]]], _Salvage | None]:
    """Decompress and CRC-check a chunk's records.

    Return its messages, schemas and channels, per channel the (log time, offset) pairs its
    message index records should list, and None. With ``salvage``, a chunk whose CRC fails (or
    whose records stop framing) is not given up: the records are walked one by one (opcode,
    length) for as long as their framing holds, as the ``mcap`` library reads them, and the
    third item says so. Where a record stops framing, ``hints`` (the message offsets its message
    index records list) say where the next message starts: the broken record ends there.
    """
    records = _decompress(head, data)
    if len(records) != head.uncompressed_size:
        raise _Damage('chunk size mismatch')
    note: _Salvage | None = None
    if head.crc and zlib.crc32(records) != head.crc:
        if not salvage:
            raise _Damage('chunk CRC mismatch')
        note = _Salvage('chunk CRC mismatch', True)
    out: list[Any] = []
    index: dict[int, list[tuple[int, int]]] = {}
    i, n = 0, len(records)
    while i < n:
        op, length = _RECORD.unpack_from(records, i) if n - i >= 9 else (0, 0)
        start, end = i + 9, i + 9 + length
        # Records of other opcodes are skipped by their length (as the mcap library does).
        framed = n - i >= 9 and end <= n and (op != Opcode.MESSAGE
                                              or length >= _MESSAGE_HEAD.size)
        record: Any = None
        if framed and op in (Opcode.SCHEMA, Opcode.CHANNEL):
            try:
                record = _parse(Schema.read if op == Opcode.SCHEMA else Channel.read,
                                records[start:end])
            except _READ_ERRORS:
                framed = False
        if not framed:
            if not salvage:
                raise _Damage('chunk records unreadable')
            note = _Salvage(note.reason if note else 'chunk records unreadable', False)
            marks = sorted(o for o in hints if o > i)
            if not marks or marks[0] >= n:
                break
            if i in hints and n - i >= 9 and op == Opcode.MESSAGE and \
                    marks[0] - i - 9 >= _MESSAGE_HEAD.size:  # a message with a damaged length
                start, end = i + 9, marks[0]
            else:
                i = marks[0]
                continue
        if op == Opcode.MESSAGE:
            channel_id, sequence, log_time, publish_time = _MESSAGE_HEAD.unpack_from(records,
                                                                                     start)
            out.append(Message(channel_id=channel_id, sequence=sequence, log_time=log_time,
                               publish_time=publish_time,
                               data=records[start + _MESSAGE_HEAD.size:end]))
            index.setdefault(channel_id, []).append((log_time, i))
        elif record is not None:
            out.append(record)
        i = end
    return out, index, note


@dataclass
class _Summary:
    """What the footer and the summary section say (all empty when they do not read)."""

    footer_at: int | None = None  # offset of the footer record
    summary_start: int = 0
    trusted: bool = False  # the summary reads and its CRC checks
    schemas: list[Schema] = field(default_factory=list)
    channels: list[Channel] = field(default_factory=list)
    statistics: Statistics | None = None
    chunks: dict[int, ChunkIndex] = field(default_factory=dict)
    metadata: list[MetadataIndex] = field(default_factory=list)

    def add(self, record: Any) -> None:
        if isinstance(record, Schema):
            self.schemas.append(record)
        elif isinstance(record, Channel):
            self.channels.append(record)
        elif isinstance(record, Statistics):
            self.statistics = record
        elif isinstance(record, ChunkIndex):
            self.chunks[record.chunk_start_offset] = record
        elif isinstance(record, MetadataIndex):
            self.metadata.append(record)


_SUMMARY_READERS: dict[int, Any] = {
    Opcode.SCHEMA: Schema.read, Opcode.CHANNEL: Channel.read, Opcode.STATISTICS: Statistics.read,
    Opcode.CHUNK_INDEX: ChunkIndex.read, Opcode.METADATA_INDEX: MetadataIndex.read}


class _LazyHints:
    """The message offsets listed by the message index records that follow a chunk.

    Read only when asked (a chunk whose records stop framing); their CRC is not checked, so
    they are hints: a record still has to frame where they point.
    """

    def __init__(self, f: BinaryIO, pos: int, limit: int) -> None:
        self._f, self._pos, self._limit = f, pos, limit
        self._offsets: set[int] | None = None

    def _read(self) -> set[int]:
        if self._offsets is None:
            self._offsets = set()
            pos = self._pos
            while pos + 15 <= self._limit:
                self._f.seek(pos)
                head = self._f.read(15)
                if len(head) < 15:
                    break
                op, length, _channel, records_length = struct.unpack('<BQHI', head)
                if op != Opcode.MESSAGE_INDEX or records_length % 16 or \
                        6 + records_length > length or pos + 9 + length > self._limit:
                    break
                entries = self._f.read(records_length)
                self._offsets.update(o for _t, o in struct.iter_unpack('<QQ', entries))
                pos += 9 + length
        return self._offsets

    def __iter__(self) -> Iterator[int]:
        return iter(self._read())

    def __contains__(self, offset: object) -> bool:
        return offset in self._read()


def _next_file(f: BinaryIO, pos: int, size: int) -> int | None:
    """Return where a second MCAP's magic and header start at or after ``pos`` (None if not)."""
    overlap = len(MAGIC) + 1
    while pos < size - overlap:
        f.seek(pos)
        buf = f.read(_SCAN_BLOCK + overlap)
        at = buf.find(MAGIC + bytes([Opcode.HEADER]))
        if at >= 0:
            return pos + at
        pos += _SCAN_BLOCK
    return None


def _renumber(item: Any, segment: int) -> Any:
    """Give a concatenated file's schema and channel ids a range of their own."""
    base = segment << 16
    if isinstance(item, tuple) and len(item) == 4:  # a chunk
        for record in item[1]:
            _renumber(record, segment)
        return (item[0], item[1], None, item[3])
    if isinstance(item, tuple) and isinstance(item[0], int):  # a message index
        return (item[0] + base, item[1])
    if isinstance(item, Message):
        item.channel_id += base
    elif isinstance(item, Channel):
        item.id += base
        if item.schema_id:
            item.schema_id += base
    elif isinstance(item, Schema):
        item.id += base
    return item


def _message_index_entries(f: BinaryIO, offset: int, channel_id: int) -> int | None:
    """Return how many messages a message index record lists (None if it does not read)."""
    f.seek(offset)
    head = f.read(15)
    if len(head) < 15:
        return None
    op, length, channel, records_length = struct.unpack('<BQHI', head)
    if op != Opcode.MESSAGE_INDEX or channel != channel_id or records_length % 16 or \
            6 + records_length > length:
        return None
    return records_length // 16


@dataclass
class _GoodChunk:
    offset: int
    end: int
    start_time: int
    end_time: int
    channel_ids: frozenset[int]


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
        self.damaged: list[DamagedRegion] = []
        self.statistics: Statistics | None = None  # the file's own, when it reads
        self.messages_read = 0  # every message of the last pass, on any channel
        self._schemas: dict[int, Schema] = {}
        self._scanned: dict[str, Any] | None = None

    # -- definitions -----------------------------------------------------------------------
    def _channel(self, record: Channel) -> None:
        if record.id in self.channels:
            return
        schema = self._schemas.get(record.schema_id)
        self.channels[record.id] = LogChannel(
            id=record.id, topic=record.topic,
            type=schema.name if schema else '',
            schema_encoding=schema.encoding if schema else '',
            message_encoding=record.message_encoding, metadata=dict(record.metadata))

    def _define(self, record: Any) -> None:
        if isinstance(record, Schema):
            self._schemas.setdefault(record.id, record)
        elif isinstance(record, Channel):
            self._channel(record)

    # -- footer and summary ----------------------------------------------------------------
    def _read_summary(self, f: BinaryIO, size: int) -> _Summary:
        """Read the footer and, tolerantly, the summary it points to."""
        summary = _Summary()
        if size < len(MAGIC) + _FOOTER_SIZE:
            return summary
        f.seek(size - _FOOTER_SIZE)
        tail = f.read(_FOOTER_SIZE)
        op, length, start, offsets_start, crc = _FOOTER.unpack_from(tail)
        if tail[_FOOTER.size:] != MAGIC or op != Opcode.FOOTER or length != 20:
            return summary
        footer_at = size - _FOOTER_SIZE
        if start and not len(MAGIC) < start <= footer_at or \
                offsets_start and not start <= offsets_start <= footer_at:
            self.problems.append('the footer is damaged (its summary offsets are impossible)')
            return summary
        summary.footer_at, summary.summary_start = footer_at, start
        if not start:
            return summary
        computed = 0
        pos = start
        reason = ''
        f.seek(start)
        while pos < footer_at:
            head = f.read(9)
            if len(head) < 9:
                reason = 'unreadable record'
                break
            op, length = _RECORD.unpack(head)
            if op not in _SUMMARY_OPCODES or pos + 9 + length > footer_at or \
                    length > _MAX_SUMMARY_RECORD:
                reason = f'unexpected record (opcode 0x{op:02x}) at byte {pos}'
                break
            body = f.read(length)
            computed = zlib.crc32(body, zlib.crc32(head, computed))
            reader = _SUMMARY_READERS.get(op)
            if reader is not None:
                try:
                    summary.add(_parse(reader, body))
                except _READ_ERRORS:
                    reason = f'unreadable record (opcode 0x{op:02x}) at byte {pos}'
                    break
            pos += 9 + length
        if not reason and crc and zlib.crc32(tail[:25], computed) != crc:
            reason = 'summary CRC mismatch'
        if reason:
            # Nothing of a damaged summary is trusted: the data section alone says what is there.
            self.problems.append(f'the summary is damaged ({reason}); read without it')
            self.damaged.append(DamagedRegion(start, footer_at, f'damaged summary ({reason})',
                                              messages_lost=0))
            return _Summary(footer_at=footer_at)
        summary.trusted = True
        return summary

    # -- the data section ------------------------------------------------------------------
    def _read_record(self, f: BinaryIO, pos: int, limit: int, boundary: int, size: int,
                     expect: ChunkIndex | None) -> tuple[int, Any]:
        """Read the record at ``pos``: (its end, what it holds); raise _Damage if it is bad.

        ``boundary`` is the next offset where the indexes say a record starts (no record may
        cross it) and ``expect`` the chunk index of a chunk that starts at ``pos``.
        """
        f.seek(pos)
        head = f.read(_CHUNK_HEAD.size + _MAX_COMPRESSION_NAME + 8)
        if len(head) < 9:
            raise _Damage('truncated record', past_eof=True)
        op, length = _RECORD.unpack_from(head)
        end = pos + 9 + length
        index_read = ''  # the record's opcode or length was damaged, its index's taken
        if expect is not None:
            expected_end = pos + expect.chunk_length
            known = expected_end if expected_end <= limit else None
            reason = ''
            if op != Opcode.CHUNK:
                reason = f'damaged chunk opcode (0x{op:02x})'
            elif end != expected_end:
                reason = f'damaged chunk length ({length}, the index says ' \
                    f'{expect.chunk_length - 9})'
            if reason:
                if known is None or expect.chunk_length < 9:
                    raise _Damage(reason, known)
                # The (CRC-checked) index says what the record's first bytes should be.
                head = _RECORD.pack(Opcode.CHUNK, expect.chunk_length - 9) + head[9:]
                op, length, end = Opcode.CHUNK, expect.chunk_length - 9, expected_end
                index_read = reason
        elif op == 0 or Opcode.DATA_END < op < 0x80 or op == Opcode.FOOTER:
            raise _Damage(f'bad record opcode 0x{op:02x}')
        if end > limit:
            raise _Damage('record length past the end of the file' if end > size
                          else 'record length past the end of the data section',
                          past_eof=end > size)
        if end > boundary:
            raise _Damage('record length past the next indexed record')
        if length > _MAX_RECORD:
            raise _Damage(f'implausible record length ({length})')
        if op == Opcode.CHUNK:
            chunk = _chunk_head(head)
            if chunk is None:
                raise _Damage('damaged chunk header', end if expect else None)
            if expect is not None and (
                    chunk.start_time, chunk.end_time, chunk.uncompressed_size,
                    chunk.compression) != (
                    expect.message_start_time, expect.message_end_time,
                    expect.uncompressed_size, expect.compression):
                if chunk.length - chunk.data_offset + 9 != expect.compressed_size:
                    raise _Damage('chunk header disagrees with its index', end)
                # Only fields the index repeats differ: the index's are taken (its CRC holds).
                index_read = index_read or 'chunk header disagrees with its index'
                chunk.start_time, chunk.end_time = expect.message_start_time, \
                    expect.message_end_time
                chunk.uncompressed_size, chunk.compression = expect.uncompressed_size, \
                    expect.compression
            f.seek(pos + chunk.data_offset)
            data = f.read(chunk.record_length - chunk.data_offset)
            if len(data) != chunk.record_length - chunk.data_offset:
                raise _Damage('truncated chunk', past_eof=True)
            try:
                records, index, note = _chunk_records(chunk, data, salvage=True,
                                                      hints=_LazyHints(f, end, limit))
                if index_read:
                    note = _Salvage(f'{index_read}; read where its index says'
                                    + (f', {note.reason}' if note else ''),
                                    note.whole if note else True)
                return end, (chunk, records, index, note)
            except _Damage as exc:
                raise _Damage(exc.reason, end) from None
            except _READ_ERRORS as exc:
                raise _Damage(f'chunk does not decompress ({type(exc).__name__})', end) from None
        if op == Opcode.MESSAGE_INDEX:
            if length < 6 or len(head) < 15:
                raise _Damage('damaged message index')
            channel_id, records_length = struct.unpack_from('<HI', head, 9)
            if 6 + records_length > length or records_length % 16:
                raise _Damage('damaged message index')
            f.seek(pos + 15)
            entries = f.read(records_length)
            if len(entries) != records_length:
                raise _Damage('truncated message index', past_eof=True)
            return end, (channel_id, entries)
        if op in _SKIPPED_OPCODES or op >= 0x80:
            return end, None  # attachments, indexes, private records: nothing to read
        f.seek(pos + 9)
        body = f.read(length)
        try:
            if op == Opcode.MESSAGE:
                if length < _MESSAGE_HEAD.size:
                    raise _Damage('damaged message record')
                channel_id, sequence, log_time, publish_time = _MESSAGE_HEAD.unpack_from(body)
                return end, Message(channel_id=channel_id, sequence=sequence, log_time=log_time,
                                    publish_time=publish_time,
                                    data=body[_MESSAGE_HEAD.size:])
            if op == Opcode.DATA_END:
                if length < 4:
                    raise _Damage('damaged data end record')
                return end, Opcode.DATA_END
            reader = {Opcode.HEADER: Header.read, Opcode.SCHEMA: Schema.read,
                      Opcode.CHANNEL: Channel.read, Opcode.METADATA: Metadata.read}[op]
            return end, _parse(reader, body)
        except _READ_ERRORS as exc:
            raise _Damage(f'unreadable record (opcode 0x{op:02x}, {type(exc).__name__})') \
                from None

    def _valid_chunk_at(self, f: BinaryIO, pos: int, buf: bytes, i: int, limit: int) -> bool:
        """Whether a whole, CRC-checked chunk starts at ``pos`` (``buf[i:]`` holds its start)."""
        if len(buf) - i < _CHUNK_HEAD.size + _MAX_COMPRESSION_NAME + 8:
            f.seek(pos)
            buf, i = f.read(_CHUNK_HEAD.size + _MAX_COMPRESSION_NAME + 8), 0
        chunk = _chunk_head(buf, i)
        if chunk is None or pos + chunk.record_length > limit or chunk.length > _MAX_RECORD:
            return False
        if chunk.start_time > chunk.end_time:
            return False
        f.seek(pos + chunk.data_offset)
        try:
            _chunk_records(chunk, f.read(chunk.record_length - chunk.data_offset))
        except (_Damage, *_READ_ERRORS):
            return False
        return True

    def _scan_for_chunk(self, f: BinaryIO, start: int, limit: int) -> int:
        """Return the offset of the next valid chunk at or after ``start`` (``limit`` if none)."""
        overlap = _CHUNK_HEAD.size + _MAX_COMPRESSION_NAME + 8
        block_start = start
        while block_start < limit:
            f.seek(block_start)
            buf = f.read(min(_SCAN_BLOCK + overlap, limit - block_start))
            if not buf:
                break
            stop = min(_SCAN_BLOCK, len(buf))
            i = buf.find(b'\x06', 0, stop)
            while i >= 0:
                if self._valid_chunk_at(f, block_start + i, buf, i, limit):
                    return block_start + i
                i = buf.find(b'\x06', i + 1, stop)
            block_start += stop
        return limit

    def _records(self) -> Iterator[Message]:
        """All messages in file order; fills channels, metadata, complete, problems, damaged."""
        self.channels.clear()
        self._schemas.clear()
        self.metadata.clear()
        self.problems.clear()
        self.damaged.clear()
        self.complete = False
        self.profile = self.library = None
        self.statistics = None
        self.messages_read = 0
        with open(self.path, 'rb') as f:
            size = os.fstat(f.fileno()).st_size
            summary = self._read_summary(f, size)
            if summary.trusted:
                self.statistics = summary.statistics
                for schema in summary.schemas:
                    self._define(schema)
                for channel in summary.channels:
                    self._define(channel)
            yield from self._walk(f, size, summary)

    def _walk(self, f: BinaryIO, size: int, summary: _Summary) -> Iterator[Message]:
        limit = summary.summary_start or summary.footer_at or size
        chunks = summary.chunks if summary.trusted else {}
        starts = set(chunks) | {m.offset for m in summary.metadata}
        boundaries = sorted({o for o in starts if len(MAGIC) <= o < limit} | {limit})
        good: list[_GoodChunk] = []
        counts: dict[int, int] = {}
        damaged: list[DamagedRegion] = []
        header = False
        data_end = False
        bad_at: int | None = None
        bad_reason = ''
        bad_past_eof = False
        last_index: dict[int, list[tuple[int, int]]] | None = None  # of the last good chunk
        pos = len(MAGIC)
        segment = 0  # files concatenated: which one is being read
        while pos < limit:
            boundary = boundaries[bisect_right(boundaries, pos)]  # limit is the last one
            try:
                end, item = self._read_record(f, pos, limit, boundary, size, chunks.get(pos))
                if segment:
                    item = _renumber(item, segment)
            except _Damage as exc:
                last_index = None
                if exc.end is not None:
                    if bad_at is not None:
                        damaged.append(DamagedRegion(bad_at, pos, bad_reason))
                        bad_at = None
                    damaged.append(DamagedRegion(pos, exc.end, exc.reason))
                    pos = exc.end
                    continue
                if bad_at is None:
                    bad_at, bad_reason, bad_past_eof = pos, exc.reason, exc.past_eof
                pos = boundary if chunks else self._scan_for_chunk(f, pos + 1, limit)
                continue
            if bad_at is not None:
                damaged.append(DamagedRegion(bad_at, pos, bad_reason))
                bad_at = None
            start, pos = pos, end
            if isinstance(item, tuple) and isinstance(item[0], int):  # a message index
                channel_id, entries = item
                expected = None if last_index is None else last_index.get(channel_id, [])
                if expected is not None and \
                        sorted(struct.iter_unpack('<QQ', entries)) != sorted(expected):
                    damaged.append(DamagedRegion(start, end,
                                                 'message index disagrees with its chunk',
                                                 messages_lost=0))
                continue
            last_index = None
            if isinstance(item, tuple):  # a chunk
                chunk, records, last_index, salvage = item
                ids = set()
                dropped = 0
                for record in records:
                    if isinstance(record, Message):
                        if salvage and record.channel_id not in self.channels:
                            dropped += 1  # a damaged channel id
                            continue
                        ids.add(record.channel_id)
                        counts[record.channel_id] = counts.get(record.channel_id, 0) + 1
                        self.messages_read += 1
                        yield record
                    else:
                        self._define(record)
                good.append(_GoodChunk(start, end, chunk.start_time,
                                       chunk.end_time, frozenset(ids)))
                if salvage is not None:
                    last_index = None  # its message indexes list what the writer wrote
                    damaged.append(self._salvaged_region(
                        f, start, end, chunk, salvage, chunks.get(start), ids,
                        sum(isinstance(r, Message) for r in records) - dropped, dropped))
            elif isinstance(item, Message):
                counts[item.channel_id] = counts.get(item.channel_id, 0) + 1
                self.messages_read += 1
                yield item
            elif isinstance(item, Header):
                if not header:
                    self.profile, self.library = item.profile, item.library
                header = True
            elif isinstance(item, Metadata):
                self.metadata.append((item.name, dict(item.metadata)))
            elif isinstance(item, (Schema, Channel)):
                self._define(item)
            elif item == Opcode.DATA_END:
                data_end = True
                second = None if summary.trusted else _next_file(f, pos, size)
                if second is None:
                    break
                # Another MCAP starts after this one's summary (files concatenated, as
                # `cat a.mcap b.mcap`): read it too; its offsets are its own, so no index.
                damaged.append(DamagedRegion(
                    pos, second, f'another MCAP file starts at byte {second} (files '
                    'concatenated); read on', messages_lost=0))
                self.problems.append(f'another MCAP file starts at byte {second}: the file is '
                                     'a concatenation, read as one')
                segment += 1
                data_end = False
                pos, limit, chunks, boundaries = second + len(MAGIC), size, {}, [size]
                summary = _Summary(footer_at=summary.footer_at)
        if bad_at is not None:
            truncated = bad_past_eof and summary.footer_at is None
            damaged.append(DamagedRegion(bad_at, limit, 'truncated' if truncated
                                         else bad_reason))
        if data_end and summary.footer_at is None:
            summary = self._read_tail_summary(f, pos, size, damaged)
        elif not data_end and summary.footer_at is None and not damaged:
            damaged.append(DamagedRegion(size, size, 'truncated (no data end or footer)',
                                         messages_lost=None))
        self._finish(summary, good, counts, damaged, header)

    def _salvaged_region(self, f: BinaryIO, start: int, end: int, chunk: _ChunkHead,
                         salvage: _Salvage, index: ChunkIndex | None, ids: set[int],
                         read: int, dropped: int) -> DamagedRegion:
        """Describe a chunk read record by record: what was read, and what was lost."""
        listed: int | None = None
        if index is not None and index.message_index_offsets:
            listed = 0
            for channel_id, offset in index.message_index_offsets.items():
                entries = _message_index_entries(f, offset, channel_id)
                listed = None if entries is None or listed is None else listed + entries
        if listed is not None:
            lost: int | None = max(dropped, listed - read)
        else:
            lost = dropped if salvage.whole else None
        text = f'{salvage.reason}; {read} messages read from the records whose framing holds'
        if not salvage.whole:
            text += ' (some records do not frame)'
        if dropped:
            text += f', {dropped} with a damaged channel id dropped'
        if salvage.whole:
            text += ' (one of them may hold damaged bytes)'
        return DamagedRegion(start, end, text,
                             topics=sorted(self.channels[i].topic for i in ids
                                           if i in self.channels),
                             start_s=chunk.start_time / 1e9, end_s=chunk.end_time / 1e9,
                             messages_lost=lost)

    def _read_tail_summary(self, f: BinaryIO, pos: int, size: int,
                           damaged: list[DamagedRegion]) -> _Summary:
        """Read what is left of the summary of a file without a footer (not trusted)."""
        summary = _Summary()
        while pos < size:
            f.seek(pos)
            head = f.read(9)
            if len(head) < 9:
                break
            op, length = _RECORD.unpack(head)
            if op not in _SUMMARY_OPCODES or pos + 9 + length > size or \
                    length > _MAX_SUMMARY_RECORD:
                break
            reader = _SUMMARY_READERS.get(op)
            if reader is not None:
                try:
                    summary.add(_parse(reader, f.read(length)))
                except _READ_ERRORS:
                    break
            pos += 9 + length
        for record in summary.schemas + summary.channels:  # topics of lost chunks, if any
            self._define(record)
        damaged.append(DamagedRegion(pos, size, 'summary or footer truncated or damaged',
                                     messages_lost=0))
        return summary

    def _finish(self, summary: _Summary, good: list[_GoodChunk], counts: dict[int, int],
                damaged: list[DamagedRegion], header: bool) -> None:
        """Merge and describe the damaged regions; decide ``complete``."""
        damaged = sorted(self.damaged + damaged, key=lambda r: (r.start_byte, r.end_byte))
        merged: list[DamagedRegion] = []
        for region in damaged:
            last = merged[-1] if merged else None
            if last is not None and region.start_byte <= last.end_byte and \
                    last.messages_lost is None and region.messages_lost is None:
                last.end_byte = max(last.end_byte, region.end_byte)
                if region.reason not in last.reason:
                    last.reason += f'; {region.reason}'
            else:
                merged.append(region)
        read_offsets = {c.offset for c in good}
        stats = summary.statistics
        # The chunk indexes of a summary without a footer count only if they are all there.
        indexed = summary.trusted or stats is not None and stats.chunk_count == len(summary.chunks)
        chunk_index = summary.chunks if indexed else {}
        with open(self.path, 'rb') as f:
            for region in merged:
                self._describe(f, region, chunk_index, good, read_offsets)
        lost = None if stats is None else stats.message_count - self.messages_read
        unknown = [r for r in merged if r.messages_lost is None]
        if lost is not None and len(unknown) == 1:
            unknown[0].messages_lost = max(0, lost - sum(r.messages_lost or 0 for r in merged))
        self.damaged = merged
        if not header:
            self.problems.append('the header record is missing or damaged')
        if summary.footer_at is None:
            self.problems.append('no footer (the file is truncated or its end is damaged)')
        for region in merged[:_MAX_PROBLEM_LINES]:
            self.problems.append(region.describe())
        if len(merged) > _MAX_PROBLEM_LINES:
            self.problems.append(f'{len(merged) - _MAX_PROBLEM_LINES} more damaged regions')
        agree = True
        if stats is not None:
            expected = {k: v for k, v in stats.channel_message_counts.items() if v}
            agree = stats.message_count == self.messages_read and expected == counts and \
                (not stats.chunk_count or stats.chunk_count == len(good))
            if not agree:
                self.problems.append(
                    f'the statistics count {stats.message_count} messages in '
                    f'{stats.chunk_count} chunks; {self.messages_read} in {len(good)} were read')
        unknown_channels = sorted(set(counts) - set(self.channels))
        if unknown_channels:
            self.problems.append(
                f'{sum(counts[c] for c in unknown_channels)} messages on channel(s) '
                f'{", ".join(map(str, unknown_channels))}, whose definitions were lost')
        if summary.footer_at is not None and not summary.summary_start:
            self.problems.append('closed without a summary (the footer points to none)')
        self.complete = bool(header and summary.footer_at is not None and not merged and agree
                             and summary.trusted and summary.summary_start
                             and stats is not None and not unknown_channels)

    def _describe(self, f: BinaryIO, region: DamagedRegion, chunk_index: dict[int, ChunkIndex],
                  good: list[_GoodChunk], read_offsets: set[int]) -> None:
        """Fill in a region's topics, time span and messages lost from indexes or neighbours."""
        lost = [c for o, c in sorted(chunk_index.items())
                if o not in read_offsets and o < region.end_byte
                and o + c.chunk_length > region.start_byte]
        if chunk_index:
            if region.messages_lost is not None:
                return
            topics: set[str] = set()
            count: int | None = 0
            for c in lost:
                for channel_id, offset in c.message_index_offsets.items():
                    channel = self.channels.get(channel_id)
                    topics.add(channel.topic if channel else f'channel {channel_id}')
                    entries = _message_index_entries(f, offset, channel_id)
                    count = None if entries is None or count is None else count + entries
                if not c.message_index_offsets:
                    count = None
            region.topics = sorted(topics)
            region.messages_lost = count
            if lost:
                region.start_s = min(c.message_start_time for c in lost) / 1e9
                region.end_s = max(c.message_end_time for c in lost) / 1e9
            return
        if region.messages_lost == 0:
            return
        before = [c for c in good if c.end <= region.start_byte]
        after = [c for c in good if c.offset >= region.end_byte]
        if before:
            region.start_s = before[-1].end_time / 1e9
        if after:
            region.end_s = after[0].start_time / 1e9
            if before:  # streams that run on both sides ran through the gap
                region.topics = sorted(self.channels[i].topic for i in
                                       before[-1].channel_ids & after[0].channel_ids
                                       if i in self.channels)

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
                  and (wanted is None
                       or wanted_name(self.channels[m.channel_id].topic, wanted) is not None))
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
        names: dict[int, str | None] = {}  # channel id -> the kept name it is
        for m in self._records():
            counts[m.channel_id] = counts.get(m.channel_id, 0) + 1
            start = m.log_time if start is None else min(start, m.log_time)
            end = m.log_time if end is None else max(end, m.log_time)
            channel = self.channels.get(m.channel_id)
            if channel is None or not keep:
                continue
            name = names.get(m.channel_id, '')
            if name == '':
                name = names[m.channel_id] = wanted_name(channel.topic, keep)
            if name is not None:
                kept[name].append(LogMessage(channel, m.log_time, m.publish_time,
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
            'damaged': [region.as_dict() for region in self.damaged],
            'messages_expected': None if self.statistics is None
            else self.statistics.message_count,
        }
        return self._scanned
