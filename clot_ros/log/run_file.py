"""One run's log file, from its first message to its close (no rclpy): what the recorder writes.

:class:`RunFile` creates the file at the first message, named by the run's UTC start time
(:func:`clot_ros.log.writer.create_log_file`: ``20261212T171500Z.mcap``, never an existing
file; the frequency is in the ``parameters`` record, so a live change cannot make the name
wrong). It writes the header records, each topic's channel at the topic's first message, the
messages, a ``parameters`` record whenever they changed, and syncs the file to the disk at most
every :data:`FSYNC_PERIOD_S` of wall time (:meth:`RunFile.housekeeping`).

A full disk or any other ``OSError`` stops the recording, never the caller: the file is cut
after its last whole record and closed with what still fits (:meth:`LogWriter.abort`), a file
that no message reached is removed, and :attr:`RunFile.failure` says why and how far the file
reads; ``on_stop`` is called once. :func:`check_output_dir` is the start-up disk guard.
"""

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from datetime import datetime
import os
from pathlib import Path
import shutil
import time
from typing import Any, BinaryIO

from clot_ros.log.writer import LogWriter, write_parameters

# Wall seconds between syncs of the file to the disk (the bound for a stalled run, power loss).
FSYNC_PERIOD_S = 1.0
# No recording starts with less free space than this in output_dir (a 60 s run of sim_node
# writes about 17 MB; this only refuses a disk that is already full).
MIN_FREE_BYTES = 1024 * 1024

# (output_dir, the run's start) -> (path, stream): clot_ros.log.writer.create_log_file.
OpenLog = Callable[[str, datetime], tuple[Path, BinaryIO]]
# topic -> (type name, the offered QoS profiles, type hash or None): a channel for the log.
ChannelOf = Callable[[str], tuple[str, Sequence[Any], 'str | None']]
Parameters = dict[str, dict[str, Any]]


class OutputDirError(ValueError):
    """``output_dir`` cannot hold a log; ``no_space``: it is writable but full."""

    def __init__(self, message: str, no_space: bool = False) -> None:
        super().__init__(message)
        self.no_space = no_space


def check_output_dir(output_dir: str, min_free_bytes: int | None = None) -> None:
    """Create ``output_dir`` if needed; OutputDirError (one line) if no log can go there.

    ``min_free_bytes``: the space it must have free (None: :data:`MIN_FREE_BYTES`).
    """
    if min_free_bytes is None:
        min_free_bytes = MIN_FREE_BYTES
    try:
        os.makedirs(output_dir, exist_ok=True)
    except OSError as exc:
        raise OutputDirError(f'output_dir {output_dir!r}: {exc.strerror}') from None
    if not os.access(output_dir, os.W_OK | os.X_OK):
        raise OutputDirError(f'output_dir {output_dir!r} is not writable')
    free = shutil.disk_usage(output_dir).free
    if free < min_free_bytes:
        raise OutputDirError(
            f'output_dir {output_dir!r}: no space to record ({free / 1e6:.3f} MB free, '
            f'at least {min_free_bytes / 1e6:.3f} MB needed)', no_space=True)


@dataclass(frozen=True)
class Failure:
    """Why the recording stopped and what the file holds."""

    reason: str  # strerror: 'No space left on device'
    where: str  # '<path> reads to 12.340 s of simulated time (with its summary)', ...
    written_until_ns: int | None  # log time of the last message in the file (None: none)
    path: str  # the file ('' when none could be created)

    @property
    def text(self) -> str:
        return f'recording stopped: {self.reason}; {self.where}'


