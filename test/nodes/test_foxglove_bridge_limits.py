"""foxglove_bridge against a hostile client: nothing driven by default, bounded everything.

A real WebSocket client (the ``websockets`` library, ``foxglove.sdk.v1``) on real DDS, with a
real magnet_driver and syringe_pump. By default (``foxglove_client_control`` false) a client
can drive nothing: not the commands, not a parameter, whatever Origin its page had. With
control on, only ``foxglove_writable`` is writable. Floods (2,000 fake node names, 3,000
subscribe/unsubscribe pairs, 200 advertisements, 500 commands) are refused within bounds:
no service client per fake name, one ROS subscription per topic, at most 16 channels, ~20
commands a second, and a bounded number of WARN lines.
"""

import asyncio
import json
import struct
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import node_procs as procs
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from ros_domains import reserve_domain
from std_msgs.msg import Float64
from test_foxglove_bridge_parameters import _recv, _request, _values
import websockets

from clot_ros.nodes.foxglove_bridge_node import STATUS_NAME, FoxgloveBridgeNode
from clot_ros.nodes.magnet_driver_node import MagnetDriverNode
from clot_ros.ros import qos, topics
from clot_ros.ros.foxglove import MAX_CLIENT_CHANNELS, REFUSAL_LINES_BURST

pytestmark = pytest.mark.ros

DOMAIN = reserve_domain()
SUBPROTOCOL = 'foxglove.sdk.v1'
FREQUENCY = '/magnet_driver.frequency_hz'
TIMEOUT_S = 30.0
OP_CLIENT_MESSAGE_DATA = 0x01


def _rig(rig_factory, *overrides: Parameter):
    rig = rig_factory(DOMAIN)
    magnets = rig.add(MagnetDriverNode(context=rig.context))
    bridge = rig.add(FoxgloveBridgeNode(context=rig.context, parameter_overrides=[
        Parameter('foxglove_port', value=0), *overrides]))
    watcher = rig.add(Node('watcher', context=rig.context))
    seen: dict = {'diagnostics': [], 'flow': [], 'frequency': []}
    watcher.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, seen['diagnostics'].append,
                                qos.RELIABLE_QOS)
    watcher.create_subscription(Float64, topics.PUMP_CMD_FLOW_RATE,
                                lambda m: seen['flow'].append(m.data), qos.RELIABLE_QOS)
    watcher.create_subscription(Float64, topics.MAGNETS_CMD_FREQUENCY,
                                lambda m: seen['frequency'].append(m.data), qos.RELIABLE_QOS)
    rig.spin_in_background()
    return rig, magnets, bridge, seen


async def _wait_for_frequency(ws) -> None:
    """Until magnet_driver's services are found (a loaded machine: seconds)."""
    end = time.monotonic() + TIMEOUT_S
    while FREQUENCY not in _values(await _request(ws, 'getParameters', 'find',
                                                  parameterNames=[FREQUENCY])):
        assert time.monotonic() < end, 'magnet_driver never answered'
        await asyncio.sleep(0.3)


async def _try_to_drive(port: int, origin: str | None) -> dict:
    """Publish a flow and a frequency, set the frequency; return what the server said."""
    out: dict = {}
    headers = {'Origin': origin} if origin else None
    async with websockets.connect(f'ws://127.0.0.1:{port}', subprotocols=[SUBPROTOCOL],
                                  additional_headers=headers, max_size=None) as ws:
        out['capabilities'] = (await _recv(ws, lambda m: m.get('op') == 'serverInfo')
                               )['capabilities']
        await _wait_for_frequency(ws)
        await ws.send(json.dumps({'op': 'advertise', 'channels': [
            {'id': 1, 'topic': topics.PUMP_CMD_FLOW_RATE, 'encoding': 'json',
             'schemaName': 'std_msgs/msg/Float64'},
            {'id': 2, 'topic': topics.MAGNETS_CMD_FREQUENCY, 'encoding': 'json',
             'schemaName': 'std_msgs/msg/Float64'}]}))
        await ws.send(struct.pack('<BI', OP_CLIENT_MESSAGE_DATA, 1) + b'{"data": 12.5}')
        await ws.send(struct.pack('<BI', OP_CLIENT_MESSAGE_DATA, 2) + b'{"data": 99.5}')
        await ws.send(json.dumps({'op': 'setParameters', 'id': 'set', 'parameters': [
            {'name': FREQUENCY, 'value': 99.5, 'type': 'float64'}]}))
        # the answer and the parameter's refusal, in either order (separate paths in the SDK)
        while 'set' not in out or 'status' not in out:
            msg = await _recv(ws, lambda m: (m.get('op') == 'status' and FREQUENCY in
                                             m.get('message', '')) or (
                m.get('op') == 'parameterValues' and m.get('id') == 'set'))
            if msg['op'] == 'status':
                out['status'] = msg
            else:
                out['set'] = _values(msg)
        await asyncio.sleep(1.0)  # the commands, had they gone through, reach the watcher
    return out


def test_by_default_no_client_can_drive_the_rig(rig_factory):
    rig, magnets, bridge, seen = _rig(rig_factory)
    for origin in ('https://evil.example', None):  # a web page's connection, a local script
        out = asyncio.run(_try_to_drive(bridge.port, origin))
        assert 'clientPublish' not in out['capabilities']
        assert 'parameters' in out['capabilities']  # reading stays
        assert out['set'] == {FREQUENCY: 35.0}  # the running value
        assert 'foxglove_client_control is false' in out['status']['message']
    assert magnets.get_parameter('frequency_hz').value == 35.0
    assert seen['flow'] == [] and seen['frequency'] == []
    assert bridge.server is not None and bridge.context.ok()


