"""foxglove_bridge on real DDS with a real Foxglove WebSocket client (the websockets library).

The client speaks the documented protocol (subprotocol ``foxglove.sdk.v1``: JSON ``subscribe``
/ ``advertise`` ops, binary message data frames: opcode 0x01, u32 subscription id, u64 log
time ns, payload) and decodes the CDR payloads with mcap_ros2's decoder built from the
advertised ``ros2msg`` schema.
"""

import asyncio
import json
import struct
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from foxglove_procs import with_serving_sim_node
from geometry_msgs.msg import PoseStamped
from mcap_ros2._dynamic import generate_dynamic
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from ros_domains import reserve_domain
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image
from std_msgs.msg import Float64
import websockets

from clot_ros.log import msgdefs
from clot_ros.nodes.foxglove_bridge_node import STATUS_NAME, FoxgloveBridgeNode
from clot_ros.ros import qos, topics
from clot_ros.ros.messages import time_msg

pytestmark = pytest.mark.ros

DOMAIN = reserve_domain()
SUBPROTOCOL = 'foxglove.sdk.v1'
OP_MESSAGE_DATA = 0x01
OP_CLIENT_MESSAGE_DATA = 0x01
OP_TIME = 0x02
WATCHED = (topics.CLOCK, topics.ROBOT_POSE, topics.CAMERA_IMAGE, topics.CLOT_VOLUME)


def _bridge_rig(rig_factory):
    rig = rig_factory(DOMAIN)
    bridge = rig.add(FoxgloveBridgeNode(context=rig.context, parameter_overrides=[
        Parameter('foxglove_port', value=0), Parameter('foxglove_client_control', value=True)]))
    fake = rig.add(Node('fake_rig', context=rig.context))
    pubs = {
        topics.CLOCK: fake.create_publisher(Clock, topics.CLOCK, qos.RELIABLE_QOS),
        topics.ROBOT_POSE: fake.create_publisher(PoseStamped, topics.ROBOT_POSE, qos.STATE_QOS),
        topics.CAMERA_IMAGE: fake.create_publisher(Image, topics.CAMERA_IMAGE,
                                                   qos.RELIABLE_QOS),
        topics.CLOT_VOLUME: fake.create_publisher(Float64, topics.CLOT_VOLUME, qos.STATE_QOS),
    }
    seen = {'diagnostics': [], 'commands': [], 'frequency_commands': []}
    fake.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, seen['diagnostics'].append,
                             qos.RELIABLE_QOS)
    fake.create_subscription(Float64, topics.PUMP_CMD_FLOW_RATE,
                             lambda m: seen['commands'].append(m.data), qos.RELIABLE_QOS)
    fake.create_subscription(Float64, topics.MAGNETS_CMD_FREQUENCY,
                             lambda m: seen['frequency_commands'].append(m.data),
                             qos.RELIABLE_QOS)
    rig.spin_in_background()
    return rig, bridge, fake, pubs, seen


def _publish_all(pubs, k: int) -> None:
    """Publish message ``k`` of each watched topic (stamp k * 20 ms + 5 ns)."""
    t_ns = k * 20_000_000 + 5
    clock = Clock()
    clock.clock = time_msg(t_ns)
    pubs[topics.CLOCK].publish(clock)
    pose = PoseStamped()
    pose.header.stamp = time_msg(t_ns)
    pose.header.frame_id = topics.FRAME_ID
    pose.pose.position.x = 0.001 * k
    pose.pose.orientation.w = 1.0
    pubs[topics.ROBOT_POSE].publish(pose)
    image = Image(height=2, width=3, encoding='mono8', step=3, data=bytes(range(k, k + 6)))
    image.header.stamp = time_msg(t_ns)
    image.header.frame_id = topics.CAMERA_SIDE_OPTICAL_FRAME
    pubs[topics.CAMERA_IMAGE].publish(image)
    pubs[topics.CLOT_VOLUME].publish(Float64(data=90.0 + k))


async def _recv_json(ws, op: str, timeout_s: float = 5.0) -> dict:
    end = time.monotonic() + timeout_s
    while True:
        frame = await asyncio.wait_for(ws.recv(), max(0.01, end - time.monotonic()))
        if isinstance(frame, str):
            msg = json.loads(frame)
            if msg.get('op') == op:
                return msg


