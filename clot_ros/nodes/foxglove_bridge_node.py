"""``foxglove_bridge``: the rig's topics on a Foxglove WebSocket server (``foxglove-sdk``).

Off by default (``foxglove_port`` -1: no server, no subscriptions, no timers; sim_node always
builds it). With ``foxglove_port`` >= 0 it serves the Foxglove WebSocket protocol (subprotocol
``foxglove.sdk.v1``) on ``foxglove_host``:``foxglove_port`` (0: a free port, logged as
``foxglove_bridge: serving ws://HOST:PORT``):

- every rig topic (:data:`clot_ros.ros.topics.RIG_TOPIC_TYPES` and the top camera's two) is a
  channel with its ROS 2 type: schema encoding ``ros2msg`` with the concatenated definition
  the recorder writes (:func:`clot_ros.log.msgdefs.full_definition`), message encoding
  ``cdr``, payloads the serialised bytes as received (raw subscriptions, no decoding);
- a ROS topic is subscribed only while a client is subscribed to its channel, with its
  publishers' QoS (latched topics: a transient-local subscription);
- a message's log time is its header stamp (simulated time), else the node's clock (the
  latest ``/clock``); the server time (the latest log time, else the node's clock) is
  broadcast at 10 Hz of simulated time;
- clients drive nothing unless ``foxglove_client_control`` is true (the SDK cannot check a
  connection's ``Origin``: any local process or web page could otherwise drive the rig);
  then they may publish on the command topics of ``foxglove_writable`` (default both of
  :data:`clot_ros.ros.foxglove.CLIENT_TOPICS`: ``/pump/cmd_flow_rate_ml_per_h``,
  ``/magnets/cmd_frequency_hz``; CDR std_msgs/Float64 or JSON ``{"data": 12.5}``), the value
  checked against the range of the parameter it commands before it is sent on, and set the
  parameters ``foxglove_writable`` names (default none);
- Foxglove's Parameters panel gets every node's parameters (``/node.name``), and sets the
  writable ones, through the nodes' own parameter services
  (:mod:`clot_ros.ros.remote_parameters`), so ranges and read-only flags hold; a refusal
  comes back as the running value, and the reason as a server status (warning) to the
  clients; changes (``/parameter_events``) reach the clients subscribed to them;
- one client's requests are bounded (:mod:`clot_ros.ros.foxglove`: names per parameter
  request, advertised channels, commands per second); a ROS subscription outlives its last
  client by ``UNSUBSCRIBE_LINGER_S``, so subscribe/unsubscribe churn costs nothing; refusals
  are logged (and sent on ``/diagnostics`` at once) at most once per
  ``REFUSAL_LOG_PERIOD_S``, the next line counting the ones in between;
- anything wrong a client sends (an unknown topic, bad data, an out-of-range value) is
  refused, the rig runs on, and ``/diagnostics`` (``foxglove_bridge: server``) says WARN with
  the reason at once; otherwise OK at 1 Hz with the URL and the subscribed topics;
- a client too slow for what it subscribed to loses its oldest messages beyond
  ``foxglove_queue_limit`` (the SDK never blocks the rig); ``foxglove_bridge: clients`` on
  ``/diagnostics`` lists the connected clients and says WARN, naming the client, for
  :data:`DROPS_HOLD_S` after the SDK reports its outbox full (the SDK counts no messages).

Parameters: :class:`clot_ros.rig.parameters.FoxgloveBridgeParameters`, all read-only.
"""

import sys
import time
from typing import Any, cast

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import ParameterEvent
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import qos_profile_parameter_events
from rclpy.subscription import Subscription
from std_msgs.msg import Float64

