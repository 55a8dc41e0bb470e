"""A leaner MCAP writer: the bytes of ``mcap.writer.Writer``, with a fast message path.

``mcap.writer.Writer`` builds every message record through a dataclass, a ``RecordBuilder``
(seven ``struct.pack`` calls and a seek-back to patch the length) and per-message statistics
objects: about 4 µs a message here, most of the recorder's own cost at the rig's rate. This
writer appends a message record with one ``struct.pack`` to a ``bytearray`` and keeps its
chunk's message index as flat lists; the rare records (header, schemas, channels, metadata,
chunks, indexes, summary, footer) are written with ``mcap.records`` exactly as the library
does.

The output is byte for byte what ``mcap.writer.Writer`` (mcap 1.6, defaults: every index,
repeated schemas and channels, statistics, summary offsets, chunk CRCs, no data-section CRC)
writes for the same calls; ``test/log/test_log_mcap_writer.py`` checks it on random call
sequences, so readers (mcap, rosbags, rosbag2's MCAP storage, Foxglove) see the same files.

After a failed write (a full disk): :attr:`McapWriter.good_offset` is where the file's whole
records end (the stream may hold part of a record after it); a record is counted in the
summary (chunk index, metadata index) only once it was written whole, and
:meth:`McapWriter.discard_chunk` gives up the chunk in progress, so that :meth:`finish` after
cutting the file at ``good_offset`` writes a summary of exactly what the file holds.
"""

from collections.abc import Callable, Iterable
import struct
from typing import BinaryIO
import zlib

from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    McapRecord,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

MAGIC = struct.pack('<8B', 137, 77, 67, 65, 80, 48, 13, 10)
# Message record: opcode, length, channel id, sequence, log time, publish time (then data).
_MESSAGE = struct.Struct('<BQHIQQ')
_MESSAGE_FIXED = 2 + 4 + 8 + 8
_MESSAGE_INDEX = struct.Struct('<BQHI')
COMPRESSIONS = ('none', 'lz4', 'zstd')


def _compressor(compression: str) -> tuple[str, Callable[[bytes], bytes] | None]:
    if compression == 'none':
        return '', None
    if compression == 'lz4':
        import lz4.frame
        return 'lz4', lz4.frame.compress
    if compression == 'zstd':
        import zstandard
        return 'zstd', zstandard.compress
    raise ValueError(f'unknown compression {compression!r} (one of {", ".join(COMPRESSIONS)})')


