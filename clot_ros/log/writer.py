"""rosbag2-compatible MCAP log writer (profile ``ros2``) with a crash-safe flush policy.

What a reader sees is what rosbag2 Jazzy's MCAP storage writes: one ``ros2msg`` schema per type
(rosbag2's concatenated definition text), ``cdr`` channels whose metadata holds
``offered_qos_profiles`` (v9 YAML) and ``topic_type_hash``, and the serialised bytes exactly as
rclpy handed them over. Chunks are uncompressed by default, as in rosbag2.

No ``rosbag2`` metadata record is written: rosbag2's MCAP storage rebuilds the bag metadata
from the summary (statistics, channels, schemas), and an incomplete record would break
``ros2 bag info``. The run's parameters and the package version are MCAP metadata records
(``clot_ros`` and ``parameters``, see :func:`write_parameters`).

The records are written by :class:`clot_ros.log.mcap_writer.McapWriter`: the bytes of the
``mcap`` library's writer, with a message path about 4× cheaper.

Crash safety: the chunk in progress is closed and handed to the OS whenever it holds
``flush_interval_ns`` of log time (0.5 s of simulated time by default) or on :meth:`flush`,
so a SIGKILL loses at most that much; the file written so far stays a readable MCAP prefix.

A failed write (``OSError``: a full disk, an I/O error): the file is a :class:`LogFile`, which
writes every record whole or raises, so the writer knows where its whole records end;
:meth:`LogWriter.abort` cuts the file there, writes what it still can (the chunk in progress,
the summary) and closes it: what reached the disk stays readable, with or without summary.
"""

from collections.abc import Sequence
from datetime import datetime, timezone
import errno
import io
import json
import os
from pathlib import Path
from typing import TYPE_CHECKING, Any, BinaryIO

from clot_ros import __version__
from clot_ros.log import msgdefs, qos_yaml
from clot_ros.log.mcap_writer import McapWriter

if TYPE_CHECKING:
    from _typeshed import ReadableBuffer

LIBRARY = f'clot_ros {__version__} (mcap python writer)'
PARAMETERS_RECORD = 'parameters'
RIG_RECORD = 'rig'  # the run's rig file: its path and the resolved model (overlays merged)
INFO_RECORD = 'clot_ros'


def log_file_name(when: datetime | None = None, index: int = 0) -> str:
    """``20261212T171500Z.mcap``: the run's UTC start time (``_<n>`` if taken).

    Logs of earlier versions carry the frequency too (``20261212T171500Z_35.0Hz.mcap``);
    every reader opens them alike: the name is never parsed.
    """
    when = (when or datetime.now(timezone.utc)).astimezone(timezone.utc)
    name = when.strftime('%Y%m%dT%H%M%SZ')
    if index:
        name += f'_{index}'
    return name + '.mcap'


class LogFile(io.FileIO):
    """A log file, unbuffered: every ``write()`` writes all its bytes or raises ``OSError``.

    ``FileIO.write`` may write only part of its bytes (a disk filling up) and a buffered file
    may fail on bytes written long before; here the bytes of a ``write()`` that returned are
    in the file, so :class:`LogWriter` knows where its whole records end. The writer hands
    over whole records (a chunk at a time), so this costs few system calls.
    """

    def write(self, data: 'ReadableBuffer', /) -> int:
        view = memoryview(data).cast('B')
        total = len(view)
        done = 0
        while done < total:
            written = super().write(view[done:])
            if not written:  # 0: nothing more fits (a full disk that reports no error)
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), self.name)
            done += written
        return total


def create_log_file(output_dir: str | os.PathLike,
                    when: datetime | None = None) -> tuple[Path, BinaryIO]:
    """Create a new log file in ``output_dir`` (never an existing one); open it as a LogFile."""
    directory = Path(output_dir)
    directory.mkdir(parents=True, exist_ok=True)
    when = when or datetime.now(timezone.utc)
    for index in range(10000):
        path = directory / log_file_name(when, index)
        try:
            # O_EXCL: atomic "create, fail if it exists" - never overwrite another run's log.
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        except FileExistsError:
            continue
        return path, LogFile(fd, 'wb')
    raise FileExistsError(f'no free log file name in {directory}')