from clot_ros.log import msgdefs
from clot_ros.rig.parameters import FOXGLOVE_PORT_OFF, FoxgloveBridgeParameters
from clot_ros.ros import qos, rclpy_internals, topics
from clot_ros.ros.cdr import header_stamp_ns
from clot_ros.ros.foxglove import (
    CLIENT_ENCODINGS,
    CLIENT_TOPICS,
    MAX_CLIENT_CHANNELS,
    MAX_COMMANDS_PER_S,
    MAX_PARAMETER_NAMES,
    MESSAGE_ENCODING,
    PARAMETER_TIMEOUT_S,
    REFUSAL_LINES_BURST,
    REFUSAL_LOG_PERIOD_S,
    SCHEMA_ENCODING,
    UNSUBSCRIBE_LINGER_S,
    ClientChannelInfo,
    Event,
    ParameterRequest,
    RateLimit,
    bridge_topics,
    command_value,
    sdk_listener,
    sdk_parameter,
    topic_qos,
    writable_surface,
)
from clot_ros.ros.messages import diagnostic_array, diagnostic_status
from clot_ros.ros.parameters import NodeParameters, param_specs, use_sim_time_by_default
from clot_ros.ros.remote_parameters import RemoteParameters, Value, full_name, to_python
from clot_ros.ros.runner import StartupError, run_single

NODE_NAME = 'foxglove_bridge'
STATUS_NAME = f'{NODE_NAME}: server'
CLIENTS_STATUS_NAME = f'{NODE_NAME}: clients'
PARAMETER_EVENTS = '/parameter_events'  # rclpy's, every node publishes its changes there
DROPS_HOLD_S = 30.0  # wall seconds a client's drops stay WARN: the SDK reports once per 30 s
HARDWARE_ID = 'foxglove_websocket'
# Server time: broadcast with the forwarded messages, at most every TIME_PERIOD_NS of simulated
# time; the timer (node clock, 1 Hz simulated) also sends it, with the diagnostics, so that a
# client subscribed to nothing sees time move. A faster timer cost the rig ~6 % at
# real_time_factor 0 with no client at all (250 callbacks per wall second at 25x).
TIMER_PERIOD_S = 1.0
EVENT_POLL_S = 0.02  # wall seconds between looks at the clients' queued events
TIME_PERIOD_NS = 100_000_000


class _Topic:
    """A served topic: its Foxglove channel, the clients subscribed, the ROS subscription."""

    def __init__(self, name: str, type_name: str, channel: Any) -> None:
        self.name = name
        self.type_name = type_name
        self.stamped = msgdefs.has_header_stamp(type_name) or name == topics.CLOCK
        self.channel = channel
        self.clients: set[int] = set()
        self.subscription: Subscription | None = None
        self.idle_since: float | None = None  # wall s the last client left (subscribed)


