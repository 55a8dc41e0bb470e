"""A slow Foxglove client on real DDS: it loses messages, nothing waits for it, it is named.

It loses its oldest messages, the rig and the other clients do not wait for it, and
``/diagnostics`` names it.

The slow client is a real websockets client that subscribes to the camera image and then stops
reading (its socket's receive buffer kept small, so the server's outbox fills soon); a second
client reads ``/clock`` all along.
"""

import asyncio
import json
import socket
import struct
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from ros_domains import reserve_domain
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image
import websockets

from clot_ros.nodes.foxglove_bridge_node import CLIENTS_STATUS_NAME, FoxgloveBridgeNode
from clot_ros.ros import qos, topics
from clot_ros.ros.messages import time_msg

pytestmark = pytest.mark.ros

DOMAIN = reserve_domain()
SUBPROTOCOL = 'foxglove.sdk.v1'
QUEUE_LIMIT = 8
IMAGE_BYTES = 200_000
MAX_IMAGES = 600  # 120 MB: far more than any socket buffers hold
AFTER_DROPS = 20  # /clock messages published once the slow client drops


async def _connect(server_port: int, topic: str, rcvbuf: int | None = None):
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    if rcvbuf is not None:  # before connecting: a small window, no autotuning
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, rcvbuf)
    sock.connect(('127.0.0.1', server_port))
    sock.setblocking(False)
    ws = await websockets.connect(f'ws://127.0.0.1:{server_port}', sock=sock,
                                  subprotocols=[SUBPROTOCOL], max_size=None, max_queue=1)
    while True:
        msg = json.loads(await asyncio.wait_for(ws.recv(), 30.0))
        if msg['op'] == 'advertise' and any(c['topic'] == topic for c in msg['channels']):
            channel = next(c for c in msg['channels'] if c['topic'] == topic)
            break
    await ws.send(json.dumps({'op': 'subscribe',
                              'subscriptions': [{'id': 1, 'channelId': channel['id']}]}))
    host, port = sock.getsockname()[:2]
    return ws, f'{host}:{port}'


def _clients_statuses(diagnostics: list) -> list:
    return [s for a in diagnostics for s in a.status if s.name == CLIENTS_STATUS_NAME]


async def _session(port: int, fake: Node, bridge: FoxgloveBridgeNode, diagnostics: list):
    clock_pub = fake.create_publisher(Clock, topics.CLOCK, qos.RELIABLE_QOS)
    image_pub = fake.create_publisher(Image, topics.CAMERA_IMAGE, qos.RELIABLE_QOS)
    fast, _ = await _connect(port, topics.CLOCK)
    slow, slow_address = await _connect(port, topics.CAMERA_IMAGE, rcvbuf=4096)
    end = time.monotonic() + 30.0
    while set(bridge.subscribed_topics()) != {topics.CLOCK, topics.CAMERA_IMAGE}:
        assert time.monotonic() < end, bridge.subscribed_topics()
        await asyncio.sleep(0.05)
    # DDS matching of the bridge's new subscriptions: every subscriber in the graph matched
    while not all(pub.get_subscription_count() >= max(1, fake.count_subscribers(pub.topic_name))
                  for pub in (clock_pub, image_pub)):
        assert time.monotonic() < end, "the bridge's subscriptions never matched"
        await asyncio.sleep(0.05)
    clocks: list[int] = []

    async def read_fast() -> None:
        while True:
            frame = await fast.recv()
            if isinstance(frame, bytes) and frame[0] == 0x01:
                clocks.append(struct.unpack_from('<Q', frame, 5)[0])

    reader = asyncio.create_task(read_fast())
    image = Image(height=1, width=IMAGE_BYTES, encoding='mono8', step=IMAGE_BYTES,
                  data=bytes(IMAGE_BYTES))
    published: list[int] = []

    def publish_clock() -> None:
        t_ns = (len(published) + 1) * 20_000_000
        msg = Clock()
        msg.clock = time_msg(t_ns)
        clock_pub.publish(msg)
        published.append(t_ns)

    def dropping() -> bool:
        return any(s.level == DiagnosticStatus.WARN and slow_address in s.message
                   for s in _clients_statuses(diagnostics))

    images = 0
    while images < MAX_IMAGES and not dropping():
        image.header.stamp = time_msg((len(published) + 1) * 20_000_000)
        image_pub.publish(image)
        images += 1
        publish_clock()
        await asyncio.sleep(0.005)
    t_drops = time.monotonic()
    for _ in range(AFTER_DROPS):  # the rig goes on, and so does the fast client
        publish_clock()
        await asyncio.sleep(0.02)
    end = time.monotonic() + 30.0
    while len(clocks) < len(published) and time.monotonic() < end:
        await asyncio.sleep(0.05)
    reader.cancel()
    await fast.close()
    slow.transport.abort()
    return {'slow_address': slow_address, 'images': images, 'published': published,
            'clocks': clocks, 'after_drops_s': time.monotonic() - t_drops}


def test_a_slow_client_drops_and_is_reported_while_the_rig_runs_on(rig_factory):
    rig = rig_factory(DOMAIN)
    bridge = rig.add(FoxgloveBridgeNode(context=rig.context, parameter_overrides=[
        Parameter('foxglove_port', value=0),
        Parameter('foxglove_queue_limit', value=QUEUE_LIMIT)]))
    fake = rig.add(Node('fake_rig', context=rig.context))
    diagnostics: list = []
    fake.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, diagnostics.append,
                             qos.RELIABLE_QOS)
    rig.spin_in_background()
    out = asyncio.run(_session(bridge.port, fake, bridge, diagnostics))

    warn = [s for s in _clients_statuses(diagnostics) if s.level == DiagnosticStatus.WARN]
    assert warn, (out['images'], [s.message for s in _clients_statuses(diagnostics)])
    assert out['images'] < MAX_IMAGES
    status = warn[0]
    assert out['slow_address'] in status.message
    values = {kv.key: kv.value for kv in status.values}
    assert values['queue_limit'] == str(QUEUE_LIMIT)
    assert int(values[f'outbox_full {out["slow_address"]}']) >= 1
    # The fast client lost nothing, in order, including what came after the drops began.
    assert out['clocks'] == out['published']
    assert bridge.server is not None and bridge.context.ok()