async def _client_session(port: int, pubs, bridge) -> dict:
    """Subscribe to WATCHED, publish until each arrived twice; return what was decoded."""
    async with websockets.connect(f'ws://127.0.0.1:{port}', subprotocols=[SUBPROTOCOL],
                                  max_size=None) as ws:
        assert ws.subprotocol == SUBPROTOCOL
        info = await _recv_json(ws, 'serverInfo')
        assert 'clientPublish' in info['capabilities'] and 'time' in info['capabilities']
        channels = {}
        while set(WATCHED) - set(channels):
            adv = await _recv_json(ws, 'advertise')
            channels.update({c['topic']: c for c in adv['channels']})
        for name, channel in channels.items():
            type_name = (topics.RIG_TOPIC_TYPES.get(name)
                         or {topics.CAMERA_TOP_IMAGE: 'sensor_msgs/msg/Image',
                             topics.CAMERA_TOP_INFO: 'sensor_msgs/msg/CameraInfo',
                             topics.MAGNETS_CMD_FREQUENCY: 'std_msgs/msg/Float64'}[name])
            assert channel['schemaName'] == type_name
            assert channel['schemaEncoding'] == 'ros2msg' and channel['encoding'] == 'cdr'
            assert channel['schema'] == msgdefs.full_definition(type_name)
        assert not bridge.subscribed_topics()  # nothing subscribed before a client asks
        subs = {sub_id: channels[name] for sub_id, name in enumerate(WATCHED, start=1)}
        await ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
            {'id': sub_id, 'channelId': c['id']} for sub_id, c in subs.items()]}))
        # Garbage and an unknown channel: refused, the session goes on.
        await ws.send('{not json')
        await ws.send(b'\x7f garbage')
        await ws.send(json.dumps({'op': 'subscribe',
                                  'subscriptions': [{'id': 99, 'channelId': 987654}]}))
        decoders = {sub_id: generate_dynamic(c['schemaName'], c['schema'])[c['schemaName']]
                    for sub_id, c in subs.items()}
        got: dict[str, list] = {name: [] for name in WATCHED}
        server_times = []
        k = 0
        end = time.monotonic() + 15.0
        while ((min(len(v) for v in got.values()) < 2 or not server_times)
               and time.monotonic() < end):
            k += 1
            _publish_all(pubs, k)
            deadline = time.monotonic() + 0.1
            while time.monotonic() < deadline:
                try:
                    frame = await asyncio.wait_for(ws.recv(), 0.05)
                except asyncio.TimeoutError:
                    continue
                if isinstance(frame, str) or not frame:
                    continue
                if frame[0] == OP_TIME:
                    server_times.append(struct.unpack_from('<Q', frame, 1)[0])
                elif frame[0] == OP_MESSAGE_DATA:
                    sub_id, log_ns = struct.unpack_from('<IQ', frame, 1)
                    name = subs[sub_id]['topic']
                    got[name].append((log_ns, decoders[sub_id](frame[13:])))
        assert bridge.subscribed_topics() == sorted(WATCHED)
        # A client publishing: a good flow, garbage, an out-of-range flow, another topic.
        await ws.send(json.dumps({'op': 'advertise', 'channels': [
            {'id': 1, 'topic': topics.PUMP_CMD_FLOW_RATE, 'encoding': 'json',
             'schemaName': 'std_msgs/msg/Float64'},
            {'id': 2, 'topic': topics.MAGNETS_FREQUENCY, 'encoding': 'json',
             'schemaName': 'std_msgs/msg/Float64'},
            {'id': 3, 'topic': topics.MAGNETS_CMD_FREQUENCY, 'encoding': 'cdr',
             'schemaName': 'std_msgs/msg/Float64'}]}))
        for payload in (b'{"data": 12.5}', b'garbage', b'{"data": 1e9}'):
            await ws.send(struct.pack('<BI', OP_CLIENT_MESSAGE_DATA, 1) + payload)
        await ws.send(struct.pack('<BI', OP_CLIENT_MESSAGE_DATA, 2) + b'{"data": 40.0}')
        for hz in (-42.5, 250.0):  # CDR std_msgs/Float64; the driver's range is +-100 Hz
            await ws.send(struct.pack('<BI', OP_CLIENT_MESSAGE_DATA, 3)
                          + b'\x00\x01\x00\x00' + struct.pack('<d', hz))
        await asyncio.sleep(0.5)
    return {'got': got, 'server_times': server_times, 'k': k}


def _wait(condition, timeout_s: float) -> bool:
    """Poll ``condition`` until it holds or ``timeout_s`` passed (something else spins)."""
    end = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > end:
            return False
        time.sleep(0.02)
    return True


