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

The node is wiring over small units: the file (:class:`clot_ros.log.run_file.RunFile`:
created at the first message as ``<output_dir>/<UTC start>.mcap``, the parameters record, fsync,
the full-disk stop, the start-up disk guard), the timeline
(:class:`clot_ros.log.timeline.SimTimeline`) and every node's parameters
(:class:`clot_ros.ros.run_parameters.RunParameters`: their services, then
``/parameter_events``), written as a ``parameters`` MCAP metadata record whenever they change.

A full disk or any other I/O error while writing stops the recording, never the process with a
traceback (:class:`~clot_ros.log.run_file.RunFile`: the file reads up to the last message that
reached the disk). One ERROR log line and an ERROR ``/diagnostics`` status (``recorder``) name
the file and the simulated time it reads to; :attr:`RecorderNode.stopped_future` completes (the
run ends: sim_node and the standalone recorder exit 1). The recorder does not start (exit 2)
when ``output_dir`` has less than :data:`clot_ros.log.run_file.MIN_FREE_BYTES` free.
"""

from collections.abc import Callable, Sequence
from datetime import datetime, timezone
import sys
import time
from typing import Any, cast

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription
from rclpy.task import Future

from clot_ros.log import msgdefs
from clot_ros.log.run_file import Failure, OpenLog, RunFile, check_output_dir
from clot_ros.log.timeline import SimTimeline
from clot_ros.log.writer import LogWriter, create_log_file, info_record, write_rig
from clot_ros.rig.parameters import RecorderParameters
from clot_ros.ros.cdr import header_stamp_ns
from clot_ros.ros.messages import diagnostic_array, diagnostic_status
from clot_ros.ros.parameters import NodeParameters, param_specs, use_sim_time_by_default
from clot_ros.ros.qos import DEEP_QUEUE_DEPTH, RELIABLE_QOS
from clot_ros.ros.rclpy_internals import ExecutorAwareNode, delivers_message_info
from clot_ros.ros.rig_file import RunRig, run_rig
from clot_ros.ros.run_parameters import RunParameters
from clot_ros.ros.runner import StartupError, run_nodes
from clot_ros.ros.topics import CLOCK, DIAGNOSTICS, RIG_TOPIC_TYPES, relative, rig_name
from clot_ros.schema import settings_of

NODE_NAME = 'recorder'
STATUS_NAME = f'{NODE_NAME}: log'  # diagnostics names are `node: task`
DRAIN_LIMIT = 10000
HOUSEKEEPING_PERIOD_S = 0.05
DIAGNOSTICS_PERIOD_S = 1.0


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
                 'publishers')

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


class RecorderNode(ExecutorAwareNode):
    """The MCAP recorder; see the module docstring. ``close()`` finalises the file.

    :param open_log: creates the log file (default :func:`clot_ros.log.writer.create_log_file`);
        a test hands in one whose stream fails (a full disk).
    """

    @staticmethod
    def parameter_names() -> frozenset[str]:
        """Its parameters besides the rig file's: known to sim_node with the recorder left out."""
        return frozenset(settings_of(RecorderParameters))

    def __init__(self, open_log: OpenLog = create_log_file, rig: RunRig | None = None,
                 **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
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
        self.compression: str = settings.compression
        try:  # fail at start-up, not at the first message, if no log can be written
            check_output_dir(self.output_dir)
        except ValueError as exc:
            if getattr(exc, 'no_space', False):
                raise StartupError(str(exc)) from None
            raise
        self.file = RunFile(self.output_dir, open_log, datetime.now(timezone.utc),
                            header=self._write_header, channel_of=self._channel_of,
                            on_stop=self._on_stop,
                            flush_interval_ns=int(settings.flush_interval_s * 1e9),
                            compression=self.compression)
        self.second_rig = False  # a second /clock publisher was seen (warned once)
        self._clock_went_back = False  # a recorded /clock earlier than one before it
        self.diagnostics_published = 0
        self.stopped_future = Future()  # completes (with the reason) when recording stops
        self._timeline = SimTimeline()
        self._have_clock = CLOCK in self.topic_names
        self._topics: dict[str, _Topic] = {}
        self.parameters = RunParameters(self)
        self._ticks = 0
        self._start_wall = time.monotonic()
        self._last_diag = 0.0

        self._diag_pub = self.create_publisher(DiagnosticArray, DIAGNOSTICS, RELIABLE_QOS)
        for name in self.topic_names:
            type_name = RIG_TOPIC_TYPES.get(rig_name(name, self.namespace))
            if type_name is not None:
                self._subscribe(name, type_name)
        self._timer = self.create_timer(HOUSEKEEPING_PERIOD_S, self._housekeeping,
                                        clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(
            f'recording {len(self.topic_names)} topics to {self.output_dir}/')

    # -- what the rest of the rig reads ----------------------------------------------------
    @property
    def log_path(self) -> str | None:
        return self.file.path

    @property
    def failure(self) -> str | None:
        """Why the recording stopped (strerror), None while it records."""
        return None if self.file.failure is None else self.file.failure.reason

    @property
    def written_until_ns(self) -> int | None:
        """After a failure: the log time the file reads to (None: no message in it)."""
        return None if self.file.failure is None else self.file.failure.written_until_ns

    @property
    def run_parameters(self) -> dict[str, dict[str, Any]]:
        return self.parameters.values

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self._topics.values())

    def counts(self) -> dict[str, int]:
        """Messages received per topic so far."""
        return {name: t.count for name, t in self._topics.items()}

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
        if self.file.closed:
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
        self.file.write(topic.name, t_ns, data)

    def _sim_time_of(self, source_ns: int) -> int:
        """Return the simulated time at which a message without a stamp was published."""
        if not self._have_clock:
            return self.get_clock().now().nanoseconds
        clock = self._topics.get(CLOCK)
        if clock is not None and self._timeline.newer_than_clock(source_ns):
            self._drain(clock)  # its /clock may still be queued
        return self._timeline.sim_time_of(source_ns)

    # -- the file --------------------------------------------------------------------------
    def _write_header(self, writer: LogWriter) -> None:
        writer.add_metadata('clot_ros', info_record({
            'recorder_node': self.get_fully_qualified_name(),
            'namespace': self.namespace,
            'topics': self.topic_names,
            'log_time': 'simulated time (ns)',
        }))
        write_rig(writer, self.rig.path, self.rig.mapping())
        self.get_logger().info(f'recording to {self.file.path}')

    def _channel_of(self, name: str) -> tuple[str, list[QoSProfile], str | None]:
        """Return the channel of ``name`` in the log: type, offered QoS, type hash."""
        topic = self._topics[name]
        infos = self.get_publishers_info_by_topic(name)
        # The publishers' hash as discovered (rosbag2's source), else the installed one.
        hashes = {str(i.topic_type_hash) for i in infos} - {'', 'INVALID'}
        offered = [i.qos_profile for i in infos] or ([topic.qos] if topic.qos else [])
        return topic.type, offered, hashes.pop() if len(hashes) == 1 else None

    def _on_stop(self, failure: Failure) -> None:
        """Say why the recording stopped (a failed write: a full disk); end the run.

        Never raises: called from subscription callbacks, the timer and ``close()``.
        """
        if self.context.ok():
            self.get_logger().error(failure.text)
            self._last_diag = time.monotonic()
            self._publish_diagnostics(self._last_diag)
        else:  # after a shutdown (close()), rosout and /diagnostics are gone
            print(f'[ERROR] [{self.get_name()}]: {failure.text}', file=sys.stderr)
        if not self.stopped_future.done():
            self.stopped_future.set_result(failure.reason)

    def close(self) -> None:
        """Finalise the log (summary, index, parameters); idempotent.

        A run stopped before any message arrived (Ctrl-C during start-up) leaves no file.
        """
        if self.file.closed:
            return
        self.file.set_parameters(self.parameters.values)
        count = self.file.close()
        if count is not None and self.context.ok():  # after a signal, rosout is gone
            self.get_logger().info(f'closed {self.file.path}: {count} messages')

    def discard(self) -> None:
        """Close and remove the log: the run never started (robot_sim refused to).

        What it may hold came from another rig on the domain (its /clock, /diagnostics).
        """
        self.file.discard()

    def destroy_node(self) -> None:
        self.close()
        super().destroy_node()

    # -- housekeeping (steady clock) -------------------------------------------------------
    def _check_second_rig(self) -> None:
        """Warn once when two rigs share this ROS domain: two /clock publishers, both ticking.

        A second publisher that the graph lists is not enough (a participant that is gone can
        stay listed for seconds): the recorded /clock must also have gone back in time, which
        one clock never does and two interleaved always do.
        """
        if self.second_rig or not self._have_clock or not self._clock_went_back:
            return
        clocks = self.count_publishers(CLOCK)
        if clocks > 1:
            self.second_rig = True
            self.get_logger().warning(
                f'{clocks} publishers of {CLOCK}: a second rig runs on this ROS domain '
                f'(ROS_DOMAIN_ID); simulated time is domain-wide, so the log mixes both '
                f'clocks. Run one rig per ROS_DOMAIN_ID.')

    def _housekeeping(self) -> None:
        if not self.context.ok():
            return
        now = time.monotonic()
        if self.file.closed:
            if self.file.failure is not None and now - self._last_diag >= DIAGNOSTICS_PERIOD_S:
                self._last_diag = now
                self._publish_diagnostics(now)  # the ERROR status, for late subscribers
            return
        self._ticks += 1
        # Graph queries cost CPU in sim_node's one thread: parameters every 0.2 s, QoS 0.5 s.
        if self._ticks % 4 == 1:
            self.parameters.query()
        if self._ticks % 10 == 1:
            self._check_qos()
            self._check_second_rig()
        if self.parameters.dirty:
            self.file.set_parameters(self.parameters.values)
            self.parameters.dirty = False
        self.file.housekeeping(now)
        if now - self._last_diag >= DIAGNOSTICS_PERIOD_S:
            self._last_diag = now
            self._publish_diagnostics(now)

    def _publish_diagnostics(self, now: float) -> None:
        writer = self.file.writer
        message = 'waiting for the first messages' if writer is None else 'recording'
        level = DiagnosticStatus.OK
        elapsed = max(now - self._start_wall, 1e-9)
        values = {
            'path': self.file.path or '',
            'messages': self.message_count,
            'messages_per_s': round(self.message_count / elapsed, 1),
            'megabytes': round((writer.bytes_written if writer else 0) / 1e6, 3),
            'topics_with_data': sum(1 for t in self._topics.values() if t.count),
        }
        failure = self.file.failure
        if failure is not None:
            level = DiagnosticStatus.ERROR
            message = failure.text
            values['path'] = failure.path
            values['error'] = failure.reason
            values['written_until_s'] = '' if failure.written_until_ns is None \
                else f'{failure.written_until_ns / 1e9:.3f}'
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
