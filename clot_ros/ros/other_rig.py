"""Another rig on this ROS domain: decided on its ``/clock`` ticking, not on the ROS graph.

Simulated time is domain-wide, so one rig per ROS domain. A rig runs when its ``/clock``
ticks: messages arrive. A ``/clock`` publisher that the graph lists but that sends nothing is
no running rig: a participant that was destroyed and that DDS still lists (seconds on a loaded
machine, up to its lease duration after a crash), or a rig whose clock has not started. So
:class:`ClockWatch` subscribes to ``/clock`` (before the watching node publishes it itself:
every message it gets is another rig's) and decides:

- ticking (:meth:`ClockWatch.verdict` True): a ``/clock`` message arrived;
- alone (False): no other ``/clock`` publisher listed :func:`discovery_s` after the watch
  began (:data:`DISCOVERY_S`, longer on a loaded machine), or those listed stayed silent for
  :data:`SILENT_S` (their endpoints are :attr:`ClockWatch.silent`: a later check of the graph
  leaves them out);
- not yet (None) otherwise.

sim_node watches with a node of its own before it creates the rig's nodes
(:func:`check_no_ticking_clock`): a refused rig has published nothing. robot_sim watches until
its own clock starts.
"""

from collections.abc import Iterator
import contextlib
import os
import time

from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.subscription import Subscription
from rosgraph_msgs.msg import Clock

from clot_ros.ros import qos
from clot_ros.ros.runner import StartupError, StopRequested, stop_requested
from clot_ros.ros.topics import CLOCK

# Wall seconds for DDS discovery to show another process's /clock publisher: on the loaded
# 2-core development machine one was seen up to ~3 s after the watcher's creation. Discovery
# needs both participants' processes scheduled, so it slows with the CPU load: the wait is
# stretched by the load per core (discovery_s), up to DISCOVERY_MAX_S (two test suites and
# other work beside them on 2 cores, load 8-10: a running rig was not seen within 3 s).
DISCOVERY_S = 3.0
DISCOVERY_MAX_S = 15.0
# Wall seconds a listed /clock publisher may stay silent before it counts as no running rig: a
# running rig ticks at 50 Hz of simulated time (real_time_factor 1), every few ms at 0.
SILENT_S = 3.0
POLL_S = 0.05
# Wall seconds the refusal may wait for discovery to name the ticking rig's node (the graph
# lists an endpoint before the node that owns it: _NODE_NAME_UNKNOWN_).
NAMES_S = 5.0
UNKNOWN = '_NODE_NAME_UNKNOWN_'


def discovery_s() -> float:
    """Return the discovery wait: DISCOVERY_S, times the 1-minute load per core where above 1."""
    load_per_core = os.getloadavg()[0] / (os.cpu_count() or 1)
    return min(DISCOVERY_MAX_S, DISCOVERY_S * max(1.0, load_per_core))


def _fqn(namespace: str, name: str) -> str:
    return namespace.rstrip('/') + '/' + name


