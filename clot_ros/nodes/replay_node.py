"""``replay``: republishes an MCAP run log on its original topics, types and QoS.

``ros2 run clot_ros replay --ros-args -p path:=runs/<file>.mcap``

Parameters (read-only): :class:`clot_ros.rig.parameters.ReplayParameters` (``path``: the
log, ``rate``: speed factor, 0 = as fast as possible, ``loop``, ``topics``: subset, unset =
all, ``start_offset_s``, ``clock``: publish /clock from the log times when the log's own
/clock is not replayed, ``delay_s``: wall seconds between creating the publishers and the
first message, for subscribers in other processes to match, ``follow_clock``).

Re-simulation (``follow_clock:=true -p topics:="['/magnets/joint_states', ...]"``): a fresh
robot_sim owns /clock; on each /clock t the player publishes the logged messages with log time
<= t, which is what robot_sim's lock-step expects of its input publishers (see
:mod:`clot_ros.rig.lockstep`), so the same seed and inputs give the same outputs.

Messages go out as the recorded bytes (no decoding), in log-time order, paced by log time on
the wall clock. ``/clock`` carries the log's simulated time, so nodes with ``use_sim_time`` see
the original timeline. QoS per topic: reliable / transient-local if every recorded publisher
offered it (rosbag2's rule), keep-last with a queue deep enough for fast replay.

``/tf_static`` goes out as tf2's static broadcaster publishes it: one latched message (depth
1) holding every static transform replayed so far (by child frame, the latest wins), however many
publishers recorded it (robot_sim's magnet bases, the camera's optical frames). A subscriber
that joins late (RViz, a tf2 listener started after replay) gets the whole tree in its last
message, not one recorded publisher's part.

Bad input gives one error line and exit status 2 (missing file, not an MCAP, no ROS 2
channels, nothing readable); a truncated or damaged log gives a warning and its readable part
is replayed; a log that fails while playing gives one error line and exit status 1.
"""

from collections.abc import Iterator, Sequence
import sys
import threading
import time
from typing import Any, cast

from rclpy.clock import Clock as RclpyClock
from rclpy.clock import ClockType
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.serialization import deserialize_message, serialize_message
from rclpy.task import Future
from rosgraph_msgs.msg import Clock

from clot_ros.log import msgdefs, qos_yaml
from clot_ros.log.reader import LogError, LogMessage, LogReader, wanted_name
from clot_ros.rig.parameters import ReplayParameters
from clot_ros.ros.messages import time_msg, time_ns
from clot_ros.ros.parameters import NodeParameters, param_specs
from clot_ros.ros.qos import RELIABLE_QOS
from clot_ros.ros.runner import StartupError, run_nodes
from clot_ros.ros.topics import CLOCK, TF_STATIC, relative, rig_name

NODE_NAME = 'replay'
REORDER_WINDOW_NS = 1_000_000_000
CLOCK_MIN_STEP_NS = 1_000_000  # synthesised /clock: at most one per ms of log time
DONE_POLL_S = 0.05  # how often the executor looks whether the player thread has finished
# How often replay looks for another /clock publisher while it runs (a rig on the domain): the
# graph is read again and again, so one that DDS discovers late, or that starts later, is seen.
CLOCK_CHECK_PERIOD_S = 0.5


class ReplayError(StartupError):
    """Nothing can be replayed; one line for the user."""


class StaticTransforms:
    """The union of the ``/tf_static`` messages replayed so far, as one TFMessage.

    What tf2_ros's StaticTransformBroadcaster does for its own transforms: one entry per child
    frame (a later transform of the same child replaces it), all sent in every message.
    """

    def __init__(self, message_class: Any) -> None:
        self._class = message_class
        self._by_child: dict[str, Any] = {}

    def add(self, data: bytes) -> bytes:
        """Merge one recorded message (CDR); return the union so far (CDR)."""
        for transform in deserialize_message(data, self._class).transforms:
            self._by_child[transform.child_frame_id] = transform
        return serialize_message(self._class(transforms=list(self._by_child.values())))


