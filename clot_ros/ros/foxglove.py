"""Helpers of the foxglove_bridge node: topic table, client-input checks, SDK listener.

The Foxglove SDK (``foxglove-sdk``) calls its :class:`~foxglove.websocket.ServerListener` from
its own server threads; :class:`BridgeListener` only queues those events, and the node takes
them on its executor thread (a wall-clock timer), so that every ROS entity is created, used
and destroyed there. A parameter request must be answered from the SDK's callback: the SDK
thread waits (at most :data:`PARAMETER_WAIT_S`) for the executor thread to answer it through
the nodes' parameter services (:class:`ParameterRequest`); the executor thread never waits
for the SDK. Importing this module does not import the SDK.

The SDK (0.30.3) counts no dropped messages: when a client's outbox (``foxglove_queue_limit``
messages) is full it drops the oldest data message and logs ``outbox for client ADDR full``
(INFO, at most once per 30 s in a process); :class:`BridgeListener` turns that line, and the
SDK's ``Registered client`` / ``Unregistered client`` lines, into events.
"""

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
import json
import logging
import math
import re
import struct
import threading
import time
from typing import TYPE_CHECKING, Any

from rclpy.qos import QoSProfile

from clot_ros.rig.parameters import MagnetDriverParameters, SyringePumpParameters
from clot_ros.ros import qos, topics
from clot_ros.ros.tf import TF_STATIC_LISTENER_QOS
from clot_ros.schema import check_value, settings_of

if TYPE_CHECKING:  # foxglove-sdk is imported only when the bridge serves (foxglove_port >= 0)
    from foxglove import Parameter
    from foxglove.websocket import ChannelView, Client, ClientChannel

# The topics a client may publish on (Foxglove's "client publish"), each a std_msgs/Float64
# command checked against the range of the parameter it commands: topic -> (the node's
# parameters, the parameter).
CLIENT_TOPICS: dict[str, tuple[type, str]] = {
    topics.PUMP_CMD_FLOW_RATE: (SyringePumpParameters, 'flow_rate_ml_per_h'),
    topics.MAGNETS_CMD_FREQUENCY: (MagnetDriverParameters, 'frequency_hz'),
}
SCHEMA_ENCODING = 'ros2msg'
MESSAGE_ENCODING = 'cdr'
# What a client may send on CLIENT_TOPICS: CDR (as ROS 2 clients do) or JSON ({"data": x}).
CLIENT_ENCODINGS = ('cdr', 'json')

# The Python logger of the SDK's WebSocket server (its Rust log, through pyo3-log).
SDK_SERVER_LOGGER = 'foxglove.websocket'
# What the SDK logs at INFO that the bridge reports (the address is the client's host:port).
_SDK_INFO_EVENTS = (
    (re.compile(r'^Registered client (\S+)$'), 'connected'),
    (re.compile(r'^Unregistered client (\S+)$'), 'disconnected'),
    (re.compile(r'^outbox for client (\S+) full$'), 'outbox_full'),
)
# Wall seconds the SDK's thread waits for a parameter request's answer (the nodes' services
# answer within the bridge's own timeout, PARAMETER_TIMEOUT_S, before this).
PARAMETER_WAIT_S = 10.0
PARAMETER_TIMEOUT_S = 8.0

# Limits on what one client may ask (every one refused beyond, the rig runs on). The rig has
# ~100 parameters in all; a Publish panel sends a command at most every few hundred ms.
MAX_PARAMETER_NAMES = 500  # names in one getParameters / setParameters request
MAX_CLIENT_CHANNELS = 16  # channels one client may advertise at once
MAX_COMMANDS_PER_S = 20.0  # messages per second one client may publish (a burst of as many)
# Wall seconds a ROS subscription stays after its last client left: a client that subscribes
# and unsubscribes in a loop costs one subscription per topic, not one per request.
UNSUBSCRIBE_LINGER_S = 2.0
# Refusals: a WARN line (and an immediate /diagnostics message) each, up to a burst of
# REFUSAL_LINES_BURST, then at most one per REFUSAL_LOG_PERIOD_S wall seconds; the next line
# says how many more were refused in between.
REFUSAL_LINES_BURST = 10
REFUSAL_LOG_PERIOD_S = 1.0
_CDR_HEADERS = (b'\x00\x00', b'\x00\x01')  # plain CDR, big / little endian
_FLOAT64 = {b'\x00\x00': struct.Struct('>d'), b'\x00\x01': struct.Struct('<d')}


