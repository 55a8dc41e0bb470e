"""``recorder``: writes every rig topic to one rosbag2-compatible MCAP file per run.

Topics (subscribed, serialised bytes, no decoding): every name in parameter ``topics``
(default: all of :data:`clot_ros.ros.topics.RIG_TOPIC_TYPES`), plus ``/parameter_events``
(decoded, for the run's parameters). Published: ``/diagnostics`` (recorder state, 1 Hz wall).

Parameters (all read-only): :class:`clot_ros.rig.parameters.RecorderParameters`
(``output_dir``, ``topics``, ``flush_interval_s``: simulated seconds per chunk, the most a
SIGKILL can lose; ``compression``: ``none`` as in rosbag2, ``zstd``, ``lz4``).

QoS: like rosbag2, reliability and durability follow what the publishers offer (reliable /
transient-local only if every publisher offers it); before any publisher is known it
subscribes reliable + volatile, which matches the rig's publishers. History is keep-last with a
deep queue (1000) so that bursts of a rig running as fast as possible are never overwritten.

Log time (and MCAP publish time) is simulated time in ns: the message's own stamp when its
first field is a std_msgs/Header or a Time (``/clock``, stamped messages; a zero stamp more
than 1 s into the run counts as no stamp), otherwise the latest ``/clock`` the recorder has
handled (:class:`clot_ros.log.timeline.SimTimeline`; the node's clock with ``use_sim_time``
when ``/clock`` is not recorded). MCAP ``sequence`` is 0, as in rosbag2.

Executors: under rclpy's EventsExecutor (sim_node) messages arrive in publication order. Under
the Single/MultiThreadedExecutor, which take one message per subscription per wait, each
callback drains its subscription's queue, so a rig bursting in the same executor overflows
nothing.

The file is opened once the magnet driver's ``frequency_hz`` is known (its name shows it), at
the latest after ~0.5 s of simulated or 2 s of wall time (messages until then are held in
memory); a log opened before the frequency was known is renamed when it comes in. Parameters
of every node are collected from their parameter services and from ``/parameter_events`` and
written as a ``parameters`` MCAP metadata record whenever they change.

A full disk or any other I/O error while writing stops the recording, never the process with a
traceback: the file is cut after its last whole record and closed with what still fits (the
chunk in progress, the parameters, the summary: :meth:`clot_ros.log.writer.LogWriter.abort`),
so that it reads up to the last message that reached the disk; a file that no message reached
is removed. One ERROR log line and an ERROR ``/diagnostics`` status (``recorder``) name the
file and the simulated time it reads to; :attr:`RecorderNode.stopped_future` completes (the
run ends: sim_node and the standalone recorder exit 1). The recorder does not start (exit 2)
when ``output_dir`` has less than :data:`MIN_FREE_BYTES` free.
"""

from collections.abc import Callable, Sequence
from datetime import datetime, timezone
import functools
import os
from pathlib import Path
import shutil
import sys
import time
from typing import Any, BinaryIO, cast

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import ParameterEvent
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_parameter_events,
)
from rclpy.subscription import Subscription
from rclpy.task import Future

from clot_ros.log import msgdefs
from clot_ros.log.timeline import SimTimeline
from clot_ros.log.writer import (
    LogWriter,
    create_log_file,
    info_record,
    rename_log_file,
    write_parameters,
    write_rig,
)
from clot_ros.rig.parameters import RecorderParameters
from clot_ros.ros.cdr import header_stamp_ns
from clot_ros.ros.messages import diagnostic_array, diagnostic_status
from clot_ros.ros.parameters import NodeParameters, param_specs, use_sim_time_by_default
from clot_ros.ros.qos import DEEP_QUEUE_DEPTH, RELIABLE_QOS
from clot_ros.ros.rclpy_internals import ExecutorAwareNode, delivers_message_info
from clot_ros.ros.remote_parameters import RemoteParameters, to_python
from clot_ros.ros.rig_file import RunRig, run_rig
from clot_ros.ros.runner import StartupError, run_nodes
from clot_ros.ros.topics import (
    CLOCK,
    DIAGNOSTICS,
    PARAMETER_EVENTS,
    RIG_TOPIC_TYPES,
    relative,
    rig_name,
)

