"""The official Foxglove WebSocket client (npm ``@foxglove/ws-protocol``, Node.js) on sim_node.

The client (test/js/foxglove_client.cjs) offers both subprotocols (the SDK's server speaks
``foxglove.sdk.v1``), subscribes to ``/clock``, ``/robot/pose``, ``/camera/image_raw`` and
``/clot/volume_mm3``, decodes the CDR payloads with ``@foxglove/rosmsg2-serialization`` from
the advertised ``ros2msg`` schemas, and then misbehaves (garbage, an unknown channel, an
out-of-range flow, a drop without a close handshake). What it decoded is checked against the
recorder's MCAP of the same run (the project's reader, rclpy's deserialiser). The pinned npm
packages (test/js/package.json, package-lock.json) are installed with ``npm ci`` into
``.cache/foxglove-js`` on first use; without node and npm the test is skipped, saying so.
"""

import filecmp
import json
from pathlib import Path
import shutil
import subprocess

from diagnostic_msgs.msg import DiagnosticStatus
from foxglove_procs import with_serving_sim_node
import node_procs as procs
import pytest
from rclpy.serialization import deserialize_message
from ros_domains import reserve_domain

from clot_ros.log import msgdefs
from clot_ros.log.reader import LogReader
from clot_ros.nodes.foxglove_bridge_node import STATUS_NAME
from clot_ros.ros import topics

pytestmark = [pytest.mark.ros, pytest.mark.slow]

DOMAIN = reserve_domain()
JS_DIR = Path(__file__).resolve().parents[1] / 'js'
CACHE = procs.ROOT / '.cache' / 'foxglove-js'
WATCHED = (topics.CLOCK, topics.ROBOT_POSE, topics.CAMERA_IMAGE, topics.CLOT_VOLUME)
SECONDS = 6.0  # of subscription, at real_time_factor 1
NS = 1_000_000_000


def _npm_client() -> Path:
    """Return the cached node_modules of the pinned client, installing it on first use."""
    node, npm = shutil.which('node'), shutil.which('npm')
    if node is None or npm is None:
        pytest.skip('the official Foxglove client test needs Node.js and npm (not on PATH)')
    lock = JS_DIR / 'package-lock.json'
    modules = CACHE / 'node_modules'
    cached_lock = CACHE / 'package-lock.json'
    if modules.is_dir() and cached_lock.exists() and filecmp.cmp(lock, cached_lock,
                                                                 shallow=False):
        return modules
    staging = CACHE.with_name(CACHE.name + '.installing')
    shutil.rmtree(staging, ignore_errors=True)
    staging.mkdir(parents=True)
    for name in ('package.json', 'package-lock.json'):
        shutil.copy(JS_DIR / name, staging / name)
    result = subprocess.run([npm, 'ci', '--no-audit', '--no-fund', '--loglevel=error'],
                            cwd=staging, capture_output=True, text=True, timeout=600)
    if result.returncode != 0:
        lines = (result.stderr or result.stdout).strip().splitlines()
        pytest.skip(f'npm ci of the pinned Foxglove client failed (offline?): '
                    f'{lines[-1] if lines else result.returncode}')
    shutil.rmtree(CACHE, ignore_errors=True)
    staging.rename(CACHE)
    return modules


def _log_messages(log_path: Path) -> dict[str, list]:
    """Return topic -> [(log time ns, decoded message)] of the recorder's MCAP."""
    out: dict[str, list] = {name: [] for name in (*WATCHED, topics.DIAGNOSTICS,
                                                 topics.PUMP_CMD_FLOW_RATE)}
    classes = {name: msgdefs.message_class(topics.RIG_TOPIC_TYPES[name]) for name in out}
    for msg in LogReader(log_path).messages(topics=set(out)):
        name = msg.channel.topic
        out[name].append((msg.log_time_ns, deserialize_message(msg.data, classes[name])))
    return out


def _stamp_ns(stamp) -> int:
    return stamp.sec * NS + stamp.nanosec


