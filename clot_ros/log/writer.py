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
"""

from collections.abc import Sequence
from datetime import datetime, timezone
import json
import os
from pathlib import Path
from typing import Any, BinaryIO

from clot_ros import __version__
from clot_ros.log import msgdefs, qos_yaml
from clot_ros.log.mcap_writer import McapWriter

LIBRARY = f'clot_ros {__version__} (mcap python writer)'
PARAMETERS_RECORD = 'parameters'
INFO_RECORD = 'clot_ros'


def log_file_name(frequency_hz: float | None, when: datetime | None = None,
                  index: int = 0) -> str:
    """``20261212T171500Z_35.0Hz.mcap`` (UTC start time, frequency; ``_<n>`` if taken)."""
    when = (when or datetime.now(timezone.utc)).astimezone(timezone.utc)
    name = when.strftime('%Y%m%dT%H%M%SZ')
    if frequency_hz is not None:
        name += f'_{frequency_hz:.1f}Hz'
    if index:
        name += f'_{index}'
    return name + '.mcap'


def create_log_file(output_dir: str | os.PathLike, frequency_hz: float | None,
                    when: datetime | None = None) -> tuple[Path, BinaryIO]:
    """Create a new log file in ``output_dir`` (never an existing one) and open it for writing."""
    directory = Path(output_dir)
    directory.mkdir(parents=True, exist_ok=True)
    when = when or datetime.now(timezone.utc)
    for index in range(10000):
        path = directory / log_file_name(frequency_hz, when, index)
        try:
            # O_EXCL: atomic "create, fail if it exists" - never overwrite another run's log.
            fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        except FileExistsError:
            continue
        return path, os.fdopen(fd, 'wb')
    raise FileExistsError(f'no free log file name in {directory}')


def rename_log_file(path: str | os.PathLike, frequency_hz: float | None,
                    when: datetime) -> Path:
    """Give an open log the name it should have had (never replacing a file); return it.

    ``os.link`` fails if the new name exists, so no other run's log is ever overwritten; an
    open file descriptor keeps writing to the same file.
    """
    path = Path(path)
    for index in range(10000):
        new = path.with_name(log_file_name(frequency_hz, when, index))
        if new == path:
            return path
        try:
            os.link(path, new)
        except FileExistsError:
            continue
        os.unlink(path)
        return new
    return path


class LogWriter:
    """Write one run log.

    :param stream: a binary file opened for writing (see :func:`create_log_file`).
    :param flush_interval_ns: close the chunk in progress and flush the stream when it spans
        this much log time (crash-safety bound).
    :param chunk_size: also close a chunk when it holds this many bytes.
    :param compression: ``'none'`` (rosbag2's default), ``'zstd'`` or ``'lz4'``.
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
        """Write the summary and index, then close the file (idempotent)."""
        if self._closed:
            return
        self._closed = True
        try:
            self._writer.finish()
            self._stream.flush()
            os.fsync(self._stream.fileno())
        finally:
            self._stream.close()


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
