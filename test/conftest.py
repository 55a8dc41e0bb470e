"""Settings of every test process: DDS on this host only, a ROS domain of its own.

The default ``ROS_DOMAIN_ID`` of this process (what a node or a child process without an
explicit domain uses) is reserved for it (:mod:`ros_domains`); modules that start nodes take
further domains of their own with :func:`ros_domains.reserve_domain`, and a test that needs
one of its own alone takes the fixture ``domain`` (held for that test only).
"""

import os
import signal
import warnings
import weakref

import pytest
import rclpy
from rclpy.exceptions import InvalidHandle
from rclpy.node import Node
from ros_domains import held_domain, release_domains_of, reserve_domain

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

# Tests send Ctrl-C (SIGINT) to the commands and nodes they start. A shell without job control
# starts a background job (`make test &`, nohup, CI wrappers) with SIGINT ignored, children
# inherit that, and a Python child that starts with SIGINT ignored never raises
# KeyboardInterrupt: those tests would fail for the way they were launched. A handler (unlike
# SIG_IGN) is reset to the default in every child at exec.
if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
    signal.signal(signal.SIGINT, signal.default_int_handler)
os.environ['ROS_DOMAIN_ID'] = str(reserve_domain())

with warnings.catch_warnings():
    # rosidl_generator_py imports lark, which imports the deprecated sre_parse, the first time
    # a message type's support is loaded outside rclpy (pytest.ini makes warnings errors).
    warnings.simplefilter('ignore', DeprecationWarning)
    import rosidl_generator_py  # noqa: F401


@pytest.fixture(scope='module', autouse=True)
def module_domains_given_back(request):
    """Give back the domains a test module reserved once its tests are done (ros_domains)."""
    yield
    release_domains_of(request.module.__name__)


@pytest.fixture
def domain():
    """Return a ROS domain for this test alone (released after it: see ros_domains)."""
    with held_domain() as held:
        yield held


# Every rclpy node this process creates (weakly held): what a test leaves alive is destroyed
# after it (no_node_outlives_its_test).
_nodes: 'weakref.WeakSet[Node]' = weakref.WeakSet()
_node_init = Node.__init__


def _tracked_init(self: Node, *args, **kwargs) -> None:
    _node_init(self, *args, **kwargs)
    _nodes.add(self)


Node.__init__ = _tracked_init  # type: ignore[method-assign]


def _alive(node: Node) -> bool:
    try:
        with node.handle:
            return True
    except InvalidHandle:
        return False


@pytest.fixture(autouse=True)
def no_node_outlives_its_test(request):
    """Destroy the nodes a DDS test left alive (a failure skips its clean-up), then shut down.

    pytest keeps a failed test's frames for its report, and with them its nodes: their DDS
    participants would stay on the domain (a second /clock for the next rig). Shutting a
    context down does not remove its participant; destroying its nodes does. Nodes of a
    module fixture (created before the test) stay.
    """
    before = set(_nodes)
    yield
    if request.node.get_closest_marker('ros') is None:
        return
    left = [n for n in _nodes if n not in before and _alive(n)]
    contexts = {id(n.context): n.context for n in left}
    for node in left:
        try:
            node.destroy_node()
        except Exception:  # noqa: BLE001 - best effort: the next node still goes
            pass
    # A context that a module fixture's nodes still use stays up (they go with the fixture).
    in_use = {id(n.context) for n in _nodes if _alive(n)}
    for key, context in contexts.items():
        if key not in in_use:
            rclpy.try_shutdown(context=context)
