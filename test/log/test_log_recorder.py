"""Recorder in-process with a rig at full speed: nothing dropped, real readers open the file."""

from pathlib import Path
import re

from fake_rig import DT_NS, IMAGE_EVERY, STREAMS, make_context, record_rig
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import pytest
import rclpy
from rclpy.parameter import Parameter
from ros_domains import reserve_domain
from rosbags.highlevel import AnyReader

from clot_ros.log import msgdefs, qos_yaml
from clot_ros.log.reader import LogReader
from clot_ros.nodes.recorder_node import RecorderNode

pytestmark = pytest.mark.ros
DOMAIN_ID = reserve_domain()
STEPS = 3000  # 30 s of simulated time
BURST = 50  # steps per timer callback: a rig running as fast as it can


@pytest.fixture(scope='module')
def recorded(tmp_path_factory):
    return record_rig(tmp_path_factory.mktemp('runs'), DOMAIN_ID, steps=STEPS, burst=BURST)


def test_nothing_dropped_at_full_speed(recorded):
    path, expected, counts = recorded
    # /diagnostics also holds the recorder's own status messages
    assert {t: n for t, n in counts.items() if n and t != '/diagnostics'} == \
        {t: n for t, n in expected.items() if t != '/diagnostics'}
    assert re.fullmatch(r'\d{8}T\d{6}Z\.mcap', Path(path).name)  # named by time only
    seen: dict[str, list] = {}
    with open(path, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert reader.get_header().profile == 'ros2'
        for _, channel, message, msg in reader.iter_decoded_messages(log_time_order=False):
            seen.setdefault(channel.topic, []).append((message.log_time, msg))
    assert {t: len(v) for t, v in seen.items()} == {t: counts[t] for t in seen}
    assert set(seen) == set(expected)
    assert summary.statistics.message_count == sum(counts.values())
    rig_diagnostics = [m for _, m in seen['/diagnostics'] if m.status[0].name == 'robot_sim']
    assert [int(m.status[0].values[0].value) for m in rig_diagnostics] == \
        list(range(0, STEPS, 100))
    # sequence checks: every step of every stream, in order, none twice
    steps = sorted(seen['/robot/pose'], key=lambda x: x[0])
    assert [int(m.pose.position.x) for _, m in steps] == list(range(STEPS))
    assert [int(m.data) for _, m in seen['/magnets/frequency_hz']] == list(range(STEPS))
    images = [int.from_bytes(bytes(m.data[:4]), 'little') for _, m in seen['/camera/image_raw']]
    assert images == list(range(0, STEPS, IMAGE_EVERY))
    # log time = simulated time: the stamp for stamped messages, /clock for the others
    assert all(t == k * DT_NS for k, (t, _) in enumerate(steps))
    clock = [t for t, _ in seen['/clock']]
    assert clock == [k * DT_NS for k in range(STEPS)]
    lag = [abs(t - int(m.data) * DT_NS) for t, m in seen['/magnets/frequency_hz']]
    assert max(lag) <= BURST * DT_NS


def test_schemas_and_channel_metadata_are_rosbag2s(recorded):
    path = recorded[0]
    with open(path, 'rb') as f:
        summary = make_reader(f).get_summary()
    for channel in summary.channels.values():
        schema = summary.schemas[channel.schema_id]
        assert channel.message_encoding == 'cdr'
        assert schema.encoding == 'ros2msg'
        assert schema.data.decode() == msgdefs.full_definition(schema.name)
        assert channel.metadata['topic_type_hash'] == msgdefs.type_hash(schema.name)
        profiles = qos_yaml.parse_profiles(channel.metadata['offered_qos_profiles'])
        assert profiles and all(p['reliability'] == 'reliable' for p in profiles)
    latched = [c for c in summary.channels.values() if c.topic == '/rig/markers'][0]
    assert 'durability: transient_local' in latched.metadata['offered_qos_profiles']


def test_rosbags_reads_everything_and_agrees_on_type_hashes(recorded):
    path, _, expected = recorded
    expected = {t: n for t, n in expected.items() if n}
    with AnyReader([Path(path)]) as reader:
        counts: dict[str, int] = {}
        for connection, _, raw in reader.messages():
            reader.deserialize(raw, connection.msgtype)
            counts[connection.topic] = counts.get(connection.topic, 0) + 1
        for connection in reader.connections:
            # rosbags rebuilds the type from the stored definition and hashes it itself
            assert reader.typestore.hash_rihs01(connection.msgtype) == \
                msgdefs.type_hash(connection.msgtype)
    assert counts == expected


def test_parameters_and_version_are_in_the_file(recorded):
    log = LogReader(recorded[0])
    summary = log.scan()
    assert summary['complete'] is True
    params = summary['parameters']
    assert params['/magnet_driver']['frequency_hz'] == 35.0
    assert params['/magnet_driver']['magnet_distance_m'] == 0.065
    assert params['/syringe_pump']['flow_rate_ml_per_h'] == 10.0
    assert params['/syringe_pump']['agent'] == 'saline'
    assert params['/robot_sim']['seed'] == 7
    assert params['/robot_sim']['duration_s'] == 0.0
    assert params['/recorder']['output_dir']
    assert log.info()['version']
    assert summary['duration_s'] == pytest.approx((STEPS - 1) * DT_NS / 1e9)


def test_a_second_recorder_never_overwrites(tmp_path):
    first = record_rig(tmp_path, DOMAIN_ID, steps=20, burst=5)[0]
    second = record_rig(tmp_path, DOMAIN_ID, steps=20, burst=5)[0]
    assert first != second
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        [Path(first).name, Path(second).name])
    assert len(STREAMS) > 0


def test_nothing_dropped_under_the_single_threaded_executor(tmp_path):
    # rclpy's wait-set executor hands one message per subscription per wait: the recorder
    # drains its queues so that a bursting rig in the same executor overflows nothing.
    path, expected, counts = record_rig(tmp_path, DOMAIN_ID, steps=2000, burst=100,
                                        executor='single')
    assert {t: n for t, n in counts.items() if n and t != '/diagnostics'} == \
        {t: n for t, n in expected.items() if t != '/diagnostics'}
    poses = list(LogReader(path).messages(topics={'/robot/pose'}))
    assert [m.log_time_ns for m in poses] == [k * DT_NS for k in range(2000)]


def test_an_unwritable_output_dir_fails_at_start(tmp_path):
    blocker = tmp_path / 'a_file'
    blocker.write_text('')
    context = make_context(DOMAIN_ID)
    try:
        with pytest.raises(ValueError, match='output_dir'):
            RecorderNode(context=context, parameter_overrides=[
                Parameter('output_dir', value=str(blocker / 'runs'))])
    finally:
        rclpy.try_shutdown(context=context)


def test_a_run_stopped_before_any_message_leaves_no_log(tmp_path):
    """Ctrl-C during start-up: nothing was recorded, so no 0-message file looks like a run."""
    context = make_context(DOMAIN_ID)
    try:
        recorder = RecorderNode(context=context, parameter_overrides=[
            Parameter('output_dir', value=str(tmp_path))])
        recorder.close()
        assert recorder.log_path is None
        recorder.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
    assert list(tmp_path.iterdir()) == []