NODE_NAME = 'recorder'
STATUS_NAME = f'{NODE_NAME}: log'  # diagnostics names are `node: task`
DRAIN_LIMIT = 10000
HOUSEKEEPING_PERIOD_S = 0.05
DIAGNOSTICS_PERIOD_S = 1.0
FSYNC_PERIOD_S = 1.0
OPEN_AFTER_WALL_S = 2.0
MAGNET_DRIVER = 'magnet_driver'  # in the recorder's namespace
# The recorder does not start with less free space than this in output_dir (a 60 s run of
# sim_node writes about 17 MB; this only refuses a disk that is already full).
MIN_FREE_BYTES = 1024 * 1024
# Wall seconds a node has to answer for its parameters (asked again at the next query if not).
PARAMETER_TIMEOUT_S = 10.0


def _qos_for_offers(offers: Sequence[QoSProfile]) -> QoSProfile:
    reliable = all(q.reliability == ReliabilityPolicy.RELIABLE for q in offers)
    latched = bool(offers) and all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL
                                   for q in offers)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=DEEP_QUEUE_DEPTH,
                      reliability=ReliabilityPolicy.RELIABLE if reliable
                      else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                      else DurabilityPolicy.VOLATILE)


class _Topic:
    __slots__ = ('name', 'type', 'cls', 'stamped', 'is_clock', 'subscription', 'qos', 'count',
                 'publishers', 'registered')

    def __init__(self, name: str, type_name: str) -> None:
        self.name = name
        self.type = type_name
        self.cls = msgdefs.message_class(type_name)
        self.stamped = msgdefs.has_header_stamp(type_name)
        self.is_clock = name == CLOCK
        self.subscription: Subscription | None = None
        self.qos: QoSProfile | None = None
        self.count = 0
        self.publishers = 0
        self.registered = False  # has a channel in the open log


OpenLog = Callable[[str, 'float | None', datetime], tuple[Path, BinaryIO]]