def test_bridge_serves_rig_topics_to_a_real_client(rig_factory):
    rig, bridge, fake, pubs, seen = _bridge_rig(rig_factory)
    assert bridge.port and bridge.port > 0
    result = asyncio.run(_client_session(bridge.port, pubs, bridge))
    got = result['got']
    # Server time: the bridge's simulated clock (the latest /clock), never the wall clock.
    assert result['server_times'] and all(t % 20_000_000 in (0, 5)
                                          for t in result['server_times'])
    for name in WATCHED:
        assert len(got[name]) >= 2, f'{name}: {len(got[name])} messages'
    for log_ns, msg in got[topics.CLOCK]:
        assert log_ns == msg.clock.sec * 1_000_000_000 + msg.clock.nanosec
        assert (log_ns - 5) % 20_000_000 == 0
    for log_ns, msg in got[topics.ROBOT_POSE]:
        k = (log_ns - 5) // 20_000_000
        assert log_ns == msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        assert msg.header.frame_id == topics.FRAME_ID
        assert msg.pose.position.x == pytest.approx(0.001 * k)
        assert msg.pose.orientation.w == 1.0
    for log_ns, msg in got[topics.CAMERA_IMAGE]:
        k = (log_ns - 5) // 20_000_000
        assert (msg.height, msg.width, msg.encoding) == (2, 3, 'mono8')
        assert bytes(msg.data) == bytes(range(k, k + 6))
    for log_ns, msg in got[topics.CLOT_VOLUME]:
        # No header: the log time is the latest /clock of the bridge's (simulated) clock.
        k = round(msg.data - 90.0)
        assert msg.data == 90.0 + k
        assert (log_ns - 5) % 20_000_000 == 0 and abs((log_ns - 5) // 20_000_000 - k) <= 1
    # Once the client is gone nothing stays subscribed; the good command went through.
    # (the executor spins in its background thread: wait, do not spin it here too)
    assert _wait(lambda: not bridge.subscribed_topics() and seen['commands']
                 and seen['frequency_commands'], 5.0)
    assert seen['commands'] == [12.5]
    assert seen['frequency_commands'] == [-42.5]
    statuses = [s for a in seen['diagnostics'] for s in a.status if s.name == STATUS_NAME]
    refused = [s.message for s in statuses if s.level == DiagnosticStatus.WARN]
    assert any('not JSON' in m for m in refused), refused
    assert any('out of range' in m for m in refused), refused
    assert any(topics.MAGNETS_FREQUENCY in m for m in refused), refused
    assert any('frequency_hz = 250' in m for m in refused), refused
    assert bridge.server is not None  # still serving
    assert bridge.context.ok()


def test_bridge_is_off_by_default(rig_factory):
    rig = rig_factory(DOMAIN)
    bridge = rig.add(FoxgloveBridgeNode(context=rig.context))
    assert bridge.server is None and bridge.port is None
    assert not list(bridge.subscriptions) and not list(bridge.timers)
    assert [p.topic_name for p in bridge.publishers] == ['/parameter_events']
    assert not bridge.get_parameter('use_sim_time').value  # its clock drives nothing


async def _sim_session(port: int) -> dict:
    """Subscribe to WATCHED on a running sim_node; return one decoded message per topic."""
    async with websockets.connect(f'ws://127.0.0.1:{port}', subprotocols=[SUBPROTOCOL],
                                  max_size=None) as ws:
        channels: dict = {}
        while set(WATCHED) - set(channels):
            adv = await _recv_json(ws, 'advertise')
            channels.update({c['topic']: c for c in adv['channels']})
        subs = {sub_id: channels[name] for sub_id, name in enumerate(WATCHED, start=1)}
        decoders = {sub_id: generate_dynamic(c['schemaName'], c['schema'])[c['schemaName']]
                    for sub_id, c in subs.items()}
        await ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
            {'id': sub_id, 'channelId': c['id']} for sub_id, c in subs.items()]}))
        await ws.send('garbage')
        got: dict = {}
        end = time.monotonic() + 20.0
        while set(WATCHED) - set(got) and time.monotonic() < end:
            frame = await asyncio.wait_for(ws.recv(), 10.0)
            if isinstance(frame, bytes) and frame[0] == OP_MESSAGE_DATA:
                sub_id, log_ns = struct.unpack_from('<IQ', frame, 1)
                got.setdefault(subs[sub_id]['topic'], (log_ns, decoders[sub_id](frame[13:])))
        return got


def test_sim_node_serves_a_real_client_when_asked(tmp_path):
    # garbage from the client: the rig runs on (checked by with_serving_sim_node)
    code, got, err = with_serving_sim_node(tmp_path, DOMAIN, 2.0,
                                           lambda port: asyncio.run(_sim_session(port)))
    assert code == 0, err[-3000:]
    assert set(got) == set(WATCHED), got.keys()
    log_ns, clock = got[topics.CLOCK]
    assert log_ns == clock.clock.sec * 1_000_000_000 + clock.clock.nanosec
    assert log_ns % 20_000_000 == 0 and log_ns < 600 * 1_000_000_000  # simulated time
    log_ns, pose = got[topics.ROBOT_POSE]
    assert log_ns == pose.header.stamp.sec * 1_000_000_000 + pose.header.stamp.nanosec
    assert pose.header.frame_id == topics.FRAME_ID
    log_ns, image = got[topics.CAMERA_IMAGE]
    assert log_ns == image.header.stamp.sec * 1_000_000_000 + image.header.stamp.nanosec
    assert image.width > 0 and image.height > 0 and len(image.data) > 0
    log_ns, volume = got[topics.CLOT_VOLUME]
    assert 80.0 < volume.data < 110.0 and log_ns < 600 * 1_000_000_000