class McapWriter:
    """Write one chunked MCAP file to ``stream`` (same records as ``mcap.writer.Writer``).

    :param chunk_size: close a chunk once its records exceed this many bytes.
    :param compression: ``'none'``, ``'lz4'`` or ``'zstd'`` (per chunk).
    """

    def __init__(self, stream: BinaryIO, chunk_size: int = 1024 * 1024,
                 compression: str = 'none') -> None:
        self._stream = stream
        self._chunk_size = chunk_size
        self._compression, self._compress = _compressor(compression)
        self._schemas: dict[int, Schema] = {}
        self._channels: dict[int, Channel] = {}
        self._chunk_indexes: list[ChunkIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        # Statistics (the file).
        self.message_count = 0
        self._start = 0
        self._end = 0
        self._channel_counts: dict[int, int] = {}
        self._chunk_count = 0
        self._metadata_count = 0
        # The chunk in progress: its records, message index (per channel: log time, offset
        # pairs, flat) and time range.
        self._chunk = bytearray()
        self._chunk_messages = 0
        self._chunk_start = 0
        self._chunk_end = 0
        self._index: dict[int, list[int]] = {}
        # Where the whole records written so far end (header, chunks with their message
        # indexes, metadata): a failed write leaves at most part of a record after it.
        self.good_offset = 0

    @property
    def last_log_time(self) -> int | None:
        """The latest log time of a message in a chunk written whole (None: no chunk yet)."""
        return max((c.message_end_time for c in self._chunk_indexes), default=None)

    # -- records outside chunks ------------------------------------------------------------
    def _write_records(self, builder: RecordBuilder) -> None:
        self._stream.write(builder.end())

    def start(self, profile: str = '', library: str = '') -> None:
        self._stream.write(MAGIC)
        builder = RecordBuilder()
        Header(profile, library).write(builder)
        self._write_records(builder)
        self.good_offset = self._stream.tell()

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema_id = len(self._schemas) + 1
        schema = Schema(id=schema_id, data=data, encoding=encoding, name=name)
        self._schemas[schema_id] = schema
        self._add_to_chunk(schema)
        return schema_id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int,
                         metadata: dict[str, str] | None = None) -> int:
        channel_id = len(self._channels) + 1
        channel = Channel(id=channel_id, topic=topic, message_encoding=message_encoding,
                          schema_id=schema_id, metadata=dict(metadata or {}))
        self._channels[channel_id] = channel
        self._add_to_chunk(channel)
        return channel_id

    def _add_to_chunk(self, record: McapRecord) -> None:
        builder = RecordBuilder()
        record.write(builder)
        self._chunk += builder.end()
        if len(self._chunk) > self._chunk_size:
            self._finalize_chunk()

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        offset = self._stream.tell()
        builder = RecordBuilder()
        Metadata(name=name, metadata=data).write(builder)
        length = builder.count
        self._write_records(builder)
        self._metadata_count += 1
        self._metadata_indexes.append(MetadataIndex(offset=offset, length=length, name=name))
        self.good_offset = offset + length

    # -- messages --------------------------------------------------------------------------
    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int,
                    sequence: int = 0) -> None:
        """Append one message to the chunk in progress (``mcap.writer.Writer.add_message``)."""
        chunk = self._chunk
        if self.message_count:
            if log_time < self._start:
                self._start = log_time
        else:
            self._start = log_time
        if log_time > self._end:
            self._end = log_time
        self.message_count += 1
        counts = self._channel_counts
        counts[channel_id] = counts.get(channel_id, 0) + 1
        if self._chunk_messages:
            if log_time < self._chunk_start:
                self._chunk_start = log_time
        else:
            self._chunk_start = log_time
        if log_time > self._chunk_end:
            self._chunk_end = log_time
        self._chunk_messages += 1
        index = self._index.get(channel_id)
        if index is None:
            index = self._index[channel_id] = []
        index.append(log_time)
        index.append(len(chunk))
        chunk += _MESSAGE.pack(Opcode.MESSAGE, _MESSAGE_FIXED + len(data), channel_id,
                               sequence, log_time, publish_time)
        chunk += data
        if len(chunk) > self._chunk_size:
            self._finalize_chunk()

    # -- chunks ----------------------------------------------------------------------------
    def _finalize_chunk(self) -> None:
        if not self._chunk_messages:
            return
        chunk_data = bytes(self._chunk)
        compressed = self._compress(chunk_data) if self._compress else chunk_data
        chunk = Chunk(compression=self._compression, data=compressed,
                      message_start_time=self._chunk_start, message_end_time=self._chunk_end,
                      uncompressed_crc=zlib.crc32(chunk_data),
                      uncompressed_size=len(chunk_data))
        stream = self._stream
        chunk_start_offset = stream.tell()
        builder = RecordBuilder()
        chunk.write(builder)
        chunk_length = builder.count
        self._write_records(builder)
        index_start = chunk_start_offset + chunk_length
        offsets = {}
        parts = []
        position = index_start
        for channel_id, entries in self._index.items():
            offsets[channel_id] = position
            size = 8 * len(entries)
            parts.append(_MESSAGE_INDEX.pack(Opcode.MESSAGE_INDEX, 6 + size, channel_id, size))
            parts.append(struct.pack(f'<{len(entries)}Q', *entries))
            position += 15 + size
        stream.write(b''.join(parts))
        # Written whole: part of the file's summary from now on.
        self._chunk_count += 1
        self.good_offset = position
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=chunk.message_start_time,
            message_end_time=chunk.message_end_time,
            chunk_start_offset=chunk_start_offset, chunk_length=chunk_length,
            message_index_offsets=offsets, message_index_length=position - index_start,
            compression=chunk.compression, compressed_size=len(compressed),
            uncompressed_size=chunk.uncompressed_size))
        self._chunk = bytearray()
        self._chunk_messages = 0
        self._chunk_start = 0
        self._chunk_end = 0
        self._index = {}

    def discard_chunk(self) -> int:
        """Give up the chunk in progress (its messages leave the statistics); return its size.

        After a write of it failed for good: the summary then counts only the chunks in the
        file.
        """
        dropped = self._chunk_messages
        if dropped:
            counts = self._channel_counts
            for channel_id, entries in self._index.items():
                left = counts.get(channel_id, 0) - len(entries) // 2
                if left > 0:
                    counts[channel_id] = left
                else:
                    counts.pop(channel_id, None)
            self.message_count -= dropped
            self._start = min((c.message_start_time for c in self._chunk_indexes), default=0)
            self._end = max((c.message_end_time for c in self._chunk_indexes), default=0)
        self._chunk = bytearray()
        self._chunk_messages = 0
        self._chunk_start = 0
        self._chunk_end = 0
        self._index = {}
        return dropped

    def flush(self) -> None:
        """Close the chunk in progress (if it holds a message) and flush the stream."""
        self._finalize_chunk()
        self._stream.flush()

    # -- summary ---------------------------------------------------------------------------
    def finish_without_summary(self) -> None:
        """End the file with a footer that points to no summary (50 bytes: a full disk).

        A valid MCAP: readers read it record by record (``mcap``'s reader does, finding no
        summary). The chunk in progress is not written.
        """
        builder = RecordBuilder()
        DataEnd(0).write(builder)
        Footer(summary_start=0, summary_offset_start=0, summary_crc=0).write(builder)
        self._write_records(builder)
        self._stream.write(MAGIC)

    def finish(self) -> None:
        """Write the last chunk, the summary (as ``mcap.writer.Writer.finish``) and footer."""
        self._finalize_chunk()
        builder = RecordBuilder()
        DataEnd(0).write(builder)
        self._write_records(builder)
        stream = self._stream
        summary_start = stream.tell()
        summary = RecordBuilder()
        offsets: list[SummaryOffset] = []

        def group(opcode: Opcode, records: Iterable[McapRecord]) -> None:
            start = summary.count
            for record in records:
                record.write(summary)
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + start,
                                         group_length=summary.count - start))

        group(Opcode.SCHEMA, self._schemas.values())
        group(Opcode.CHANNEL, self._channels.values())
        group(Opcode.STATISTICS, [Statistics(
            attachment_count=0, channel_count=len(self._channels),
            channel_message_counts=self._channel_counts, chunk_count=self._chunk_count,
            message_count=self.message_count, metadata_count=self._metadata_count,
            message_start_time=self._start, message_end_time=self._end,
            schema_count=len(self._schemas))])
        group(Opcode.CHUNK_INDEX, self._chunk_indexes)
        group(Opcode.ATTACHMENT_INDEX, [])
        group(Opcode.METADATA_INDEX, self._metadata_indexes)
        summary_offset_start = summary_start + summary.count
        for offset in offsets:
            offset.write(summary)
        summary_data = summary.end()
        summary_crc = zlib.crc32(summary_data)
        summary_crc = zlib.crc32(struct.pack(
            '<BQQQ', Opcode.FOOTER, 8 + 8 + 4, 0 if not summary_data else summary_start,
            summary_offset_start), summary_crc)
        stream.write(summary_data)
        builder = RecordBuilder()
        Footer(summary_start=0 if not summary_data else summary_start,
               summary_offset_start=summary_offset_start, summary_crc=summary_crc).write(builder)
        self._write_records(builder)
        stream.write(MAGIC)