class RecorderNode(ExecutorAwareNode):
    """The MCAP recorder; see the module docstring. ``close()`` finalises the file.

    :param open_log: creates the log file (default :func:`clot_ros.log.writer.create_log_file`);
        a test hands in one whose stream fails (a full disk).
    """

    def __init__(self, open_log: OpenLog = create_log_file, rig: RunRig | None = None,
                 **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self._open_log = open_log
        use_sim_time_by_default(self)  # the rig owns /clock; an explicit override wins
        self.rig = run_rig(self, rig)  # the run's rig file: the log's ``rig`` record
        self.params = NodeParameters(self, param_specs(
            RecorderParameters, {'topics': list(RIG_TOPIC_TYPES)}) + self.rig.specs())
        settings = self.params.build(RecorderParameters)
        self.output_dir: str = settings.output_dir
        # Resolved names: a rig topic in the recorder's namespace (its log holds
        # /rigA/robot/pose under -r __ns:=/rigA), global names as they are.
        self.namespace = self.get_namespace()
        self.topic_names: list[str] = [
            self.resolve_topic_name(relative(n) if n in RIG_TOPIC_TYPES else n)
            for n in settings.topics]
        self._driver_fqn = self.resolve_topic_name(MAGNET_DRIVER)
        self._second_clock_warned = False
        self.second_rig = False  # a second /clock publisher was seen (warned once)
        self._clock_went_back = False  # a recorded /clock earlier than one before it
        self.compression: str = settings.compression
        flush_s = settings.flush_interval_s
        self._flush_ns = int(flush_s * 1e9)
        # Fail at start-up, not at the first message, if the logs cannot be written.
        try:
            os.makedirs(self.output_dir, exist_ok=True)
        except OSError as exc:
            raise ValueError(f'output_dir {self.output_dir!r}: {exc.strerror}') from None
        if not os.access(self.output_dir, os.W_OK | os.X_OK):
            raise ValueError(f'output_dir {self.output_dir!r} is not writable')
        free = shutil.disk_usage(self.output_dir).free
        if free < MIN_FREE_BYTES:
            raise StartupError(
                f'output_dir {self.output_dir!r}: no space to record ({free / 1e6:.3f} MB free, '
                f'at least {MIN_FREE_BYTES / 1e6:.3f} MB needed)')

        self.log_path: str | None = None
        self._writer: LogWriter | None = None
        self._pending: list[tuple[str, int, bytes, int]] = []
        self._first_wall: float | None = None
        self._last_open_check = 0.0
        self._ticks = 0
        self._started_at = datetime.now(timezone.utc)
        self._named_frequency: float | None = None
        self.diagnostics_published = 0
        self._events_sub = None
        self._closed = False
        # After a failed write: why (strerror), and the log time the file reads to.
        self.failure: str | None = None
        self.failure_detail = ''
        self.written_until_ns: int | None = None
        self._failed_path = ''
        self.stopped_future = Future()  # completes (with the reason) when recording stops
        self._timeline = SimTimeline()
        self._have_clock = CLOCK in self.topic_names
        self._topics: dict[str, _Topic] = {}
        # Every node's parameters, by fully qualified node name: the log's metadata.
        self.run_parameters: dict[str, dict[str, Any]] = {}
        self._param_from_event: set[tuple[str, str]] = set()
        self._parameters_dirty = False
        self._queried: set[str] = set()
        self._remote = RemoteParameters(self, PARAMETER_TIMEOUT_S)
        self._start_wall = time.monotonic()
        self._last_diag = 0.0
        self._last_fsync = time.monotonic()
        self._synced_count = 0

        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS, RELIABLE_QOS)
        self._events_sub = self.create_subscription(
            ParameterEvent, PARAMETER_EVENTS, self._on_parameter_event,
            qos_profile_parameter_events)
        for name in self.topic_names:
            type_name = RIG_TOPIC_TYPES.get(rig_name(name, self.namespace))
            if type_name is not None:
                self._subscribe(name, type_name)
        self._timer = self.create_timer(HOUSEKEEPING_PERIOD_S, self._housekeeping, clock=steady)
        self.get_logger().info(
            f'recording {len(self.topic_names)} topics to {self.output_dir}/')

    # -- subscriptions ---------------------------------------------------------------------
    def _subscribe(self, name: str, type_name: str) -> None:
        topic = self._topics.get(name)
        if topic is None:
            try:
                msgdefs.message_class(type_name)
            except LookupError:
                self.get_logger().warning(f'cannot record {name}: type {type_name} unknown')
                return
            topic = self._topics[name] = _Topic(name, type_name)
        offers = [i.qos_profile for i in self.get_publishers_info_by_topic(name)]
        qos = _qos_for_offers(offers)
        if topic.subscription is not None:
            self.destroy_subscription(topic.subscription)
        topic.qos = qos
        topic.publishers = len(offers)
        topic.subscription = self.create_subscription(
            msgdefs.message_class(type_name), name,
            self._callback(topic), qos, raw=True)

    def _check_qos(self) -> None:
        for name in self.topic_names:
            topic = self._topics.get(name)
            if topic is None:
                types = dict(self.get_topic_names_and_types()).get(name)
                if types:
                    self._subscribe(name, types[0])
                continue
            offers = [i.qos_profile for i in self.get_publishers_info_by_topic(name)]
            topic.publishers = len(offers)
            if not offers:
                continue
            wanted = _qos_for_offers(offers)
            assert topic.qos is not None  # _subscribe() sets it for every topic it keeps
            incompatible = (topic.qos.reliability == ReliabilityPolicy.RELIABLE
                            and wanted.reliability != ReliabilityPolicy.RELIABLE)
            # Latched data published before we matched: re-subscribe transient-local, but only
            # while nothing arrived (re-subscribing later would record the latched sample twice).
            missed_latched = (wanted.durability == DurabilityPolicy.TRANSIENT_LOCAL
                              and topic.qos.durability != DurabilityPolicy.TRANSIENT_LOCAL
                              and topic.count == 0)
            if incompatible or missed_latched:
                self._subscribe(name, topic.type)

    # -- messages --------------------------------------------------------------------------
    def _on_message(self, topic: _Topic, data: bytes) -> None:
        # One-argument callback: rclpy's EventsExecutor (sim_node's) takes no MessageInfo,
        # and hands messages over in arrival order (the latest /clock is the right one).
        self._handle(topic, data, None)

    def _on_message_info(self, topic: _Topic, data: bytes, info: dict) -> None:
        # Under a wait-set executor: the source timestamp places the message on the timeline.
        self._handle(topic, data, info)
        self._drain(topic)

    def _callback(self, topic: _Topic) -> Callable[..., None]:
        if self._drains():
            return lambda data, info, _t=topic: self._on_message_info(_t, data, info)
        return lambda data, _t=topic: self._on_message(_t, data)

    def on_executor_changed(self, executor: Any) -> None:
        # rclpy reads a callback's signature whenever it is set: pick the form that this
        # executor supports before the first message arrives.
        for topic in getattr(self, '_topics', {}).values():
            if topic.subscription is not None:
                topic.subscription.callback = self._callback(topic)

    def _drains(self) -> bool:
        """Whether to drain queues: only under rclpy's wait-set executors.

        rclpy's Single/MultiThreadedExecutor hand a subscription one message per wait, so a rig
        running as fast as it can in the same executor (a burst per timer call) would overflow
        the queues; the EventsExecutor hands over every message in arrival order (draining
        there would only break that order).
        """
        return delivers_message_info(self.executor)

    def _take(self, topic: _Topic) -> tuple[bytes, dict[str, int]] | None:
        handle = getattr(topic.subscription, 'handle', None)
        if handle is None:
            return None
        try:
            with handle:
                return handle.take_message(topic.cls, True)
        except Exception:  # noqa: BLE001 - destroyed meanwhile, or an rclpy without take
            return None

    def _drain(self, topic: _Topic) -> None:
        for _ in range(DRAIN_LIMIT):
            taken = self._take(topic)
            if taken is None:
                return
            self._handle(topic, taken[0], taken[1])

    def _handle(self, topic: _Topic, data: bytes, info: dict[str, int] | None) -> None:
        # The hot path (every message of the rig): few attribute look-ups, no allocations
        # beyond the record itself.
        if self._closed:
            return
        source_ns = info.get('source_timestamp') or 0 if info else 0
        t_ns = -1
        if topic.stamped:
            stamp_ns = header_stamp_ns(data)
            if stamp_ns is not None:
                t_ns = stamp_ns
                if topic.is_clock:
                    if t_ns < self._timeline.sim_ns:
                        self._clock_went_back = True  # two clocks interleave (or a restart)
                    self._timeline.on_clock(t_ns, source_ns)
                elif self._timeline.is_unstamped(t_ns):
                    t_ns = -1  # a zero stamp long after the start: the publisher does not stamp
        if t_ns < 0:
            t_ns = self._sim_time_of(source_ns)
        topic.count += 1
        writer = self._writer
        if writer is not None:
            try:  # free unless it raises (Python >= 3.11)
                if not topic.registered:
                    self._register(topic)
                # MCAP sequence 0: rosbag2 writes 0; the EventsExecutor gives no publisher
                # sequence numbers.
                writer.write(topic.name, t_ns, data, t_ns, 0)
            except OSError as exc:
                self._stop_recording(exc)
        else:
            if self._first_wall is None:
                self._first_wall = time.monotonic()
            self._pending.append((topic.name, t_ns, data, 0))
            if abs(t_ns - self._pending[0][1]) >= self._flush_ns:
                self._try_open()

    def _sim_time_of(self, source_ns: int) -> int:
        """Return the simulated time at which a message without a stamp was published."""
        if not self._have_clock:
            return self.get_clock().now().nanoseconds
        clock = self._topics.get(CLOCK)
        if clock is not None and self._timeline.newer_than_clock(source_ns):
            self._drain(clock)  # its /clock may still be queued
        return self._timeline.sim_time_of(source_ns)

    def _register(self, topic: _Topic) -> None:
        """Add ``topic``'s channel to the log (at its first message in this file)."""
        name = topic.name
        writer = self._writer
        assert writer is not None  # called once the log is open (_handle(), _open())
        if writer.channel_id(name) is None:
            infos = self.get_publishers_info_by_topic(name)
            # The publishers' hash as discovered (rosbag2's source), else the installed one.
            hashes = {str(i.topic_type_hash) for i in infos} - {'', 'INVALID'}
            writer.add_channel(name, topic.type,
                               [i.qos_profile for i in infos] or [topic.qos],
                               type_hash=hashes.pop() if len(hashes) == 1 else None)
        topic.registered = True

    def _write(self, name: str, t_ns: int, data: bytes, seq: int) -> None:
        topic = self._topics[name]
        if not topic.registered:
            self._register(topic)
        writer = self._writer
        assert writer is not None  # called by _open() once the log is open
        writer.write(name, t_ns, data, t_ns, seq)

    # -- the file --------------------------------------------------------------------------
    def _frequency_hz(self) -> float | None:
        value = self.run_parameters.get(self._driver_fqn, {}).get('frequency_hz')
        return float(value) if isinstance(value, (int, float)) else None

    def _try_open(self) -> None:
        """Open the file once its name can show the frequency, or no driver will tell it."""
        now = time.monotonic()
        if now - self._last_open_check < 0.01:
            return
        self._last_open_check = now
        if self._frequency_hz() is None and self._events_sub is not None and self._drains():
            handle = self._events_sub.handle
            for _ in range(DRAIN_LIMIT):  # declarations may still be queued
                with handle:
                    taken = handle.take_message(ParameterEvent, False)
                if taken is None:
                    break
                self._on_parameter_event(taken[0])
        assert self._first_wall is not None  # _handle() sets it before it calls us
        if self._frequency_hz() is not None or now - self._first_wall >= OPEN_AFTER_WALL_S:
            self._open()
            return
        names = {(ns.rstrip('/') + '/' + n) for n, ns in self.get_node_names_and_namespaces()}
        if self._driver_fqn not in names:
            self._open()

    def _open(self) -> None:
        if self._writer is not None or self._closed:
            return
        self._named_frequency = self._frequency_hz()
        try:
            path, stream = self._open_log(self.output_dir, self._named_frequency,
                                          self._started_at)
        except OSError as exc:
            self._stop_recording(exc)
            return
        self.log_path = str(path)
        try:
            writer = LogWriter(stream, flush_interval_ns=self._flush_ns,
                               compression=self.compression)
        except OSError as exc:  # not even the header fits: the file is removed
            stream.close()
            self._stop_recording(exc)
            return
        self._writer = writer
        try:
            writer.add_metadata('clot_ros', info_record({
                'recorder_node': self.get_fully_qualified_name(),
                'namespace': self.namespace,
                'topics': self.topic_names,
                'log_time': 'simulated time (ns)',
            }))
            write_rig(writer, self.rig.path, self.rig.mapping())
            if self.run_parameters:
                write_parameters(writer, self.run_parameters)
                self._parameters_dirty = False
            pending, self._pending = self._pending, []
            for name, t_ns, data, seq in pending:
                self._write(name, t_ns, data, seq)
        except OSError as exc:
            self._stop_recording(exc)
            return
        self.get_logger().info(f'recording to {self.log_path}')

    def _stop_recording(self, exc: OSError) -> None:
        """Stop recording after a failed write (a full disk): keep what the file holds, say why.

        Never raises: called from subscription callbacks, the timer and ``close()``.
        """
        if self.failure is not None:
            return
        self._closed = True
        self._pending = []
        reason = exc.strerror or str(exc) or type(exc).__name__
        path = self.log_path
        writer = self._writer
        last_ns = writer.abort(self.run_parameters) if writer is not None else None
        if path is None:
            where = f'no log could be created in {self.output_dir}'
        elif last_ns is None:
            try:
                os.unlink(path)
                where = f'{path} removed (no message had reached it)'
            except OSError:
                where = f'{path} holds no message'
            self.log_path = None
        else:
            complete = writer is not None and writer.complete
            summary = 'with its summary' if complete else 'without summary'
            where = f'{path} reads to {last_ns / 1e9:.3f} s of simulated time ({summary})'
        self.failure = reason
        self.failure_detail = where
        self.written_until_ns = last_ns
        self._failed_path = path or ''
        text = f'recording stopped: {reason}; {where}'
        if self.context.ok():
            self.get_logger().error(text)
            self._last_diag = time.monotonic()
            self._publish_diagnostics(self._last_diag)
        else:  # after a shutdown (close()), rosout and /diagnostics are gone
            print(f'[ERROR] [{self.get_name()}]: {text}', file=sys.stderr)
        if not self.stopped_future.done():
            self.stopped_future.set_result(reason)

    def close(self) -> None:
        """Finalise the log (summary, index, parameters); idempotent.

        A run stopped before any message arrived (Ctrl-C during start-up) leaves no file.
        """
        if self._closed:
            return
        try:
            if self._writer is None and self._pending:
                self._open()
            if self._closed:  # opening it failed (_stop_recording)
                return
            self._closed = True
            if self._writer is not None:
                try:
                    write_parameters(self._writer, self.run_parameters)
                    self._writer.close()
                except OSError as exc:
                    self._stop_recording(exc)
                    return
                if self.context.ok():  # after a signal, rosout is gone
                    self.get_logger().info(
                        f'closed {self.log_path}: {self._writer.message_count} messages')
        finally:
            self._closed = True

    def discard(self) -> None:
        """Close and remove the log: the run never started (robot_sim refused to).

        What it may hold came from another rig on the domain (its /clock, /diagnostics).
        """
        if self._closed:
            return
        self._closed = True
        self._pending = []
        if self._writer is not None:
            try:
                self._writer.close()
            except OSError:
                pass  # the file goes anyway
        if self.log_path is not None:
            try:
                os.unlink(self.log_path)
            except OSError:
                pass
            self.log_path = None

    def destroy_node(self) -> None:
        self.close()
        super().destroy_node()

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self._topics.values())

    def counts(self) -> dict[str, int]:
        """Messages received per topic so far."""
        return {name: t.count for name, t in self._topics.items()}

    # -- parameters ------------------------------------------------------------------------
    def _check_second_rig(self) -> None:
        """Warn once when two rigs share this ROS domain: two /clock publishers, both ticking.

        A second publisher that the graph lists is not enough (a participant that is gone can
        stay listed for seconds): the recorded /clock must also have gone back in time, which
        one clock never does and two interleaved always do.
        """
        if self._second_clock_warned or not self._have_clock or not self._clock_went_back:
            return
        clocks = self.count_publishers(CLOCK)
        if clocks > 1:
            self._second_clock_warned = True
            self.second_rig = True
            self.get_logger().warning(
                f'{clocks} publishers of {CLOCK}: a second rig runs on this ROS domain '
                f'(ROS_DOMAIN_ID); simulated time is domain-wide, so the log mixes both '
                f'clocks. Run one rig per ROS_DOMAIN_ID.')

    def _is_rig_node(self, fqn: str) -> bool:
        """Whether ``fqn`` is a node of this rig: in the recorder's namespace, not hidden.

        Hidden nodes (a name starting with ``_``: ros2cli's ``/_ros2cli_*``) and the nodes of a
        rig in another namespace are not part of the run's parameters.
        """
        namespace, _, name = fqn.rpartition('/')
        return not name.startswith('_') and (namespace or '/') == self.namespace

    def _on_parameter_event(self, event: ParameterEvent) -> None:
        node = event.node
        if not self._is_rig_node(node):
            return
        params = self.run_parameters.setdefault(node, {})
        for p in list(event.new_parameters) + list(event.changed_parameters):
            params[p.name] = to_python(p)
            self._param_from_event.add((node, p.name))
        for p in event.deleted_parameters:
            params.pop(p.name, None)
        self._parameters_dirty = True

    def _query_parameters(self) -> None:
        me = self.get_fully_qualified_name()
        for name, namespace in self.get_node_names_and_namespaces():
            fqn = (namespace.rstrip('/') + '/' + name) if namespace else '/' + name
            if fqn in self._queried or not self._is_rig_node(fqn):
                continue
            if fqn == me:
                self._queried.add(fqn)
                names = self.list_parameters([], 0).names
                self.run_parameters[me] = {p.name: to_python(p.to_parameter_msg())
                                           for p in self.get_parameters(names)}
                self._parameters_dirty = True
                continue
            self._queried.add(fqn)
            self._remote.get_node(fqn, functools.partial(self._on_parameters, fqn))

    def _on_parameters(self, fqn: str, values: dict[str, Any], refused: list[str]) -> None:
        if refused:  # not ready yet, or no answer in time: asked again at the next query
            self._queried.discard(fqn)
            return
        params = self.run_parameters.setdefault(fqn, {})
        for name, value in values.items():
            if (fqn, name) not in self._param_from_event:  # an event is newer than this reply
                params[name] = value
        self._parameters_dirty = True

    # -- housekeeping (steady clock) -------------------------------------------------------
    def _housekeeping(self) -> None:
        if not self.context.ok():
            return
        now = time.monotonic()
        if self._closed:
            if self.failure is not None and now - self._last_diag >= DIAGNOSTICS_PERIOD_S:
                self._last_diag = now
                self._publish_diagnostics(now)  # the ERROR status, for late subscribers
            return
        self._ticks += 1
        # Graph queries cost CPU in sim_node's one thread: parameters every 0.2 s, QoS 0.5 s.
        if self._ticks % 4 == 1:
            self._remote.expire()
            self._query_parameters()
        if self._ticks % 10 == 1:
            self._check_qos()
            self._check_second_rig()
        if self._writer is None and self._pending and (
                self._frequency_hz() is not None
                or now - (self._first_wall or now) >= OPEN_AFTER_WALL_S):
            self._open()
        writer = self._writer
        if writer is not None and self._named_frequency is None \
                and self._frequency_hz() is not None:
            # Opened before the driver's parameters came in (another process): fix the name.
            self._named_frequency = self._frequency_hz()
            assert self.log_path is not None  # _open() set it with the writer
            try:
                self.log_path = str(rename_log_file(self.log_path, self._named_frequency,
                                                    self._started_at))
                self.get_logger().info(f'renamed the log to {self.log_path}')
            except OSError as exc:  # the data is safe under its first name: keep it
                self.get_logger().warning(f'cannot rename {self.log_path}: {exc.strerror}')
        if writer is not None:
            try:
                if self._parameters_dirty:
                    write_parameters(writer, self.run_parameters)
                    self._parameters_dirty = False
                if now - self._last_fsync >= FSYNC_PERIOD_S:
                    # Wall-clock bound for a stalled sim and for power loss: flush + fsync.
                    if writer.message_count != self._synced_count:
                        writer.flush(fsync=True)
                        self._synced_count = writer.message_count
                    self._last_fsync = now
            except OSError as exc:
                self._stop_recording(exc)
                return
        if now - self._last_diag >= DIAGNOSTICS_PERIOD_S:
            self._last_diag = now
            self._publish_diagnostics(now)

    def _publish_diagnostics(self, now: float) -> None:
        writer = self._writer
        message = 'waiting for the first messages' if writer is None else 'recording'
        level = DiagnosticStatus.OK
        elapsed = max(now - self._start_wall, 1e-9)
        values = {
            'path': self.log_path or '',
            'messages': self.message_count,
            'messages_per_s': round(self.message_count / elapsed, 1),
            'megabytes': round((writer.bytes_written if writer else 0) / 1e6, 3),
            'topics_with_data': sum(1 for t in self._topics.values() if t.count),
        }
        if self.failure is not None:
            level = DiagnosticStatus.ERROR
            message = f'recording stopped: {self.failure}; {self.failure_detail}'
            values['path'] = self._failed_path
            values['error'] = self.failure
            values['written_until_s'] = '' if self.written_until_ns is None \
                else f'{self.written_until_ns / 1e9:.3f}'
        status = diagnostic_status(STATUS_NAME, 'clot_ros', level, message, values)
        self._diag_pub.publish(diagnostic_array(self.get_clock().now().nanoseconds, [status]))
        self.diagnostics_published += 1


def main(args: list[str] | None = None) -> int:
    """Record until Ctrl-C / SIGTERM (the shared rig main); the log is finalised on the way out.

    A failed write (a full disk) ends the run too: exit status 1 (2: no space at start).
    """
    def report_log(nodes: Sequence[Node], completed: bool) -> None:
        recorder = nodes[0]
        if isinstance(recorder, RecorderNode) and recorder.log_path:
            print(f'recorder: log {recorder.log_path}', file=sys.stderr)

    def stopped(nodes: Sequence[Node]) -> Future:
        return cast(RecorderNode, nodes[0]).stopped_future  # main builds only the recorder

    def exit_code(nodes: Sequence[Node]) -> int:
        return 1 if cast(RecorderNode, nodes[0]).failure is not None else 0

    return run_nodes(NODE_NAME, lambda context: [RecorderNode(context=context)], args,
                     done=stopped, finish=report_log, exit_code=exit_code)


if __name__ == '__main__':
    sys.exit(main())
