"""A log file on a disk that fills up: the recorder's and RunFile's full-disk tests."""

import errno
import os

from clot_ros.log.writer import LogFile, create_log_file


class FullDisk(LogFile):
    """A log file on a disk of ``capacity`` bytes: a write past it writes what fits, then fails.

    As on a real disk, cutting the file (truncate) gives the space back.
    """

    capacity = 0

    def write(self, data, /) -> int:
        view = memoryview(data).cast('B')
        room = self.capacity - self.tell()
        if len(view) > room:
            if room > 0:
                super().write(view[:room])
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), self.name)
        return super().write(view)


def full_disk(capacity: int):
    """Return an ``open_log`` for RecorderNode whose file fills up at ``capacity`` bytes."""
    def open_log(output_dir, when):
        path, stream = create_log_file(output_dir, when)
        stream.close()
        disk = FullDisk(str(path), 'wb')
        disk.capacity = capacity
        return path, disk
    return open_log
