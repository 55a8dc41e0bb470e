"""Replay warns about another /clock publisher on its domain, whenever DDS shows it.

The other publisher (a rig, here a node of another participant) is there before replay starts,
starts while replay waits out ``delay_s``, or starts once replay is playing: each time replay
says so once on /rosout. Each test on a ROS domain of its own; every node destroyed and every
context shut down in ``finally``.
"""

from collections.abc import Callable, Iterator
import contextlib

from fake_rig import make_context, record_rig, spin_until
import pytest
from rcl_interfaces.msg import Log
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSDurabilityPolicy, QoSProfile, QoSReliabilityPolicy
from ros_domains import held_domain
from rosgraph_msgs.msg import Clock

from clot_ros.nodes.replay_node import ReplayNode
from clot_ros.ros import qos, topics

pytestmark = pytest.mark.ros
WARNING = 'another /clock publisher runs on this ROS domain'
DISCOVERY_TIMEOUT_S = 60.0  # generous: discovery on a loaded 2-core machine
ROSOUT_QOS = QoSProfile(depth=1000, reliability=QoSReliabilityPolicy.RELIABLE,
                        durability=QoSDurabilityPolicy.TRANSIENT_LOCAL)


@pytest.fixture(scope='module')
def log_path(tmp_path_factory) -> str:
    """Return a 2-s fake-rig log with /clock in it."""
    with held_domain() as domain:
        return record_rig(tmp_path_factory.mktemp('log'), domain, steps=200)[0]


@contextlib.contextmanager
def other_clock(domain: int) -> Iterator[Node]:
    """Yield a node of a participant of its own that publishes /clock (stands for a rig)."""
    context = make_context(domain)
    node = None
    try:
        node = Node('other_rig_clock', context=context)
        node.create_publisher(Clock, topics.CLOCK, qos.RELIABLE_QOS)
        yield node
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown(context=context)


class ReplayRun:
    """A looping replay and a /rosout listener in one context, spun by one executor."""

    def __init__(self, context: Context, path: str, delay_s: float) -> None:
        self.executor = SingleThreadedExecutor(context=context)
        self.nodes: list[Node] = []
        self.warnings: list[str] = []
        listener = self._add(Node('test_rosout', context=context))
        listener.create_subscription(Log, '/rosout', self._on_log, ROSOUT_QOS)
        self.replay = self._add(ReplayNode(context=context, parameter_overrides=[
            Parameter('path', value=path), Parameter('rate', value=1.0),
            Parameter('loop', value=True), Parameter('delay_s', value=delay_s)]))

    def _add(self, node: Node) -> Node:
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def _on_log(self, msg: Log) -> None:
        if msg.name.endswith('replay') and WARNING in msg.msg:
            self.warnings.append(msg.msg)

    def spin_until(self, condition: Callable[[], bool], timeout_s: float) -> bool:
        return spin_until(self.executor, condition, timeout_s)

    def close(self) -> None:
        for node in reversed(self.nodes):
            node.destroy_node()
        self.executor.shutdown()


@contextlib.contextmanager
def replay_run(domain: int, path: str, delay_s: float = 0.0) -> Iterator[ReplayRun]:
    context = make_context(domain)
    run = None
    try:
        run = ReplayRun(context, path, delay_s)
        yield run
    finally:
        if run is not None:
            run.close()
        rclpy.try_shutdown(context=context)


def test_publisher_there_before_replay_starts(log_path, domain):
    with other_clock(domain), replay_run(domain, log_path) as run:
        assert run.spin_until(lambda: run.warnings, DISCOVERY_TIMEOUT_S)
        assert run.spin_until(lambda: run.replay.published > 0, 30.0)
        assert len(run.warnings) == 1  # once, while it lasts


def test_publisher_started_while_replay_waits_to_begin(log_path, domain):
    with replay_run(domain, log_path, delay_s=5.0) as run:
        with other_clock(domain):
            assert run.spin_until(lambda: run.warnings, DISCOVERY_TIMEOUT_S)


def test_publisher_started_after_replay_began_playing(log_path, domain):
    with replay_run(domain, log_path) as run:
        assert run.spin_until(lambda: run.replay.published > 100, 30.0)
        assert not run.warnings  # alone on its domain: nothing to say
        with other_clock(domain):
            assert run.spin_until(lambda: run.warnings, DISCOVERY_TIMEOUT_S)
        assert run.replay.error is None