def test_official_npm_client_matches_the_recorders_log(tmp_path):
    modules = _npm_client()
    out_json = tmp_path / 'client.json'

    def session(port: int) -> None:
        client = subprocess.run(
            ['node', str(JS_DIR / 'foxglove_client.cjs'), f'ws://127.0.0.1:{port}',
             str(SECONDS), str(out_json), *WATCHED],
            env={**procs.env(DOMAIN), 'NODE_PATH': str(modules)}, capture_output=True,
            text=True, timeout=120)
        assert client.returncode == 0, client.stderr[-3000:]
        # the bridge reports the drop when its timer next runs: let it before the rig stops
        # (under two suites at once the Ctrl-C came first and the warning was never logged)
        assert procs.wait_for_text(tmp_path / 'stderr.txt', 'Connection reset', 30.0), (
            (tmp_path / 'stderr.txt').read_text()[-3000:])

    code, _, err = with_serving_sim_node(tmp_path, DOMAIN, 1.0, session,
                                         ('foxglove_client_control:=true',))
    assert code == 0, err[-3000:]
    got = json.loads(out_json.read_text())
    assert got['subprotocol'] == 'foxglove.sdk.v1'
    for name in WATCHED:
        channel = got['channels'][name]
        assert channel == {'schemaName': topics.RIG_TOPIC_TYPES[name],
                           'schemaEncoding': 'ros2msg', 'encoding': 'cdr'}
    logs = sorted(tmp_path.rglob('*.mcap'))
    assert len(logs) == 1, logs
    log = _log_messages(logs[0])

    # /clock: every tick of the received span, in order, as logged (reliable, below the
    # queue limit: nothing dropped); the log time is the clock itself.
    received = [int(m['stamp_ns']) for m in got['messages'][topics.CLOCK]]
    assert all(int(m['log_ns']) == int(m['stamp_ns']) for m in got['messages'][topics.CLOCK])
    logged = [_stamp_ns(m.clock) for _, m in log[topics.CLOCK]]
    assert len(received) >= 50, len(received)
    start = logged.index(received[0])
    assert received == logged[start:start + len(received)]
    # /robot/pose: same stamps, frame and positions as logged, none missing in the span.
    logged_poses = {_stamp_ns(m.header.stamp): m for _, m in log[topics.ROBOT_POSE]}
    poses = got['messages'][topics.ROBOT_POSE]
    assert len(poses) >= 10
    for pose in poses:
        msg = logged_poses[int(pose['stamp_ns'])]
        assert int(pose['log_ns']) == int(pose['stamp_ns'])
        assert pose['frame_id'] == msg.header.frame_id == topics.FRAME_ID
        assert pose['position'] == [msg.pose.position.x, msg.pose.position.y,
                                    msg.pose.position.z]
    span = [s for s in sorted(logged_poses)
            if int(poses[0]['stamp_ns']) <= s <= int(poses[-1]['stamp_ns'])]
    assert [int(p['stamp_ns']) for p in poses] == span
    # /camera/image_raw: the same frames, byte for byte (checksum), as logged.
    logged_images = {_stamp_ns(m.header.stamp): m for _, m in log[topics.CAMERA_IMAGE]}
    images = got['messages'][topics.CAMERA_IMAGE]
    assert images
    for image in images:
        msg = logged_images[int(image['stamp_ns'])]
        assert (image['width'], image['height'], image['encoding'], image['bytes']) == (
            msg.width, msg.height, msg.encoding, len(msg.data))
        assert image['checksum'] == sum(bytes(msg.data)) % 2 ** 32
    # /clot/volume_mm3 (no header): a run of consecutive logged values; its log time the
    # bridge's simulated clock, within a tick or two of the recorder's.
    volumes = [m['data'] for m in got['messages'][topics.CLOT_VOLUME]]
    logged_volumes = [m.data for _, m in log[topics.CLOT_VOLUME]]
    assert len(volumes) >= 5
    starts = [i for i in range(len(logged_volumes))
              if logged_volumes[i:i + len(volumes)] == volumes]  # values repeat at rest
    assert starts, (volumes[:5], len(logged_volumes))
    first = starts[-1]
    for message, (log_ns, _) in zip(got['messages'][topics.CLOT_VOLUME],
                                    log[topics.CLOT_VOLUME][first:], strict=False):
        assert abs(int(message['log_ns']) - log_ns) <= 100_000_000
    # Rates: the client saw the rig's rates (per simulated second) in its span.
    span_s = (received[-1] - received[0]) / NS
    assert span_s > 1.0
    assert abs(len(received) / span_s - len(logged) / ((logged[-1] - logged[0]) / NS)) < 5
    # Server time: simulated time, within the span of /clock.
    times = [int(t) for t in got['server_times']]
    assert times and logged[0] <= min(times) and max(times) <= logged[-1]
    # Each misbehaviour: the rig ran on (exit 0 above) and one WARN line on /diagnostics.
    warnings = [s.message for _, a in log[topics.DIAGNOSTICS] for s in a.status
                if s.name == STATUS_NAME and s.level == DiagnosticStatus.WARN]
    # The drop is read as an EOF without a close frame or, when the client's socket still held
    # unread data as it was destroyed (the kernel then answers with a TCP reset: seen under
    # load), as a reset by peer: one of the two, once.
    for what in (('Invalid message',), ('unknown channel: 987654',),
                 ('flow_rate_ml_per_h = 1000000000.0 is out of range',),
                 ('Connection reset without closing handshake', 'Connection reset by peer')):
        assert len([m for m in warnings if any(w in m for w in what)]) == 1, (what, warnings)
    # The good command went through to the pump.
    assert [m.data for _, m in log[topics.PUMP_CMD_FLOW_RATE]] == [12.5]
