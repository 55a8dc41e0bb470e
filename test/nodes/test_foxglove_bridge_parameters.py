"""Foxglove's Parameters panel on real DDS, through the nodes' own parameter services.

A real WebSocket client gets and sets magnet_driver's parameters through the bridge, which
goes through the node's own parameter services.

The client speaks the documented protocol (``foxglove.sdk.v1``): ``getParameters`` /
``setParameters`` / ``subscribeParameterUpdates`` requests, ``parameterValues`` and ``status``
answers.
"""

import asyncio
import json
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from ros_domains import reserve_domain
import websockets

from clot_ros.nodes.foxglove_bridge_node import STATUS_NAME, FoxgloveBridgeNode
from clot_ros.nodes.magnet_driver_node import MagnetDriverNode
from clot_ros.ros import qos, topics

pytestmark = pytest.mark.ros

DOMAIN = reserve_domain()
SUBPROTOCOL = 'foxglove.sdk.v1'
FREQUENCY = '/magnet_driver.frequency_hz'
DISTANCE = '/magnet_driver.magnet_distance_m'
TIMEOUT_S = 30.0  # a loaded machine: service discovery and calls can take seconds


async def _recv(ws, accept, timeout_s: float = TIMEOUT_S) -> dict:
    """Return the next JSON message ``accept`` takes."""
    end = time.monotonic() + timeout_s
    while True:
        frame = await asyncio.wait_for(ws.recv(), max(0.01, end - time.monotonic()))
        if isinstance(frame, str):
            msg = json.loads(frame)
            if accept(msg):
                return msg


async def _request_refused(ws, request_id: str, **fields) -> tuple[dict, dict]:
    """Send a setParameters that is refused: its answer and the warning, in either order.

    The SDK sends the answer and the status on separate paths, so the status may come first.
    """
    await ws.send(json.dumps({'op': 'setParameters', 'id': request_id, **fields}))
    answer: dict | None = None
    status: dict | None = None
    while answer is None or status is None:
        msg = await _recv(ws, lambda m: m.get('op') == 'status' or (
            m.get('op') == 'parameterValues' and m.get('id') == request_id))
        if msg['op'] == 'status':
            status = msg
        else:
            answer = msg
    return answer, status


def _values(msg: dict) -> dict:
    return {p['name']: p.get('value') for p in msg['parameters']}


async def _request(ws, op: str, request_id: str, **fields) -> dict:
    await ws.send(json.dumps({'op': op, 'id': request_id, **fields}))
    return await _recv(ws, lambda m: m.get('op') == 'parameterValues'
                       and m.get('id') == request_id)


async def _panel_session(port: int) -> dict:
    """Do what Foxglove's Parameters panel does: get all, watch, set good and bad values."""
    out: dict = {}
    async with websockets.connect(f'ws://127.0.0.1:{port}', subprotocols=[SUBPROTOCOL],
                                  max_size=None) as ws:
        info = await _recv(ws, lambda m: m.get('op') == 'serverInfo')
        out['capabilities'] = info['capabilities']
        # Every node's parameters; magnet_driver's services may take a moment to be found.
        end = time.monotonic() + TIMEOUT_S
        while True:
            out['all'] = _values(await _request(ws, 'getParameters', 'all',
                                                parameterNames=[]))
            if FREQUENCY in out['all'] or time.monotonic() > end:
                break
            await asyncio.sleep(0.5)
        await ws.send(json.dumps({'op': 'subscribeParameterUpdates',
                                  'parameterNames': [FREQUENCY]}))
        await asyncio.sleep(0.5)
        out['set_good'] = _values(await _request(
            ws, 'setParameters', 'good',
            parameters=[{'name': FREQUENCY, 'value': 20.0, 'type': 'float64'}]))
        out['update'] = _values(await _recv(
            ws, lambda m: m.get('op') == 'parameterValues' and 'id' not in m
            and any(p['name'] == FREQUENCY and p.get('value') == 20.0
                    for p in m['parameters'])))
        answer, out['status_bad'] = await _request_refused(
            ws, 'bad', parameters=[{'name': FREQUENCY, 'value': 1000.0, 'type': 'float64'}])
        out['set_bad'] = _values(answer)
        answer, out['status_read_only'] = await _request_refused(
            ws, 'read_only', parameters=[{'name': DISTANCE, 'value': 0.05, 'type': 'float64'}])
        out['set_read_only'] = _values(answer)
        out['get_unknown'] = _values(await _request(ws, 'getParameters', 'unknown',
                                                    parameterNames=['/no_such_node.x']))
        out['get_one'] = _values(await _request(ws, 'getParameters', 'one',
                                                parameterNames=[FREQUENCY]))
    return out


def test_parameters_panel_goes_through_the_nodes_services(rig_factory):
    rig = rig_factory(DOMAIN)
    magnets = rig.add(MagnetDriverNode(context=rig.context))
    bridge = rig.add(FoxgloveBridgeNode(context=rig.context, parameter_overrides=[
        Parameter('foxglove_port', value=0), Parameter('foxglove_client_control', value=True),
        Parameter('foxglove_writable', value=[FREQUENCY, DISTANCE])]))
    watcher = rig.add(Node('watcher', context=rig.context))
    diagnostics: list = []
    watcher.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, diagnostics.append,
                                qos.RELIABLE_QOS)
    # The node's own reasons, asked directly (nothing spins yet).
    bad_reason = magnets.set_parameters([Parameter('frequency_hz', value=1000.0)])[0].reason
    read_only_reason = magnets.set_parameters(
        [Parameter('magnet_distance_m', value=0.05)])[0].reason
    assert bad_reason and read_only_reason
    rig.spin_in_background()
    out = asyncio.run(_panel_session(bridge.port))

    assert 'parameters' in out['capabilities']
    assert out['all'][FREQUENCY] == 35.0
    assert out['all']['/foxglove_bridge.foxglove_port'] == 0
    assert out['all']['/magnet_driver.enabled'] is True
    # Set: applied by the node, answered with its new value, and pushed to the watcher.
    assert out['set_good'] == {FREQUENCY: 20.0}
    assert out['update'][FREQUENCY] == 20.0
    # Out of range / read-only: refused by the node, its value unchanged, its reason shown.
    assert out['set_bad'] == {FREQUENCY: 20.0}
    assert out['status_bad']['level'] == 1 and bad_reason in out['status_bad']['message']
    assert out['set_read_only'][DISTANCE] == magnets.get_parameter('magnet_distance_m').value
    assert read_only_reason in out['status_read_only']['message']
    assert out['get_unknown'] == {}
    assert out['get_one'] == {FREQUENCY: 20.0}
    assert magnets.get_parameter('frequency_hz').value == 20.0
    assert magnets.settings.frequency_hz == 20.0
    end = time.monotonic() + 5.0
    while time.monotonic() < end and not any(
            bad_reason in s.message for a in diagnostics for s in a.status
            if s.name == STATUS_NAME and s.level == DiagnosticStatus.WARN):
        time.sleep(0.05)
    refused = [s.message for a in diagnostics for s in a.status
               if s.name == STATUS_NAME and s.level == DiagnosticStatus.WARN]
    assert any(bad_reason in m for m in refused), refused
    assert any('/no_such_node' in m for m in refused), refused
    assert bridge.server is not None and bridge.context.ok()