class ReplayNode(Node):
    """The log player; see the module docstring. Raises ReplayError from the constructor."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        self.params = NodeParameters(self, param_specs(ReplayParameters))
        settings = self.params.build(ReplayParameters)
        self.path = settings.path
        self.rate = settings.rate
        self.loop = settings.loop
        self.topic_subset: list[str] = [t for t in settings.topics if t]
        self.start_offset_s = settings.start_offset_s
        self.publish_clock = settings.clock
        self.delay_s = settings.delay_s
        self.follow_clock = settings.follow_clock

        if not self.path:
            raise ReplayError('parameter path is not set (--ros-args -p path:=LOG.mcap)')
        try:
            self._log = LogReader(self.path)
            summary = self._log.scan()
        except LogError as exc:
            raise ReplayError(str(exc)) from None
        if not self._log.complete:
            self.get_logger().warning(
                f'{self.path} is incomplete ({"; ".join(self._log.problems) or "no footer"}): '
                f'replaying its readable part')
        ros_channels = {c.topic: c for c in self._log.channels.values() if c.is_ros2}
        if not ros_channels:
            raise ReplayError(f'{self.path}: no ROS 2 channels (cdr with ros2msg/ros2idl '
                              f'schemas) in this MCAP')
        # A namespaced rig's log holds resolved names (/rigA/robot/pose); the player publishes
        # them back as rig names relative to its own namespace (-r __ns:=/rigB: /rigB/...).
        self.log_namespace = self._log.info().get('namespace', '/') or '/'
        wanted = []
        for name in self.topic_subset or sorted(ros_channels):
            recorded = next((c for c in ros_channels if wanted_name(c, {name})), None)
            if recorded is None:
                self.get_logger().warning(f'{name} is not in {self.path}; skipped')
            else:
                wanted.append(recorded)
        counts = {t['topic']: t['count'] for t in summary['topics']}
        self._players: dict[str, Publisher] = {}
        self._static: dict[str, StaticTransforms] = {}  # /tf_static: replayed as one union
        for topic in wanted:
            channel = ros_channels.get(topic)
            if channel is None or not counts.get(topic):
                continue
            try:
                cls = msgdefs.message_class(channel.type)
            except LookupError as exc:
                self.get_logger().warning(f'{topic}: {exc}; skipped')
                continue
            qos = qos_yaml.replay_qos(channel.qos_profiles())
            if topic == TF_STATIC:  # one message holds them all: a late joiner gets only it
                qos.depth = 1
            self._players[topic] = self.create_publisher(
                cls, relative(rig_name(topic, self.log_namespace)), qos)
            if topic == TF_STATIC:
                self._static[topic] = StaticTransforms(cls)
        if not self._players:
            raise ReplayError(f'{self.path}: no messages to replay on '
                              f'{", ".join(wanted) or "any topic"}')
        self.topics = sorted(self._players)
        self._clock_pub = None
        if self.follow_clock:
            self._players.pop(CLOCK, None)
            self.topics = sorted(self._players)
        elif self.publish_clock and CLOCK not in self._players:
            self._clock_pub = self.create_publisher(Clock, CLOCK, RELIABLE_QOS)
        self.finished_future = Future()  # completes when the player is done (not with loop)
        self.published = 0
        self.last_log_time_ns: int | None = None
        self.loops = 0
        self.error: str | None = None
        self.done = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name='replay', daemon=True)
        steady = RclpyClock(clock_type=ClockType.STEADY_TIME)
        self._done_timer = self.create_timer(DONE_POLL_S, self._check_done, clock=steady)
        self._second_clock_warned = False
        if self._clock_pub is not None or CLOCK in self._players:
            self._clock_timer = self.create_timer(CLOCK_CHECK_PERIOD_S, self._warn_second_clock,
                                                  clock=steady)
        pace = 'following /clock' if self.follow_clock else f'at rate {self.rate:g}'
        self.get_logger().info(
            f'replaying {sum(counts.get(t, 0) for t in self._players)} messages on '
            f'{len(self._players)} topics from {self.path} {pace}')
        if self.follow_clock:
            self._pending = self._follow_messages()
            self._next = next(self._pending, None)
            if self._next is None:
                self.done.set()
            self.create_subscription(Clock, CLOCK, self._on_clock, RELIABLE_QOS)
        else:
            self._thread.start()

    # -- re-simulation: follow a simulator's /clock ----------------------------------------
    def _check_done(self) -> None:
        if self.done.is_set() and not self.finished_future.done():
            self._done_timer.cancel()
            self.finished_future.set_result(self.published)

    def _follow_messages(self) -> Iterator[LogMessage]:
        start_log = None
        for msg in self._log.messages(topics=self._players,
                                      reorder_window_ns=REORDER_WINDOW_NS):
            if start_log is None:
                start_log = msg.log_time_ns + int(self.start_offset_s * 1e9)
            if msg.log_time_ns >= start_log:
                yield msg

    def _on_clock(self, clock: Clock) -> None:
        now_ns = time_ns(clock.clock)
        try:
            while self._next is not None and self._next.log_time_ns <= now_ns:
                msg = self._next
                self._publish(msg)
                self.published += 1
                self.last_log_time_ns = msg.log_time_ns
                self._next = next(self._pending, None)
        except Exception as exc:  # noqa: BLE001 - reported as one line, never a traceback
            self.error = f'{type(exc).__name__}: {exc}'
            self.get_logger().error(f'replay stopped: {self.error}')
            self._next = None
        if self._next is None and not self.done.is_set():
            self.get_logger().info(f'replay finished: {self.published} messages')
            self.done.set()

    # -- the player thread -----------------------------------------------------------------
    def _warn_second_clock(self) -> None:
        """Warn (once while it lasts) when another node publishes /clock too: a rig runs here.

        Called every :data:`CLOCK_CHECK_PERIOD_S` while replay runs, from its start: a publisher
        that was there before replay started, that discovery shows late or that starts later.
        """
        others = self.count_publishers(CLOCK) - 1
        if others > 0 and not self._second_clock_warned:
            self._second_clock_warned = True
            self.get_logger().warning(
                f'another {CLOCK} publisher runs on this ROS domain (a rig?): two clocks; '
                f'replay on a ROS_DOMAIN_ID of its own, or replay only inputs with '
                f'follow_clock:=true')
        elif others <= 0:
            self._second_clock_warned = False

    def _run(self) -> None:
        try:
            if self._stop.wait(self.delay_s):
                return
            while not self._stop.is_set():
                self._play_once()
                self.loops += 1
                if not self.loop:
                    break
            if not self._stop.is_set():
                self.get_logger().info(f'replay finished: {self.published} messages')
        except Exception as exc:  # noqa: BLE001 - reported as one line, never a traceback
            if self.context.ok():  # else: Ctrl-C / SIGTERM shut the context down meanwhile
                self.error = f'{type(exc).__name__}: {exc}'
                self.get_logger().error(f'replay stopped: {self.error}')
        finally:
            self.done.set()

    def _play_once(self) -> None:
        start_log = None
        wall0 = time.monotonic()
        last_clock = None
        for msg in self._log.messages(topics=self._players,
                                      reorder_window_ns=REORDER_WINDOW_NS):
            if self._stop.is_set():
                return
            if start_log is None:
                start_log = msg.log_time_ns + int(self.start_offset_s * 1e9)
            if msg.log_time_ns < start_log:
                continue
            if self.rate > 0:
                due = wall0 + (msg.log_time_ns - start_log) / 1e9 / self.rate
                delay = due - time.monotonic()
                if delay > 0 and self._stop.wait(delay):
                    return
            if self._clock_pub is not None and (
                    last_clock is None or msg.log_time_ns - last_clock >= CLOCK_MIN_STEP_NS):
                last_clock = msg.log_time_ns
                self._clock_pub.publish(Clock(clock=time_msg(msg.log_time_ns)))
            self._publish(msg)
            self.published += 1
            self.last_log_time_ns = msg.log_time_ns

    def _publish(self, msg: LogMessage) -> None:
        """Publish one logged message as recorded (``/tf_static``: the union so far)."""
        topic = msg.channel.topic
        static = self._static.get(topic)
        self._players[topic].publish(msg.data if static is None else static.add(msg.data))

    def stop(self) -> None:
        """Stop the player thread (idempotent)."""
        self._stop.set()
        if self._thread.is_alive() and threading.current_thread() is not self._thread:
            self._thread.join(timeout=5.0)

    def destroy_node(self) -> None:
        if hasattr(self, '_stop'):
            self.stop()
        super().destroy_node()


def _exit_code(nodes: Sequence[Node]) -> int:
    replay = nodes[0]
    return 1 if isinstance(replay, ReplayNode) and replay.error else 0


def main(args: list[str] | None = None) -> int:
    """Replay a log until it ends (or Ctrl-C / SIGTERM): the shared rig main."""
    # The one node is the ReplayNode built here.
    return run_nodes(NODE_NAME, lambda context: [ReplayNode(context=context)], args,
                     done=lambda nodes: cast(ReplayNode, nodes[0]).finished_future,
                     exit_code=_exit_code)


if __name__ == '__main__':
    sys.exit(main())