def test_with_control_only_the_writable_surface_is_writable(rig_factory):
    rig, magnets, bridge, seen = _rig(
        rig_factory, Parameter('foxglove_client_control', value=True),
        Parameter('foxglove_writable', value=[topics.PUMP_CMD_FLOW_RATE]))
    out = asyncio.run(_try_to_drive(bridge.port, None))
    assert 'clientPublish' in out['capabilities']
    assert out['set'] == {FREQUENCY: 35.0}
    assert 'not in foxglove_writable' in out['status']['message']
    assert magnets.get_parameter('frequency_hz').value == 35.0
    end = time.monotonic() + 10.0
    while not seen['flow'] and time.monotonic() < end:
        time.sleep(0.05)
    assert seen['flow'] == [12.5] and seen['frequency'] == []


async def _flood(port: int, bridge) -> dict:
    out: dict = {}
    async with websockets.connect(f'ws://127.0.0.1:{port}', subprotocols=[SUBPROTOCOL],
                                  max_size=None) as ws:
        await _recv(ws, lambda m: m.get('op') == 'serverInfo')
        channels = {}
        while topics.ROBOT_POSE not in channels:
            adv = await _recv(ws, lambda m: m.get('op') == 'advertise')
            channels.update({c['topic']: c['id'] for c in adv['channels']})
        await _wait_for_frequency(ws)
        clients_before = len(list(bridge.clients))
        # 2,000 fake nodes in one request: refused whole, at once
        started = time.monotonic()
        fake = [f'/fake_{k}.x' for k in range(2000)]
        out['fake_2000'] = _values(await _request(ws, 'getParameters', 'f2000',
                                                  parameterNames=fake))
        # 400 fake nodes (within the per-request limit): each refused, no client made
        out['fake_400'] = _values(await _request(ws, 'getParameters', 'f400',
                                                 parameterNames=fake[:400] + [FREQUENCY]))
        out['fake_s'] = time.monotonic() - started
        out['clients_added'] = len(list(bridge.clients)) - clients_before
        # 3,000 subscribe / unsubscribe pairs on one channel
        started = time.monotonic()
        for k in range(3000):
            await ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
                {'id': k, 'channelId': channels[topics.ROBOT_POSE]}]}))
            await ws.send(json.dumps({'op': 'unsubscribe', 'subscriptionIds': [k]}))
        out['churn_send_s'] = time.monotonic() - started
        # 200 advertisements, then 500 commands on the first channel as fast as it can
        await ws.send(json.dumps({'op': 'advertise', 'channels': [
            {'id': k, 'topic': topics.PUMP_CMD_FLOW_RATE, 'encoding': 'json',
             'schemaName': 'std_msgs/msg/Float64'} for k in range(1, 201)]}))
        for _ in range(500):
            await ws.send(struct.pack('<BI', OP_CLIENT_MESSAGE_DATA, 1) + b'{"data": 12.5}')
        await asyncio.sleep(2.0)
    return out


def test_a_flooding_client_is_bounded(rig_factory):
    rig, magnets, bridge, seen = _rig(rig_factory,
                                      Parameter('foxglove_client_control', value=True))
    subscriptions_before = len(list(bridge.subscriptions))
    started = time.monotonic()
    out = asyncio.run(_flood(bridge.port, bridge))
    flood_s = time.monotonic() - started
    assert out['fake_2000'] == {}
    assert out['fake_400'] == {FREQUENCY: 35.0}
    assert out['clients_added'] == 0  # no service client per fake name
    # the churn: one ROS subscription at most while it lasted, none after the linger
    end = time.monotonic() + 10.0
    while bridge.subscribed_topics() and time.monotonic() < end:
        time.sleep(0.05)
    assert not bridge.subscribed_topics()
    assert len(list(bridge.subscriptions)) == subscriptions_before
    # commands: a burst of 20, then 20 per second (of the 500; the publisher keeps the last
    # 10 of a burst for a slow reader, so fewer may arrive)
    end = time.monotonic() + 5.0
    while len(seen['flow']) < 10 and time.monotonic() < end:
        time.sleep(0.05)
    assert 10 <= len(seen['flow']) <= 20 + 20 * (flood_s + 1), (len(seen['flow']), flood_s)
    statuses = [s for a in seen['diagnostics'] for s in a.status if s.name == STATUS_NAME]
    refused = int(statuses[-1].values[[v.key for v in statuses[-1].values].index(
        'refused_inputs')].value)
    # the 2,000-name request, 400 fake names, 200 - 16 channels, ~460 commands: each
    # counted, not each logged
    assert refused >= 1 + 400 + (200 - MAX_CLIENT_CHANNELS) + 400, refused
    warns = [s for s in statuses if s.level == DiagnosticStatus.WARN]
    assert len(warns) <= REFUSAL_LINES_BURST + 2 * (time.monotonic() - started) + 5, len(warns)
    assert any(f'more than {MAX_CLIENT_CHANNELS} channels' in s.message for s in warns) or \
        any('more refused before it' in s.message for s in warns)
    assert bridge.server is not None and bridge.context.ok()


def test_a_bad_writable_entry_stops_the_bridge_at_start_up(tmp_path):
    procs.require_built_package()
    result = procs.run(procs.ros2() + ['run', 'clot_ros', 'foxglove_bridge', '--ros-args',
                                       '-p', 'foxglove_port:=0', '-p',
                                       'foxglove_writable:=[/robot/pose]'],
                       DOMAIN, timeout_s=120.0)
    lines = [line for line in result.stderr.strip().splitlines() if line.strip()]
    assert result.returncode == 2, result.stderr[-3000:]
    assert 'Traceback' not in result.stderr
    assert len(lines) == 1 and "foxglove_writable: '/robot/pose' is neither" in lines[0], lines
