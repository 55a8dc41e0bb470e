"""The bridge's helpers without a server.

Command checks, the SDK log lines it follows, the hand-over of parameter requests between the
SDK's threads and the executor's.
"""

import logging
import struct
import threading
import time
from types import SimpleNamespace

import pytest

from clot_ros.ros import topics
from clot_ros.ros.foxglove import (
    SDK_SERVER_LOGGER,
    BridgeListener,
    command_value,
)
from clot_ros.ros.remote_parameters import full_name, split_name


def _cdr(value: float) -> bytes:
    return b'\x00\x01\x00\x00' + struct.pack('<d', value)


@pytest.mark.parametrize('topic, good, bad', [
    (topics.PUMP_CMD_FLOW_RATE, 12.5, 501.0),
    (topics.MAGNETS_CMD_FREQUENCY, -42.5, 100.5),
])
def test_commands_are_checked_against_the_commanded_parameter(topic, good, bad):
    assert command_value(topic, 'cdr', _cdr(good)) == good
    assert command_value(topic, 'json', f'{{"data": {good}}}'.encode()) == good
    big_endian = b'\x00\x00\x00\x00' + struct.pack('>d', good)
    assert command_value(topic, 'cdr', big_endian) == good
    with pytest.raises(ValueError, match='out of range'):
        command_value(topic, 'json', f'{{"data": {bad}}}'.encode())
    for encoding, data, reason in (('json', b'garbage', 'not JSON'),
                                   ('json', b'{"data": true}', 'without a number'),
                                   ('cdr', b'\x00\x01', 'not a serialised'),
                                   ('protobuf', _cdr(good), 'unsupported encoding')):
        with pytest.raises(ValueError, match=reason):
            command_value(topic, encoding, data)
    with pytest.raises(ValueError):
        command_value(topic, 'json', b'{"data": NaN}')


def test_parameter_names_are_node_dot_parameter():
    assert split_name('/magnet_driver.frequency_hz') == ('/magnet_driver', 'frequency_hz')
    assert split_name('/recorder.qos_overrides./clock.depth') == (
        '/recorder', 'qos_overrides./clock.depth')
    assert full_name('/magnet_driver', 'frequency_hz') == '/magnet_driver.frequency_hz'
    for bad in ('frequency_hz', '/magnet_driver', '/magnet_driver.', 'magnet_driver.x'):
        with pytest.raises(ValueError, match='is not /node.parameter'):
            split_name(bad)


def test_listener_turns_the_sdks_log_lines_into_events():
    listener = BridgeListener()
    logger = logging.getLogger(SDK_SERVER_LOGGER)
    level = logger.level
    listener.attach_log()
    try:
        child = logging.getLogger(f'{SDK_SERVER_LOGGER}.connected_client.send_lossy')
        logging.getLogger(f'{SDK_SERVER_LOGGER}.server').info(
            'Registered client 127.0.0.1:5000')
        child.info('outbox for client 127.0.0.1:5000 full')
        child.info('something else the SDK says')
        logger.warning('Invalid message from 127.0.0.1:5000: expected value')
        logging.getLogger(f'{SDK_SERVER_LOGGER}.server').info(
            'Unregistered client 127.0.0.1:5000')
    finally:
        listener.detach_log()
    assert logger.level == level
    assert [(e.kind, e.reason) for e in listener.take()] == [
        ('connected', '127.0.0.1:5000'), ('outbox_full', '127.0.0.1:5000'),
        ('refused', 'Invalid message from 127.0.0.1:5000: expected value'),
        ('disconnected', '127.0.0.1:5000')]
    logger.warning('after detaching: not queued')
    assert listener.take() == []


CLIENT = SimpleNamespace(id=1)  # what the SDK passes: the client's id


def _ask_in_thread(listener: BridgeListener, names: list[str]) -> dict:
    """Ask as the SDK's server thread does (``on_get_parameters`` blocks until answered)."""
    out: dict = {}

    def ask() -> None:
        start = time.monotonic()
        out['values'] = listener.on_get_parameters(CLIENT, names)
        out['waited_s'] = time.monotonic() - start
    thread = threading.Thread(target=ask)
    thread.start()
    out['thread'] = thread
    return out


def _take(listener: BridgeListener) -> list:
    end = time.monotonic() + 5.0
    events: list = []
    while not events and time.monotonic() < end:  # as the executor thread's timer does
        events = listener.take()
        time.sleep(0.01)
    return events


def test_parameter_requests_wait_for_the_executor_and_stop_waiting_on_release():
    pytest.importorskip('foxglove')
    listener = BridgeListener()
    out = _ask_in_thread(listener, ['/magnet_driver.frequency_hz'])
    events = _take(listener)
    assert [e.kind for e in events] == ['get_parameters']
    request = events[0].request
    assert request.names == ['/magnet_driver.frequency_hz']
    request.answer([('/magnet_driver.frequency_hz', 20.0)])
    out['thread'].join(5.0)
    [parameter] = out['values']
    assert parameter.name == '/magnet_driver.frequency_hz' and parameter.get_value() == 20.0
    # Stopping: a waiting request is answered with nothing at once, and so is any later one.
    waiting = _ask_in_thread(listener, [])
    assert [e.kind for e in _take(listener)] == ['get_parameters']
    listener.release()
    waiting['thread'].join(5.0)
    assert waiting['values'] == [] and waiting['waited_s'] < 5.0
    late = _ask_in_thread(listener, [])
    late['thread'].join(5.0)
    assert late['values'] == [] and listener.take() == []  # not even queued