class LogWriter:
    """Write one run log.

    :param stream: a binary file opened for writing (see :func:`create_log_file`).
    :param flush_interval_ns: close the chunk in progress and flush the stream when it spans
        this much log time (crash-safety bound).
    :param chunk_size: also close a chunk when it holds this many bytes.
    :param compression: ``'none'`` (rosbag2's default), ``'zstd'`` or ``'lz4'``.

    Any method that writes may raise ``OSError`` (a full disk); then call :meth:`abort`.
    """

    def __init__(self, stream: BinaryIO, *, flush_interval_ns: int = 500_000_000,
                 chunk_size: int = 4 * 1024 * 1024, compression: str = 'none') -> None:
        self._stream = stream
        self._writer = McapWriter(stream, chunk_size=chunk_size, compression=compression)
        self._writer.start(profile='ros2', library=LIBRARY)
        self._flush_interval_ns = int(flush_interval_ns)
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._chunk_start_ns: int | None = None
        self._dirty = False
        self._closed = False
        self.complete = False  # closed with its summary (close(), or abort() had room)
        self.message_count = 0
        self.bytes_written = 0
        self.counts: dict[str, int] = {}
        self.first_log_time_ns: int | None = None
        self.last_log_time_ns: int | None = None

    @property
    def closed(self) -> bool:
        return self._closed

    def channel_id(self, topic: str) -> int | None:
        return self._channels.get(topic)

    def add_channel(self, topic: str, type_name: str, qos_profiles: Sequence[Any] | str = (),
                    type_hash: str | None = None) -> int:
        """Register ``topic`` (once); ``qos_profiles`` are rclpy profiles, v9 dicts or YAML."""
        if topic in self._channels:
            return self._channels[topic]
        schema_id = self._schemas.get(type_name)
        if schema_id is None:
            try:
                schema_id = self._writer.register_schema(
                    type_name, 'ros2msg', msgdefs.full_definition(type_name).encode())
            except (msgdefs.DefinitionNotFoundError, ValueError):
                # rosbag2's fallback when no definition is found: an empty schema.
                schema_id = self._writer.register_schema(type_name, '', b'')
            self._schemas[type_name] = schema_id
        qos_text = qos_profiles if isinstance(qos_profiles, str) \
            else qos_yaml.dump_profiles(list(qos_profiles))
        metadata = {
            'offered_qos_profiles': qos_text,
            'topic_type_hash': type_hash if type_hash is not None
            else msgdefs.type_hash(type_name),
        }
        channel_id = self._writer.register_channel(topic, 'cdr', schema_id, metadata)
        self._channels[topic] = channel_id
        self.counts[topic] = 0
        return channel_id

    def write(self, topic: str, log_time_ns: int, data: bytes,
              publish_time_ns: int | None = None, sequence: int = 0) -> None:
        """Append one serialised message of a registered ``topic``."""
        self._writer.add_message(self._channels[topic], log_time_ns, data,
                                 log_time_ns if publish_time_ns is None else publish_time_ns,
                                 sequence & 0xFFFFFFFF)
        self.message_count += 1
        self.bytes_written += len(data)
        self.counts[topic] += 1
        if self.first_log_time_ns is None:
            self.first_log_time_ns = self.last_log_time_ns = log_time_ns
        elif self.last_log_time_ns is None or log_time_ns > self.last_log_time_ns:
            self.last_log_time_ns = log_time_ns
        self._dirty = True
        start = self._chunk_start_ns
        if start is None:
            self._chunk_start_ns = log_time_ns
        elif abs(log_time_ns - start) >= self._flush_interval_ns:
            self.flush()

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        """Write an MCAP metadata record (values must be strings)."""
        self._writer.add_metadata(name, {str(k): str(v) for k, v in data.items()})

    def flush(self, fsync: bool = False) -> None:
        """Close the chunk in progress and hand everything to the OS (and the disk if fsync)."""
        if self._closed:
            return
        self._chunk_start_ns = None
        if self._dirty:
            self._writer.flush()
            self._dirty = False
        if fsync:
            os.fsync(self._stream.fileno())

    def close(self) -> None:
        """Write the summary and index, then close the file (idempotent).

        If that fails (``OSError``, raised again), the file is closed as by :meth:`abort`.
        """
        if self._closed:
            return
        try:
            self._writer.finish()
            self._stream.flush()
            os.fsync(self._stream.fileno())
        except OSError:
            self.abort()
            raise
        self._closed = True
        self.complete = True
        self._stream.close()

    @property
    def last_log_time_in_file_ns(self) -> int | None:
        """The latest log time of a message written whole to the file (None: none yet)."""
        return self._writer.last_log_time

    def abort(self, parameters: dict[str, dict[str, Any]] | None = None) -> int | None:
        """Close the file after a failed write, keeping all it holds whole; idempotent.

        The file is cut where its whole records end (a failed write leaves part of a record
        after them), then the chunk in progress, a last ``parameters`` record (when given) and
        the summary are written if there is room. If that fails, the chunk in progress is
        given up and the summary tried once more; failing again, the file ends with a footer
        without summary (50 bytes: readers then read it record by record), else it is left
        cut, as after a SIGKILL (on a file system that allocates whole pages, tmpfs or ext4,
        the cut frees none when the last whole record ends within 50 bytes of a page's end).
        :attr:`complete` tells whether the summary is there. Never raises ``OSError``.
        Return the log time of the last message in the file (None: no message reached it).
        """
        writer = self._writer
        if self._closed:
            return writer.last_log_time
        self._closed = True

        def everything() -> None:
            writer.flush()  # the chunk in progress first: the messages matter most
            if parameters is not None:
                write_parameters(self, parameters)
            writer.finish()

        try:
            for step, with_summary in ((everything, True), (writer.finish, True),
                                       (writer.finish_without_summary, False)):
                if not self._cut():
                    break
                try:
                    step()
                    self._stream.flush()
                    os.fsync(self._stream.fileno())
                    self.complete = with_summary
                    break
                except OSError:
                    writer.discard_chunk()
            else:
                self._cut()
        finally:
            try:
                self._stream.close()
            except OSError:
                pass  # a buffered stream that still cannot flush: its fd is closed anyway
        return writer.last_log_time

    def _cut(self) -> bool:
        """Truncate the file where its whole records end; return whether it could."""
        good = self._writer.good_offset
        try:
            self._stream.truncate(good)
            self._stream.seek(good)
        except (OSError, ValueError):  # io.UnsupportedOperation is both
            return False
        return True


