"""RunFile, the recorder's file lifecycle, without ROS: name, first message, parameters, end.

The file is created at the first message and named by the start time only, so a live change of
frequency cannot make the name wrong (the parameters record holds the value); a full disk
stops the recording with a file that reads to its last whole message; a run that never
started leaves nothing; check_output_dir refuses a directory no log can go to.
"""

from datetime import datetime, timezone
import errno
import os
from pathlib import Path
import re
import shutil
import struct
import time

from full_disk import full_disk
import pytest

from clot_ros.log.reader import LogReader
from clot_ros.log.run_file import Failure, OutputDirError, RunFile, check_output_dir
from clot_ros.log.writer import create_log_file

START = datetime(2026, 12, 12, 17, 15, 0, tzinfo=timezone.utc)
TOPIC = '/magnets/frequency_hz'
FLOAT64_CDR = b'\x00\x01\x00\x00' + struct.pack('<d', 35.0)  # CDR header (little endian)


def _run_file(tmp_path: Path, open_log=create_log_file, stops: list | None = None) -> RunFile:
    return RunFile(str(tmp_path), open_log, START,
                   header=lambda writer: writer.add_metadata('clot_ros', {'k': 'v'}),
                   channel_of=lambda name: ('std_msgs/msg/Float64', (), None),
                   on_stop=(stops.append if stops is not None else lambda failure: None),
                   flush_interval_ns=500_000_000)


def test_named_by_time_at_the_first_message_with_the_last_parameters(tmp_path):
    run = _run_file(tmp_path)
    run.set_parameters({'/magnet_driver': {'frequency_hz': 35.0}})
    run.housekeeping(0.0)
    assert run.path is None and list(tmp_path.iterdir()) == []  # no message, no file
    run.write(TOPIC, 0, FLOAT64_CDR)
    assert run.path == str(tmp_path / '20261212T171500Z.mcap')
    run.set_parameters({'/magnet_driver': {'frequency_hz': 40.0}})  # changed live
    run.housekeeping(10.0)
    run.write(TOPIC, 20_000_000, FLOAT64_CDR)
    assert run.close() == 2
    assert run.close() is None  # idempotent
    reader = LogReader(run.path)
    assert [m.log_time_ns for m in reader.messages([TOPIC])] == [0, 20_000_000]
    assert reader.parameters()['/magnet_driver']['frequency_hz'] == 40.0
    assert reader.info()['k'] == 'v'
    # A second run started in the same second never takes the first one's file.
    second = _run_file(tmp_path)
    second.write(TOPIC, 0, FLOAT64_CDR)
    assert re.fullmatch(r'20261212T171500Z_1\.mcap', Path(second.path).name)
    second.close()


def test_a_run_without_messages_leaves_no_file_and_discard_removes_one(tmp_path):
    assert _run_file(tmp_path).close() is None
    discarded = _run_file(tmp_path)
    discarded.write(TOPIC, 0, FLOAT64_CDR)
    discarded.discard()
    assert discarded.path is None and list(tmp_path.iterdir()) == []


def test_a_full_disk_stops_the_recording_once_and_keeps_what_reached_it(tmp_path):
    stops: list[Failure] = []
    run = _run_file(tmp_path, full_disk(6000), stops)
    t_ns = 0
    while run.failure is None:
        run.write(TOPIC, t_ns, FLOAT64_CDR)
        t_ns += 20_000_000
        run.housekeeping(t_ns / 1e9)  # fsync each second: chunks reach the file
    assert len(stops) == 1 and stops[0] is run.failure
    assert run.failure.reason == os.strerror(errno.ENOSPC)
    assert run.closed and run.close() is None
    run.write(TOPIC, t_ns, FLOAT64_CDR)  # after the stop: nothing, no second failure
    assert len(stops) == 1
    if run.failure.written_until_ns is None:  # nothing reached the disk: no file
        assert run.path is None and 'removed' in run.failure.where
    else:
        times = [m.log_time_ns for m in LogReader(run.path).messages([TOPIC])]
        assert max(times) == run.failure.written_until_ns
        assert run.failure.where.startswith(f'{run.path} reads to ')


def test_a_disk_without_room_for_the_header_leaves_no_file(tmp_path):
    stops: list[Failure] = []
    run = _run_file(tmp_path, full_disk(4), stops)
    run.write(TOPIC, 0, FLOAT64_CDR)
    assert len(stops) == 1 and run.path is None and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize('removed', ['at_once', 'later'])
def test_a_log_whose_directory_is_removed_stops_the_recording(tmp_path, removed):
    """``rm -rf`` of the output directory: at the next housekeeping, whenever it came.

    'at_once': between the file's creation and the recorder's first look at it (a clean-clone
    run once removed it there, and the recording went on for its whole duration).
    """
    out = tmp_path / 'runs'

    def create_then_remove(output_dir, when):
        path, stream = create_log_file(output_dir, when)
        shutil.rmtree(out)
        return path, stream

    stops: list[Failure] = []
    run = RunFile(str(out), create_then_remove if removed == 'at_once' else create_log_file,
                  START, header=lambda writer: None,
                  channel_of=lambda name: ('std_msgs/msg/Float64', (), None),
                  on_stop=stops.append, flush_interval_ns=500_000_000)
    run.write(TOPIC, 0, FLOAT64_CDR)
    path = run.path
    assert path is not None and not stops
    if removed == 'later':
        shutil.rmtree(out)
    run.housekeeping(time.monotonic() + 10.0)
    assert len(stops) == 1 and stops[0] is run.failure
    assert 'removed while recording' in run.failure.reason and run.failure.path == path
    assert run.closed and run.path is None


def test_check_output_dir(tmp_path):
    check_output_dir(str(tmp_path / 'new'))  # created
    assert (tmp_path / 'new').is_dir()
    with pytest.raises(OutputDirError, match='no space to record') as raised:
        check_output_dir(str(tmp_path), min_free_bytes=1 << 62)
    assert raised.value.no_space
    (tmp_path / 'file').write_text('')
    with pytest.raises(OutputDirError) as raised:
        check_output_dir(str(tmp_path / 'file' / 'below'))
    assert not raised.value.no_space