class ClockWatch:
    """Watch ``/clock`` for another rig's ticks from ``node`` (see the module docstring).

    ``silent``: endpoints (gids) a previous watch found silent; ``discovered``: discovery has
    had its time already (a previous watch in the same context), so an empty graph decides.
    ``subscribe`` False: no subscription (no ticks counted; :attr:`watching` False), only the
    graph without the silent publishers (:meth:`names`).
    """

    def __init__(self, node: Node, now_s: float, silent: frozenset[bytes] = frozenset(),
                 discovered: bool = False, subscribe: bool = True) -> None:
        self.node = node
        self.ticks = 0
        self.silent = silent
        self._reported = silent  # silent publishers already said (new_silent_line)
        self._discovery_s = discovery_s()
        self._started_s = now_s - (self._discovery_s if discovered else 0.0)
        self._listed_since: float | None = None
        self._sub: Subscription | None = node.create_subscription(
            Clock, CLOCK, self._on_clock, qos.of(CLOCK)) if subscribe else None

    @property
    def watching(self) -> bool:
        """Whether the watch still counts ticks (it has its subscription)."""
        return self._sub is not None

    def _on_clock(self, _msg: Clock) -> None:
        self.ticks += 1

    def publishers(self) -> dict[bytes, str]:
        """Return the other ``/clock`` publishers in the graph (gid -> node), silent ones left out.

        The watching node's own publisher is left out by name (the graph gives no way to tell
        which of two same-named publishers is ours: then one is named ``another /name``).
        """
        me = self.node.get_fully_qualified_name()
        others: dict[bytes, str] = {}
        mine = 0
        for info in self.node.get_publishers_info_by_topic(CLOCK):
            gid = bytes(info.endpoint_gid)
            fqn = _fqn(info.node_namespace, info.node_name)
            if fqn == me:
                mine += 1
                if mine > 1 and gid not in self.silent:
                    others[gid] = f'another {me}'
            elif gid not in self.silent:
                others[gid] = fqn
        return others

    def names(self) -> str:
        """Return the other ``/clock`` publishers' nodes, sorted, comma-separated."""
        return ', '.join(sorted(set(self.publishers().values())))

    def verdict(self, now_s: float) -> bool | None:
        """Decide: True, another rig's /clock ticks; False, none does; None, not yet."""
        if self.ticks:
            return True
        listed = self.publishers()
        if not listed:
            self._listed_since = None
            return False if now_s - self._started_s >= self._discovery_s else None
        if self._listed_since is None:
            self._listed_since = now_s
        if now_s - self._listed_since >= SILENT_S:
            self.silent = self.silent | frozenset(listed)
            return False
        return None

    def new_silent_line(self) -> str | None:
        """Return the INFO line for the publishers found silent since the last call, or None."""
        fresh = self.silent - self._reported
        if not fresh:
            return None
        self._reported = self._reported | fresh
        names = ', '.join(sorted(set(_others_by_gid(self.node, fresh)))) or '(gone)'
        return (f'{CLOCK} publisher {names} sent nothing for {SILENT_S:g} s: not a running rig '
                f'(a participant that is gone, or a clock not started); going on')

    def close(self) -> None:
        """Drop the subscription (the node's own /clock starts: its ticks would count)."""
        if self._sub is not None:
            self.node.destroy_subscription(self._sub)
            self._sub = None


PROBE_NODE = '_clock_check'  # hidden (leading _): no rig's recorder takes it for a rig node
REFUSAL = ("another rig's {clock} ticks on this ROS domain ({names}): one rig per "
           'ROS_DOMAIN_ID (simulated time is domain-wide); stop it or set ROS_DOMAIN_ID')


class OtherRigRunning(StartupError):
    """Another rig's /clock ticks on this ROS domain: this rig does not start (exit 2)."""


def refusal(names: str) -> str:
    """Return the one-line reason a rig does not start beside the rig of ``names``."""
    return REFUSAL.format(clock=CLOCK, names=names or 'a node not yet named by discovery')


def _others_by_gid(node: Node, gids: frozenset[bytes]) -> list[str]:
    return [_fqn(i.node_namespace, i.node_name)
            for i in node.get_publishers_info_by_topic(CLOCK) if bytes(i.endpoint_gid) in gids]


def _named(watch: ClockWatch, executor: SingleThreadedExecutor) -> str:
    """Return the ticking rig's node names, once discovery knows them (at most NAMES_S)."""
    end = time.monotonic() + NAMES_S
    names = watch.names()
    while UNKNOWN in names and time.monotonic() < end:
        executor.spin_once(timeout_sec=POLL_S)
        names = watch.names()
    return names


@contextlib.contextmanager
def no_ticking_clock(context: Context) -> Iterator[frozenset[bytes]]:
    """Wait until it is known whether another rig's /clock ticks; raise if it does.

    Before any rig node exists in ``context``, a node of its own (hidden, with neither rosout
    nor parameter services, at ``/``) watches: a refused rig has published nothing into the
    other.
    Raises :class:`OtherRigRunning` (one line) when another rig's clock ticks,
    :class:`StopRequested` on Ctrl-C / SIGTERM; else yields the silent publishers' endpoints
    (see :class:`ClockWatch`). The watching node goes when the block ends: create the rig's
    nodes in it, so that the context's DDS participant (and what it discovered) stays.
    """
    # Without the command line's arguments: none of the rig's -p or -r applies to it.
    probe = Node(PROBE_NODE, context=context, enable_rosout=False,
                 start_parameter_services=False, use_global_arguments=False)
    try:
        executor = SingleThreadedExecutor(context=context)
        try:
            executor.add_node(probe)
            watch = ClockWatch(probe, time.monotonic())
            while True:
                if stop_requested():
                    raise StopRequested()
                verdict = watch.verdict(time.monotonic())
                if verdict:
                    raise OtherRigRunning(refusal(_named(watch, executor)))
                if verdict is not None:
                    break
                executor.spin_once(timeout_sec=POLL_S)
            watch.close()
            line = watch.new_silent_line()
            if line is not None:
                probe.get_logger().info(line)
        finally:
            executor.remove_node(probe)
            executor.shutdown()
        yield watch.silent
    finally:
        probe.destroy_node()