def info_record(extra: dict[str, Any] | None = None) -> dict[str, str]:
    """Build the ``clot_ros`` metadata record: package, version, ROS distro, wall start time."""
    data = {
        'package': 'clot_ros',
        'version': __version__,
        'ros_distro': os.environ.get('ROS_DISTRO', 'jazzy'),
        'recorded_at': datetime.now(timezone.utc).strftime('%Y-%m-%dT%H:%M:%SZ'),
    }
    for key, value in (extra or {}).items():
        data[key] = value if isinstance(value, str) else json.dumps(value)
    return data


def write_parameters(writer: LogWriter, parameters: dict[str, dict[str, Any]]) -> None:
    """Write a ``parameters`` record: one key per node, its parameters as a JSON object.

    A later record supersedes an earlier one (readers keep the last complete one).
    """
    writer.add_metadata(PARAMETERS_RECORD, {
        node: json.dumps(params, sort_keys=True) for node, params in sorted(parameters.items())})


def write_rig(writer: LogWriter, path: str, model: dict[str, Any]) -> None:
    """Write the ``rig`` record: the rig file's path ('' = shipped) and each model section.

    ``rig_config`` holds the path; every other key is a section of the resolved model (the
    file with its ``extends`` overlays merged) as a JSON object.
    """
    record = {'rig_config': path}
    record.update({section: json.dumps(values, sort_keys=True)
                   for section, values in model.items()})
    writer.add_metadata(RIG_RECORD, record)