class FoxgloveBridgeNode(Node):
    """The Foxglove bridge; see the module docstring for topics and parameters."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        # use_sim_time is settled before the parameters are declared (NodeParameters), and
        # only when the bridge is on: off, its clock drives nothing (sim_node shares /clock).
        port = rclpy_internals.parameter_overrides(self).get('foxglove_port')
        if port is not None and port.value != FOXGLOVE_PORT_OFF:
            use_sim_time_by_default(self)
        self.params = NodeParameters(self, param_specs(FoxgloveBridgeParameters))
        self.settings = self.params.build(FoxgloveBridgeParameters)
        try:
            self._writable_topics, self._writable_parameters = writable_surface(
                self.settings.foxglove_writable)
        except ValueError as exc:
            raise StartupError(f'{NODE_NAME}: {exc}') from None
        self._control = self.settings.foxglove_client_control
        self.server: Any = None
        self.port: int | None = None
        self.url = ''
        self.rejected = 0
        self.last_rejection = ''
        self._new_rejection = False
        self._ticks = 0
        self._time_sent_ns = -TIME_PERIOD_NS
        self._topics: dict[int, _Topic] = {}
        self._client_channels: dict[tuple[int, int], ClientChannelInfo] = {}
        self._addresses: set[str] = set()  # connected clients (host:port, from the SDK)
        self._drops: dict[str, tuple[int, float]] = {}  # address -> (reports, last, wall s)
        self._param_names: set[str] = set()  # parameters clients watch for updates
        self._command_limits: dict[int, RateLimit] = {}  # client -> its commands' bucket
        self._refusal_lines = RateLimit(1.0 / REFUSAL_LOG_PERIOD_S, REFUSAL_LINES_BURST)
        self._logged_at = 0.0  # wall s of the last refusal line
        self._refusal_line = ''  # that line
        self._unlogged = 0  # refusals since that line
        self._lingering = False  # a subscription waits for its linger time to end
        if self.settings.foxglove_port == FOXGLOVE_PORT_OFF:
            return  # off: the rig pays nothing
        try:  # the SDK only where the bridge serves: the rig runs without it
            import foxglove
            from foxglove.websocket import Capability, ServerListener
        except ModuleNotFoundError as exc:
            raise StartupError(f'{NODE_NAME}: foxglove_port needs the foxglove-sdk package '
                               f'(pip install foxglove-sdk==0.30.3): {exc}') from None
        self._listener = sdk_listener()
        self._pub_cmd = {
            topic: self.create_publisher(Float64, topics.relative(topic), qos.of(topic))
            for topic in CLIENT_TOPICS}
        self._remote = RemoteParameters(self, PARAMETER_TIMEOUT_S)
        # Subscribed from the start (a rare topic): matched before a client watches a value.
        self.create_subscription(ParameterEvent, PARAMETER_EVENTS, self._on_parameter_event,
                                 qos_profile_parameter_events)
        self._pub_diagnostics = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS,
                                                      qos.of(topics.DIAGNOSTICS))
        self._fox_context = foxglove.Context()
        for name, type_name in bridge_topics().items():
            schema = foxglove.Schema(name=type_name, encoding=SCHEMA_ENCODING,
                                     data=msgdefs.full_definition(type_name).encode())
            channel = foxglove.Channel(name, schema=schema, message_encoding=MESSAGE_ENCODING,
                                       context=self._fox_context)
            self._topics[channel.id()] = _Topic(name, type_name, channel)
        self._listener.attach_log()  # before the server: its log bridge reads levels once
        try:
            self.server = foxglove.start_server(
                name=NODE_NAME, host=self.settings.foxglove_host,
                port=self.settings.foxglove_port,
                capabilities=[*([Capability.ClientPublish]
                                if self._control and self._writable_topics else []),
                              Capability.Time, Capability.Parameters],
                # sdk_listener() subclasses the SDK's ServerListener (typed as ours here)
                server_listener=cast('ServerListener', self._listener),
                supported_encodings=list(CLIENT_ENCODINGS),
                context=self._fox_context, message_backlog_size=self.settings.foxglove_queue_limit)
        except Exception as exc:  # the SDK raises its own error types (e.g. address in use)
            self._listener.detach_log()
            raise StartupError(f'{NODE_NAME}: cannot serve on {self.settings.foxglove_host}:'
                               f'{self.settings.foxglove_port}: {exc}') from None
        self.port = int(self.server.port)
        self.url = f'ws://{self.settings.foxglove_host}:{self.port}'
        control = (f'clients may publish on {", ".join(sorted(self._writable_topics))} and '
                   f'set {len(self._writable_parameters)} parameter(s)' if self._control
                   else 'clients watch only (foxglove_client_control false)')
        self.get_logger().info(f'serving {self.url} ({len(self._topics)} channels; '
                               f'{control})')
        self._timer = self.create_timer(TIMER_PERIOD_S, self._on_timer)
        self._events_timer = self.create_timer(
            EVENT_POLL_S, self._on_events, clock=Clock(clock_type=ClockType.STEADY_TIME))

    # --- executor thread ------------------------------------------------------------------
    def _on_events(self) -> None:
        self._remote.expire()
        for event in self._listener.take():
            try:
                self._handle(event)
            except Exception as exc:  # a client must never take the rig down
                self._reject(f'{event.kind} from client {event.client}: {exc}')
        if self._lingering:
            self._end_lingering()
        if self._unlogged and self._refusal_lines.allow():  # the count of a flood, at 1/s
            self._unlogged -= 1  # the last one is the line's own
            self._log_refusal(self.last_rejection)

    def _handle(self, event: Event) -> None:
        if event.kind == 'refused':
            self._reject(event.reason)
        elif event.kind in ('subscribe', 'unsubscribe'):
            topic = self._topics.get(event.channel)
            if topic is None:
                self._reject(f'client {event.client}: {event.kind} to unknown channel '
                             f'{event.channel}')
                return
            if event.kind == 'subscribe':
                topic.clients.add(event.client)
            else:
                topic.clients.discard(event.client)
            self._update_subscription(topic)
        elif event.kind == 'advertise':
            assert event.info is not None
            self._on_advertise(event.client, event.channel, event.info)
        elif event.kind == 'unadvertise':
            self._client_channels.pop((event.client, event.channel), None)
            if not any(client == event.client for client, _ in self._client_channels):
                self._command_limits.pop(event.client, None)
        elif event.kind == 'data':
            self._on_client_data(event)
        elif event.kind in ('get_parameters', 'set_parameters'):
            assert event.request is not None
            self._on_parameter_request(event.client, event.kind, event.request)
        elif event.kind in ('parameters_subscribe', 'parameters_unsubscribe'):
            self._on_parameters_watch(event.kind == 'parameters_subscribe', event.names)
        elif event.kind in ('connected', 'disconnected', 'outbox_full'):
            self._on_client_line(event.kind, event.reason)

    def _on_client_line(self, kind: str, address: str) -> None:
        """Follow the SDK's lines about a client (``reason``: its address)."""
        if kind == 'connected':
            self._addresses.add(address)
        elif kind == 'disconnected':
            self._addresses.discard(address)
            self._drops.pop(address, None)
        else:
            reports = self._drops.get(address, (0, 0.0))[0] + 1
            self._drops[address] = (reports, time.monotonic())
            self.get_logger().warning(
                f'client {address} is too slow: its oldest messages are dropped (more than '
                f'foxglove_queue_limit = {self.settings.foxglove_queue_limit} waiting)')
            self._publish_diagnostics()

    def _on_advertise(self, client: int, channel: int, info: ClientChannelInfo) -> None:
        if not self._control:
            self._reject(f'client {client}: publishing on {info.topic} refused (clients may '
                         'not drive the rig: foxglove_client_control is false)')
            return
        if info.topic not in self._writable_topics:
            self._reject(f'client {client}: publishing on {info.topic} refused (only '
                         f'{", ".join(sorted(self._writable_topics)) or "none"}: '
                         'foxglove_writable)')
            return
        if sum(c == client for c, _ in self._client_channels) >= MAX_CLIENT_CHANNELS:
            self._reject(f'client {client}: more than {MAX_CLIENT_CHANNELS} channels '
                         f'advertised at once; {info.topic} refused')
            return
        self._client_channels[(client, channel)] = info

    def _on_parameter_request(self, client: int, kind: str, request: ParameterRequest) -> None:
        count = len(request.names) + len(request.values)
        if count > MAX_PARAMETER_NAMES:
            request.answer([])
            self._refuse_parameter(f'client {client}: {kind} of {count} parameters refused '
                                   f'(at most {MAX_PARAMETER_NAMES} per request)')
            return

        def done(values: list[Value], refused: list[str]) -> None:
            request.answer(values)
            if kind == 'set_parameters' or request.names:
                for reason in refused:
                    self._refuse_parameter(f'client {client}: {reason}')

        if kind == 'get_parameters':
            self._remote.get(request.names, done)
            return
        allowed = [(n, v) for n, v in request.values
                   if self._control and n in self._writable_parameters]
        denied = [n for n, _ in request.values
                  if not (self._control and n in self._writable_parameters)]
        why = ('clients may not drive the rig: foxglove_client_control is false'
               if not self._control else 'not in foxglove_writable')
        gathered: list[Value] = []
        reasons = [f'{n}: not writable by clients ({why})' for n in denied]
        parts = [2]

        def part(values: list[Value], refused: list[str]) -> None:
            gathered.extend(values)
            reasons.extend(refused)
            parts[0] -= 1
            if parts[0] == 0:
                done(gathered, reasons)

        self._remote.set(allowed, part)
        if denied:  # their running values come back (get of [] would be every parameter)
            self._remote.get(denied, part)
        else:
            part([], [])

    def _refuse_parameter(self, reason: str) -> None:
        """Refuse a parameter request: WARN on /diagnostics, a warning to the clients."""
        from foxglove import StatusLevel
        if self._reject(reason) and self.server is not None:
            self.server.publish_status(f'refused: {reason}', StatusLevel.Warning)

    def _on_parameters_watch(self, subscribe: bool, names: tuple[str, ...]) -> None:
        if subscribe:
            self._param_names.update(names)
        else:
            self._param_names.difference_update(names)

    def _on_parameter_event(self, event: ParameterEvent) -> None:
        if not self._param_names:
            return
        watched = [(name, to_python(p)) for p in (*event.new_parameters,
                                                  *event.changed_parameters)
                   if (name := full_name(event.node, p.name)) in self._param_names]
        if watched and self.server is not None:
            self.server.publish_parameter_values([sdk_parameter(n, v) for n, v in watched])

    def _update_subscription(self, topic: _Topic) -> None:
        if topic.clients:
            topic.idle_since = None
            if topic.subscription is None:
                # Channels carry the rig names (the Foxglove layout's); the ROS topic is
                # resolved in the bridge's namespace.
                topic.subscription = self.create_subscription(
                    msgdefs.message_class(topic.type_name), topics.relative(topic.name),
                    self._forward(topic), topic_qos(topic.name), raw=True)
        elif topic.subscription is not None and topic.idle_since is None:
            topic.idle_since = time.monotonic()  # destroyed once UNSUBSCRIBE_LINGER_S passed
            self._lingering = True

    def _end_lingering(self) -> None:
        """Destroy the subscriptions whose last client left UNSUBSCRIBE_LINGER_S ago."""
        now = time.monotonic()
        self._lingering = False
        for topic in self._topics.values():
            if topic.idle_since is None or topic.subscription is None:
                continue
            if now - topic.idle_since >= UNSUBSCRIBE_LINGER_S:
                self.destroy_subscription(topic.subscription)
                topic.subscription = None
                topic.idle_since = None
            else:
                self._lingering = True

    def _forward(self, topic: _Topic) -> Any:
        log = topic.channel.log
        clock = self.get_clock()

        def callback(data: bytes) -> None:
            stamp = header_stamp_ns(data) if topic.stamped else None
            t_ns = stamp if stamp is not None else clock.now().nanoseconds
            log(data, log_time=t_ns)
            if t_ns >= self._time_sent_ns + TIME_PERIOD_NS:
                self._broadcast_time(t_ns)
        return callback

    def _broadcast_time(self, t_ns: int) -> None:
        if self.server is not None:
            self.server.broadcast_time(t_ns)
            self._time_sent_ns = t_ns

    def _on_client_data(self, event: Event) -> None:
        info = self._client_channels.get((event.client, event.channel))
        if info is None:
            self._reject(f'client {event.client}: data on unadvertised channel {event.channel}')
            return
        if info.topic not in CLIENT_TOPICS:
            self._reject(f'client {event.client}: publishing on {info.topic} refused')
            return
        limit = self._command_limits.setdefault(event.client, RateLimit(MAX_COMMANDS_PER_S))
        if not limit.allow():
            self._reject(f'client {event.client}: {info.topic}: more than '
                         f'{MAX_COMMANDS_PER_S:g} commands per second; dropped')
            return
        try:
            value = command_value(info.topic, info.encoding, event.data)
        except ValueError as exc:
            self._reject(f'client {event.client}: {info.topic}: {exc}')
            return
        self._pub_cmd[info.topic].publish(Float64(data=value))

    def _reject(self, reason: str) -> bool:
        """Count a refusal; log it (and send /diagnostics) unless one was just logged.

        Return whether it was logged (a burst of REFUSAL_LINES_BURST, then at most one line
        per REFUSAL_LOG_PERIOD_S).
        """
        self.rejected += 1
        self.last_rejection = reason
        self._new_rejection = True
        if not self._refusal_lines.allow():
            self._unlogged += 1
            return False
        self._log_refusal(reason)
        return True

    def _log_refusal(self, reason: str) -> None:
        more = f' ({self._unlogged} more refused before it)' if self._unlogged else ''
        self._unlogged = 0
        self._logged_at = time.monotonic()
        self._refusal_line = f'refused: {reason}{more}'
        self.get_logger().warning(self._refusal_line)
        self._publish_diagnostics()

    def _on_timer(self) -> None:
        self._on_events()
        if self.server is None:
            return
        self._broadcast_time(self.get_clock().now().nanoseconds)
        self._publish_diagnostics()
        self._ticks += 1

    def drop_reports(self) -> dict[str, tuple[int, float]]:
        """Return client address -> (times the SDK reported its outbox full, last: wall s)."""
        return dict(self._drops)

    def subscribed_topics(self) -> list[str]:
        """Return the topics subscribed now (those a client is subscribed to)."""
        return sorted(t.name for t in self._topics.values() if t.subscription is not None)

    def _publish_diagnostics(self) -> None:
        subscribed = self.subscribed_topics()
        clients = set().union(*(t.clients for t in self._topics.values()))
        clients.update(client for client, _ in self._client_channels)
        if self._new_rejection:
            level, message = DiagnosticStatus.WARN, self._refusal_line or (
                f'refused: {self.last_rejection}')
        else:
            level = DiagnosticStatus.OK
            message = f'serving {self.url}: {len(subscribed)} topics subscribed'
        self._new_rejection = False
        status = diagnostic_status(STATUS_NAME, HARDWARE_ID, level, message, {
            'url': self.url,
            'clients': str(len(clients)),
            'subscribed_topics': ' '.join(subscribed),
            'refused_inputs': str(self.rejected),
            'last_refused': self.last_rejection})
        self._pub_diagnostics.publish(diagnostic_array(self.get_clock().now().nanoseconds,
                                                       [status, self._clients_status()]))

    def _clients_status(self) -> DiagnosticStatus:
        """``foxglove_bridge: clients``: the connected clients, WARN while one drops."""
        now = time.monotonic()
        dropping = sorted(a for a, (_, last) in self._drops.items()
                          if now - last < DROPS_HOLD_S)
        values = {'connected': ' '.join(sorted(self._addresses)),
                  'queue_limit': str(self.settings.foxglove_queue_limit)}
        for address, (reports, _) in sorted(self._drops.items()):
            values[f'outbox_full {address}'] = str(reports)
        if dropping:
            level = DiagnosticStatus.WARN
            message = (f'dropping messages for slow client(s) {" ".join(dropping)}: more than '
                       f'{self.settings.foxglove_queue_limit} waiting')
        else:
            level = DiagnosticStatus.OK
            message = f'{len(self._addresses)} clients, none dropping'
        return diagnostic_status(CLIENTS_STATUS_NAME, HARDWARE_ID, level, message, values)

    def close(self) -> None:
        """Stop the server (idempotent); the node stays valid until destroyed."""
        server, self.server = self.server, None
        if server is not None:
            self._listener.release()  # no SDK thread may wait on this node while it stops
            self._listener.detach_log()
            server.stop()
            for topic in self._topics.values():
                topic.channel.close()

    def destroy_node(self) -> None:
        """Stop the server, then destroy the node."""
        self.close()
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    sys.exit(run_single(NODE_NAME, FoxgloveBridgeNode, args))


if __name__ == '__main__':
    main()