def bridge_topics() -> dict[str, str]:
    """Return topic -> ROS type of every channel the bridge serves.

    The rig's topics, the top camera's and the command topics clients may publish on (the
    frequency command is not in the recorder's default table).
    """
    table = dict(topics.RIG_TOPIC_TYPES)
    table[topics.CAMERA_TOP_IMAGE] = table[topics.CAMERA_IMAGE]
    table[topics.CAMERA_TOP_INFO] = table[topics.CAMERA_INFO]
    for topic in CLIENT_TOPICS:
        table.setdefault(topic, 'std_msgs/msg/Float64')
    return table


def topic_qos(topic: str) -> QoSProfile:
    """Return the QoS of ``topic``'s publishers (a latched subscription for latched topics)."""
    if topic == topics.TF_STATIC:  # one latched message per publisher, kept like tf2 does
        return TF_STATIC_LISTENER_QOS
    if topic in topics.TOPICS:
        return qos.of(topic)  # the rig table's
    return qos.STATE_QOS


def command_value(topic: str, encoding: str, data: bytes) -> float:
    """Return the value of a client's message on the command topic ``topic``.

    ``encoding`` is the client channel's: ``cdr`` (a serialised std_msgs/Float64) or ``json``
    (``{"data": 12.5}``). Raises ValueError with a one-line reason for anything else, and for
    a value the commanded node would refuse (its parameter's range, :data:`CLIENT_TOPICS`).
    """
    if encoding == 'cdr':
        header = bytes(data[:2])
        if len(data) < 12 or header not in _CDR_HEADERS:
            raise ValueError(f'not a serialised std_msgs/Float64 ({len(data)} bytes)')
        value: Any = _FLOAT64[header].unpack_from(data, 4)[0]
    elif encoding == 'json':
        try:
            decoded = json.loads(bytes(data).decode('utf-8'))
        except (UnicodeDecodeError, ValueError):
            raise ValueError('not JSON') from None
        value = decoded.get('data') if isinstance(decoded, dict) else None
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError('JSON without a number "data"')
    else:
        raise ValueError(f'unsupported encoding {encoding!r}')
    value = float(value)
    schema, name = CLIENT_TOPICS[topic]
    hint, _, setting = settings_of(schema)[name]
    reason = check_value(name, hint, value, setting)[1]
    if reason is not None or not math.isfinite(value):
        raise ValueError(reason or f'{name} = {value} is not finite')
    return value


def writable_surface(names: list[str] | None) -> tuple[frozenset[str], frozenset[str]]:
    """Return (topics, parameters) of ``foxglove_writable``; ValueError naming a bad entry.

    Unset or empty: the command topics (:data:`CLIENT_TOPICS`), no parameter.
    """
    from clot_ros.ros.remote_parameters import split_name

    if not names:
        return frozenset(CLIENT_TOPICS), frozenset()
    writable_topics, parameters = set(), set()
    for name in names:
        if name in CLIENT_TOPICS:
            writable_topics.add(name)
            continue
        try:
            split_name(name)
        except ValueError:
            raise ValueError(f'foxglove_writable: {name!r} is neither a command topic '
                             f'({", ".join(CLIENT_TOPICS)}) nor /node.parameter') from None
        parameters.add(name)
    return frozenset(writable_topics), frozenset(parameters)


class RateLimit:
    """A token bucket: ``rate`` per second, bursts of ``burst`` (default ``rate``; wall clock)."""

    def __init__(self, rate: float, burst: float | None = None) -> None:
        self._rate = rate
        self._burst = rate if burst is None else burst
        self._tokens = self._burst
        self._last = time.monotonic()

    def allow(self) -> bool:
        """Take a token if there is one."""
        now = time.monotonic()
        self._tokens = min(self._burst, self._tokens + (now - self._last) * self._rate)
        self._last = now
        if self._tokens >= 1.0:
            self._tokens -= 1.0
            return True
        return False