class RunFile:
    """One run's log file; see the module docstring. Methods that write never raise OSError.

    :param header: writes the records that open the file (the node's info, the rig).
    :param channel_of: describes a topic at its first message in the file.
    :param on_stop: called once, with the failure, when a write failed.
    """

    def __init__(self, output_dir: str, open_log: OpenLog, started_at: datetime, *,
                 header: Callable[[LogWriter], None], channel_of: ChannelOf,
                 on_stop: Callable[[Failure], None], flush_interval_ns: int,
                 compression: str = 'none') -> None:
        self.output_dir = output_dir
        self._open_log = open_log
        self._started_at = started_at
        self._header = header
        self._channel_of = channel_of
        self._on_stop = on_stop
        self._flush_interval_ns = flush_interval_ns
        self._compression = compression
        self.path: str | None = None
        self.writer: LogWriter | None = None
        self.closed = False
        self.failure: Failure | None = None
        self._values: Parameters = {}
        self._parameters_dirty = False
        self._last_fsync = time.monotonic()
        self._synced_count = 0
        self._inode: tuple[int, int] | None = None  # (device, inode) of the file created

    # -- writing ---------------------------------------------------------------------------
    def write(self, topic: str, t_ns: int, data: bytes) -> None:
        """Append one serialised message (log and publish time ``t_ns``, MCAP sequence 0)."""
        if self.closed:
            return
        writer = self.writer
        try:
            if writer is None:
                writer = self._open()
                if writer is None:
                    return
            if writer.channel_id(topic) is None:
                type_name, offered, type_hash = self._channel_of(topic)
                writer.add_channel(topic, type_name, offered, type_hash=type_hash)
            # MCAP sequence 0, as rosbag2 writes it.
            writer.write(topic, t_ns, data, t_ns, 0)
        except OSError as exc:
            self._stop(exc)

    def set_parameters(self, parameters: Parameters) -> None:
        """Take the run's parameters: written at the next housekeeping, and at the end."""
        self._values = parameters
        self._parameters_dirty = True

    def housekeeping(self, now: float) -> None:
        """Write changed parameters; flush and fsync every FSYNC_PERIOD_S (``now``: monotonic)."""
        writer = self.writer
        if writer is None or self.closed:
            return
        try:
            if self._parameters_dirty:
                write_parameters(writer, self._values)
                self._parameters_dirty = False
            if now - self._last_fsync >= FSYNC_PERIOD_S:
                if writer.message_count != self._synced_count:
                    writer.flush(fsync=True)
                    self._synced_count = writer.message_count
                self._last_fsync = now
                self._check_still_there()
        except OSError as exc:
            self._stop(exc)

    def _check_still_there(self) -> None:
        """Stop (a Failure) when the file is no longer at its path: writes would go nowhere.

        Removing the output directory (``rm -rf``) while recording leaves the open file
        writable but unreachable: without this the run ended "done" naming a file that is gone.
        """
        if self.path is None or self._inode is None:
            return
        try:
            info = os.stat(self.path)
            here = (info.st_dev, info.st_ino) == self._inode
        except FileNotFoundError:
            here = False
        if not here:
            path, self.path = self.path, None
            self.closed = True
            if self.writer is not None:
                self.writer.abort(self._values)  # into the unreachable file: releases it
            self.failure = Failure(
                'the log file was removed while recording (its directory deleted?)',
                f'{path} no longer exists: nothing of this run is kept', None, path)
            self._on_stop(self.failure)

    def _open(self) -> LogWriter | None:
        try:
            path, stream = self._open_log(self.output_dir, self._started_at)
        except OSError as exc:
            self._stop(exc)
            return None
        self.path = str(path)
        try:
            # The open file's own identity: a stat of the path would race with an ``rm -rf``
            # between the file's creation and this line (then nothing was ever checked).
            info = os.fstat(stream.fileno())
            self._inode = (info.st_dev, info.st_ino)
        except OSError:  # a stream without a file descriptor: nothing to check
            self._inode = None
        try:
            writer = LogWriter(stream, flush_interval_ns=self._flush_interval_ns,
                               compression=self._compression)
        except OSError as exc:  # not even the header fits: the file is removed
            stream.close()
            self._stop(exc)
            return None
        self.writer = writer
        self._header(writer)  # OSError: handled by write()
        if self._values:
            write_parameters(writer, self._values)
            self._parameters_dirty = False
        return writer

    # -- the end ---------------------------------------------------------------------------
    def close(self) -> int | None:
        """Finalise the file (parameters, summary, index); return its message count.

        None: no file (no message came, or the recording had stopped). Idempotent.
        """
        if self.closed:
            return None
        self.closed = True
        writer = self.writer
        if writer is None:
            return None
        try:
            write_parameters(writer, self._values)
            writer.close()
        except OSError as exc:
            self.closed = False
            self._stop(exc)
            return None
        return writer.message_count

    def discard(self) -> None:
        """Close and remove the file: the run never started (robot_sim refused to)."""
        if self.closed:
            return
        self.closed = True
        if self.writer is not None:
            try:
                self.writer.close()
            except OSError:
                pass  # the file goes anyway
        if self.path is not None:
            try:
                os.unlink(self.path)
            except OSError:
                pass
            self.path = None

    def _stop(self, exc: OSError) -> None:
        if self.failure is not None:
            return
        self.closed = True
        reason = exc.strerror or str(exc) or type(exc).__name__
        path = self.path
        writer = self.writer
        last_ns = writer.abort(self._values) if writer is not None else None
        if path is None:
            where = f'no log could be created in {self.output_dir}'
        elif last_ns is None:
            try:
                os.unlink(path)
                where = f'{path} removed (no message had reached it)'
            except OSError:
                where = f'{path} holds no message'
            self.path = None
        else:
            assert writer is not None  # a message reached the file
            summary = 'with its summary' if writer.complete else 'without summary'
            where = f'{path} reads to {last_ns / 1e9:.3f} s of simulated time ({summary})'
        self.failure = Failure(reason, where, last_ns, path or '')
        self._on_stop(self.failure)
