"""Another rig on the ROS domain is decided on its /clock ticking (clot_ros.ros.other_rig).

A /clock publisher that the graph lists but that sends nothing (a destroyed participant DDS
still lists, a rig whose clock has not started) is no rig; one that ticks is. Each test on a
ROS domain of its own; the "other rig" is a node of another context (its own participant),
destroyed in ``finally``.
"""

from collections.abc import Iterator
import contextlib
import threading
import time

from builtin_interfaces.msg import Time
import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from clot_ros.ros import other_rig, qos, topics

pytestmark = pytest.mark.ros
OTHER = 'robot_sim'


@contextlib.contextmanager
def context_on(domain: int) -> Iterator[Context]:
    context = Context()
    rclpy.init(context=context, domain_id=domain)
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)


@contextlib.contextmanager
def other_clock(domain: int, ticking: bool) -> Iterator[Node]:
    """Yield a /clock publisher in a participant of its own: ticking at 50 Hz, or silent."""
    with context_on(domain) as context:
        node = Node(OTHER, namespace='/other', context=context)
        executor = SingleThreadedExecutor(context=context)
        stop = threading.Event()
        thread = None
        try:
            pub = node.create_publisher(Clock, topics.CLOCK, qos.of(topics.CLOCK))
            if ticking:
                tick = [0]

                def publish() -> None:
                    tick[0] += 1
                    pub.publish(Clock(clock=Time(sec=tick[0] // 50,
                                                 nanosec=tick[0] % 50 * 20_000_000)))
                node.create_timer(0.02, publish)
            executor.add_node(node)

            def spin() -> None:
                while not stop.is_set():
                    executor.spin_once(timeout_sec=0.02)
            thread = threading.Thread(target=spin, daemon=True)
            thread.start()
            yield node
        finally:
            stop.set()
            if thread is not None:
                thread.join(timeout=10.0)
            executor.shutdown()
            node.destroy_node()


@contextlib.contextmanager
def discovered(context: Context, timeout_s: float = 60.0) -> Iterator[None]:
    """Wait until ``context``'s participant lists the other /clock publisher; keep it so.

    A node of the context stays meanwhile (the participant, and what it discovered, lives as
    long as one of its nodes does): the check then finds the publisher at once, however slow
    discovery is on a loaded machine.
    """
    probe = Node('_listed_probe', context=context)
    try:
        end = time.monotonic() + timeout_s
        while not probe.count_publishers(topics.CLOCK):
            assert time.monotonic() < end, 'the other /clock publisher never showed'
            time.sleep(0.05)
        yield
    finally:
        probe.destroy_node()


def test_alone_on_the_domain_after_discovery(domain):
    with context_on(domain) as context:
        start = time.monotonic()
        with other_rig.no_ticking_clock(context) as silent:
            assert silent == frozenset()
        assert time.monotonic() - start >= other_rig.DISCOVERY_S


def test_a_silent_clock_publisher_is_no_rig(domain):
    """Listed but sending nothing (what a destroyed participant still listed looks like)."""
    with other_clock(domain, ticking=False) as node, context_on(domain) as context, \
            discovered(context):
        with other_rig.no_ticking_clock(context) as silent:
            assert len(silent) == 1  # it was listed: found silent, left out from now on
            probe = Node('_after', context=context)
            try:
                watch = other_rig.ClockWatch(probe, time.monotonic(), silent=silent,
                                             discovered=True)
                assert watch.names() == ''  # a later look at the graph leaves it out
                assert watch.verdict(time.monotonic()) is False
                watch.close()
            finally:
                probe.destroy_node()
        assert node.count_publishers(topics.CLOCK) == 1


def test_a_ticking_clock_is_another_rig(domain):
    with other_clock(domain, ticking=True):
        with context_on(domain) as context, discovered(context):
            start = time.monotonic()
            with pytest.raises(other_rig.OtherRigRunning) as refused:
                with other_rig.no_ticking_clock(context):
                    pytest.fail('a rig started beside a ticking /clock')
            assert time.monotonic() - start < 30.0
    assert str(refused.value) == (
        "another rig's /clock ticks on this ROS domain (/other/robot_sim): one rig per "
        'ROS_DOMAIN_ID (simulated time is domain-wide); stop it or set ROS_DOMAIN_ID')


def test_the_check_publishes_nothing_but_its_parameter_events(domain):
    """The watching node is hidden and has no rosout, no parameter services, no /clock."""
    samples: list[set[str]] = []
    with context_on(domain) as context, other_clock(domain, ticking=False) as other:
        with other_rig.no_ticking_clock(context):
            end = time.monotonic() + 60.0
            listed_at = None
            while listed_at is None or time.monotonic() < listed_at + 2.0:
                assert time.monotonic() < end, 'the other rig never listed the check node'
                if ('_clock_check', '/') in other.get_node_names_and_namespaces():
                    listed_at = listed_at or time.monotonic()
                    samples.append({t for t, _ in other.get_publisher_names_and_types_by_node(
                        other_rig.PROBE_NODE, '/')})
                time.sleep(0.05)
    assert samples and all(s <= {'/parameter_events'} for s in samples), samples