@dataclass(frozen=True)
class ClientChannelInfo:
    """A channel a client advertised (client publish)."""

    topic: str
    encoding: str


@dataclass(frozen=True)
class Event:
    """One event of the server, for the executor thread.

    ``kind``: ``subscribe`` / ``unsubscribe`` (``client``, ``channel``: a server channel id),
    ``data`` (``client``, ``channel``: a client channel id, ``data``), ``advertise`` /
    ``unadvertise`` (``client``, ``channel``: a client channel id, ``info``), ``refused``
    (``reason``: what the SDK refused, from its log), ``connected`` / ``disconnected`` /
    ``outbox_full`` (``reason``: the client's address, from the SDK's log),
    ``get_parameters`` / ``set_parameters`` (``request``, to answer),
    ``parameters_subscribe`` / ``parameters_unsubscribe`` (``names``).
    """

    kind: str
    client: int
    channel: int
    data: bytes = b''
    info: ClientChannelInfo | None = None
    reason: str = ''
    request: 'ParameterRequest | None' = None
    names: tuple[str, ...] = ()


class ParameterRequest:
    """A client's parameter get or set, from the SDK's thread to the executor's and back.

    ``names``: to get (empty: every parameter); ``values``: (name, value) to set. The
    executor thread calls :meth:`answer` with the (name, value) pairs to send back.
    """

    def __init__(self, names: list[str] | None = None,
                 values: list[tuple[str, Any]] | None = None) -> None:
        self.names = list(names or [])
        self.values = list(values or [])
        self.result: list[tuple[str, Any]] = []
        self._answered = threading.Event()

    def answer(self, values: list[tuple[str, Any]]) -> None:
        """Hand the answer to the waiting SDK thread (any thread; once)."""
        if not self._answered.is_set():
            self.result = list(values)
            self._answered.set()

    def wait(self, timeout_s: float) -> list[tuple[str, Any]]:
        """Wait (SDK thread) for the answer; [] after ``timeout_s``."""
        return self.result if self._answered.wait(timeout_s) else []


class _SdkLogHandler(logging.Handler):
    """Queue the SDK server's warnings and errors, and its INFO lines about clients.

    Warnings and errors: invalid client messages; INFO: :data:`_SDK_INFO_EVENTS`.
    """

    def __init__(self, put: Callable[[Event], None]) -> None:
        super().__init__(logging.INFO)
        self._put = put

    def emit(self, record: logging.LogRecord) -> None:
        try:
            reason = record.getMessage()
        except Exception:  # noqa: BLE001 - a log record must never raise here
            reason = str(record.msg)
        if record.levelno >= logging.WARNING:
            self._put(Event('refused', 0, 0, reason=reason))
            return
        for pattern, kind in _SDK_INFO_EVENTS:
            match = pattern.match(reason)
            if match:
                self._put(Event(kind, 0, 0, reason=match.group(1)))
                return


def sdk_parameter(name: str, value: Any) -> 'Parameter':
    """Return the SDK's Parameter for a ROS parameter's Python value (None: not set)."""
    from foxglove import Parameter, ParameterType

    if isinstance(value, float):
        return Parameter(name, value=value, type=ParameterType.Float64)
    if isinstance(value, bytes):
        return Parameter(name, value=value, type=ParameterType.ByteArray)
    if isinstance(value, list) and value and all(isinstance(v, float) for v in value):
        return Parameter(name, value=value, type=ParameterType.Float64Array)
    return Parameter(name, value=value)


