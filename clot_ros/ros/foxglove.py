"""Helpers of the foxglove_bridge node: topic table, client-input checks, SDK listener.

The Foxglove SDK (``foxglove-sdk``) calls its :class:`~foxglove.websocket.ServerListener` from
its own server threads; :class:`BridgeListener` only queues those events, and the node takes
them on its executor thread (a wall-clock timer), so that every ROS entity is created, used
and destroyed there. Importing this module does not import the SDK.
"""

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
import json
import logging
import math
import struct
import threading
from typing import TYPE_CHECKING, Any

from rclpy.qos import QoSProfile

from clot_ros.rig.parameters import SyringePumpParameters
from clot_ros.ros import qos, topics
from clot_ros.ros.tf import TF_STATIC_LISTENER_QOS
from clot_ros.schema import check_value, settings_of

if TYPE_CHECKING:  # foxglove-sdk is imported only when the bridge serves (foxglove_port >= 0)
    from foxglove.websocket import ChannelView, Client, ClientChannel

# The topics a client may publish on (Foxglove's "client publish"): the pump's flow command.
CLIENT_TOPICS = (topics.PUMP_CMD_FLOW_RATE,)
SCHEMA_ENCODING = 'ros2msg'
MESSAGE_ENCODING = 'cdr'
# What a client may send on CLIENT_TOPICS: CDR (as ROS 2 clients do) or JSON ({"data": x}).
CLIENT_ENCODINGS = ('cdr', 'json')

_LATCHED = frozenset((topics.CLOT_SHAPE, topics.RIG_MARKERS, topics.CAMERA_INFO,
                      topics.CAMERA_TOP_INFO, topics.ROBOT_DESCRIPTION))
_RELIABLE = frozenset((topics.CLOCK, topics.DIAGNOSTICS, topics.PUMP_CMD_FLOW_RATE,
                       topics.CAMERA_IMAGE, topics.CAMERA_TOP_IMAGE))
# The Python logger of the SDK's WebSocket server (its Rust log, through pyo3-log).
SDK_SERVER_LOGGER = 'foxglove.websocket'
_CDR_HEADERS = (b'\x00\x00', b'\x00\x01')  # plain CDR, big / little endian
_FLOAT64 = {b'\x00\x00': struct.Struct('>d'), b'\x00\x01': struct.Struct('<d')}


def bridge_topics() -> dict[str, str]:
    """Return topic -> ROS type of every channel the bridge serves (the rig's topics)."""
    table = dict(topics.RIG_TOPIC_TYPES)
    table[topics.CAMERA_TOP_IMAGE] = table[topics.CAMERA_IMAGE]
    table[topics.CAMERA_TOP_INFO] = table[topics.CAMERA_INFO]
    return table


def topic_qos(topic: str) -> QoSProfile:
    """Return the QoS of ``topic``'s publishers (a latched subscription for latched topics)."""
    if topic == topics.TF_STATIC:  # one latched message per publisher, kept like tf2 does
        return TF_STATIC_LISTENER_QOS
    if topic in _LATCHED:
        return qos.LATCHED_QOS
    if topic in _RELIABLE:
        return qos.RELIABLE_QOS
    return qos.STATE_QOS


def flow_command(encoding: str, data: bytes) -> float:
    """Return the flow (ml/h) of a client's message on the flow command topic.

    ``encoding`` is the client channel's: ``cdr`` (a serialised std_msgs/Float64) or ``json``
    (``{"data": 12.5}``). Raises ValueError with a one-line reason for anything else, and for
    a flow the pump would refuse (the pump's own range, :class:`SyringePumpParameters`).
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
    hint, _, setting = settings_of(SyringePumpParameters)['flow_rate_ml_per_h']
    reason = check_value('flow_rate_ml_per_h', hint, value, setting)[1]
    if reason is not None or not math.isfinite(value):
        raise ValueError(reason or f'flow_rate_ml_per_h = {value} is not finite')
    return value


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
    (``reason``: what the SDK refused, from its log).
    """

    kind: str
    client: int
    channel: int
    data: bytes = b''
    info: ClientChannelInfo | None = None
    reason: str = ''


class _SdkLogHandler(logging.Handler):
    """Queue what the SDK's server logs at WARNING and above (invalid client messages)."""

    def __init__(self, put: Callable[[Event], None]) -> None:
        super().__init__(logging.WARNING)
        self._put = put

    def emit(self, record: logging.LogRecord) -> None:
        try:
            reason = record.getMessage()
        except Exception:  # noqa: BLE001 - a log record must never raise here
            reason = str(record.msg)
        self._put(Event('refused', 0, 0, reason=reason))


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

    def attach_log(self) -> None:
        """Start queueing the SDK server's warnings and errors."""
        logging.getLogger(SDK_SERVER_LOGGER).addHandler(self._log_handler)

    def detach_log(self) -> None:
        """Stop queueing the SDK server's warnings and errors."""
        logging.getLogger(SDK_SERVER_LOGGER).removeHandler(self._log_handler)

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


def sdk_listener() -> BridgeListener:
    """Return a BridgeListener that is also the SDK's ``ServerListener`` (imports the SDK).

    Subclassing the SDK's Protocol keeps its default methods for the events the bridge does
    not handle.
    """
    from foxglove.websocket import ServerListener

    class SdkBridgeListener(BridgeListener, ServerListener):
        """BridgeListener, registered with the SDK's server."""

    return SdkBridgeListener()