class BridgeListener:
    """A ServerListener of the Foxglove SDK (a Protocol) that queues its events.

    Thread-safe: the SDK calls it from its own threads; :meth:`take` empties the queue. While
    attached (:meth:`attach_log` .. :meth:`detach_log`), what the SDK's server logs as a
    warning or an error (a client's invalid message, an unknown channel) is queued as a
    ``refused`` event.
    """

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._events: deque[Event] = deque()
        self._log_handler = _SdkLogHandler(self._put)
        self._waiting: set[ParameterRequest] = set()
        self._released = False
        self._level = logging.NOTSET

    def attach_log(self) -> None:
        """Start queueing the SDK server's warnings, errors and client lines.

        Call it before the server starts: the SDK's log bridge reads the levels once.
        """
        logger = logging.getLogger(SDK_SERVER_LOGGER)
        self._level = logger.level
        if logger.getEffectiveLevel() > logging.INFO:
            logger.setLevel(logging.INFO)
        logger.addHandler(self._log_handler)

    def detach_log(self) -> None:
        """Stop queueing the SDK server's log."""
        logger = logging.getLogger(SDK_SERVER_LOGGER)
        logger.removeHandler(self._log_handler)
        logger.setLevel(self._level)

    def release(self) -> None:
        """Answer every waiting parameter request with nothing, and every later one at once.

        Call it before the server stops: its threads must not wait on an executor that is done.
        """
        with self._lock:
            self._released = True
            waiting = list(self._waiting)
        for request in waiting:
            request.answer([])

    def _ask(self, event: Event) -> list['Parameter']:
        """Queue a parameter request, wait for its answer (SDK thread), convert it."""
        request = event.request
        assert request is not None
        with self._lock:
            if self._released:
                return []
            self._waiting.add(request)
            self._events.append(event)
        try:
            values = request.wait(PARAMETER_WAIT_S)
        finally:
            with self._lock:
                self._waiting.discard(request)
        return [sdk_parameter(name, value) for name, value in values]

    def _put(self, event: Event) -> None:
        with self._lock:
            self._events.append(event)

    def take(self) -> list[Event]:
        """Return the queued events, oldest first, and empty the queue."""
        with self._lock:
            events = list(self._events)
            self._events.clear()
        return events

    # --- foxglove.websocket.ServerListener ---------------------------------------------------
    def on_subscribe(self, client: 'Client', channel: 'ChannelView') -> None:
        """Queue a client's subscription to a server channel."""
        self._put(Event('subscribe', client.id, channel.id))

    def on_unsubscribe(self, client: 'Client', channel: 'ChannelView') -> None:
        """Queue a client's unsubscription (also on disconnect)."""
        self._put(Event('unsubscribe', client.id, channel.id))

    def on_client_advertise(self, client: 'Client', channel: 'ClientChannel') -> None:
        """Queue a client's advertisement of a channel it will publish on."""
        info = ClientChannelInfo(str(channel.topic), str(channel.encoding))
        self._put(Event('advertise', client.id, channel.id, info=info))

    def on_client_unadvertise(self, client: 'Client', client_channel_id: int) -> None:
        """Queue a client's unadvertisement (also on disconnect)."""
        self._put(Event('unadvertise', client.id, client_channel_id))

    def on_message_data(self, client: 'Client', client_channel_id: int,
                        data: bytes) -> None:
        """Queue a message a client published."""
        self._put(Event('data', client.id, client_channel_id, data=bytes(data)))

    def on_get_parameters(self, client: 'Client', param_names: list[str],
                          request_id: str | None = None) -> list['Parameter']:
        """Return the parameters a client asks for (all: none named), from the nodes."""
        request = ParameterRequest(names=list(param_names))
        return self._ask(Event('get_parameters', client.id, 0, request=request))

    def on_set_parameters(self, client: 'Client', parameters: list['Parameter'],
                          request_id: str | None = None) -> list['Parameter']:
        """Set parameters through the nodes; return the values they hold afterwards."""
        request = ParameterRequest(values=[(p.name, p.get_value()) for p in parameters])
        return self._ask(Event('set_parameters', client.id, 0, request=request))

    def on_parameters_subscribe(self, param_names: list[str]) -> None:
        """Queue the first subscription of clients to parameters' updates."""
        self._put(Event('parameters_subscribe', 0, 0, names=tuple(param_names)))

    def on_parameters_unsubscribe(self, param_names: list[str]) -> None:
        """Queue the end of the last subscription to parameters' updates."""
        self._put(Event('parameters_unsubscribe', 0, 0, names=tuple(param_names)))


def sdk_listener() -> BridgeListener:
    """Return a BridgeListener that is also the SDK's ``ServerListener`` (imports the SDK).

    Subclassing the SDK's Protocol keeps its default methods for the events the bridge does
    not handle.
    """
    from foxglove.websocket import ServerListener

    class SdkBridgeListener(BridgeListener, ServerListener):
        """BridgeListener, registered with the SDK's server."""

    return SdkBridgeListener()
