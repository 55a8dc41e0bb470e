"""Every use of rclpy's private API in clot_ros, each behind one function.

Checked against rclpy 7.1.6 (ROS 2 Jazzy); ``test/ros/test_rclpy_internals.py`` exercises each
function on real rclpy and fails loudly when an rclpy release changes what it relies on. No
other module of clot_ros touches a private rclpy attribute (``make lint`` greps for it).

- :func:`parameter_overrides`, :func:`has_parameter_override`, :func:`set_parameter_override`:
  rclpy keeps the ``--ros-args -p`` / launch values in ``Node._parameter_overrides`` (a dict
  name -> Parameter) and applies them in ``declare_parameter``; there is no public accessor.
  We read them to validate start-up values before declaring (so that a bad one stops the node
  with one line instead of being refused or silently replaced) and to coerce an integer given
  for a double parameter.
- :func:`initialise_empty_array`: rclpy's public API cannot declare an array parameter with
  the value ``[]`` (no type to infer; declared by type it stays NOT_SET, and get_parameters then
  answers nothing for the node); the value goes into ``Node._parameters`` and a
  ``/parameter_events`` change through ``Node._parameter_event_publisher`` (the declaration's
  event said NOT_SET), so GetParameters and the event stream agree.
- :func:`time_source`: ``Node._time_source`` is the node's TimeSource (the ``/clock``
  subscription that drives its ROS clock); sim_node shares one among its nodes.
- :func:`init_error`: rclpy raises the C extension's ``RCLError`` / ``UnknownROSArgsError``
  (``rclpy._rclpy_pybind11``, not re-exported) for a bad ``--params-file``, a malformed
  ``-p`` or an unknown ROS argument; the runner turns them into one line.
- :class:`ExecutorAwareNode`: rclpy's ``Executor.add_node`` assigns ``node.executor``; a node
  that must choose the form of its subscription callbacks by executor (rclpy 7.1's
  EventsExecutor cannot call a ``(msg, info)`` callback: "SystemError: null argument to
  internal routine") overrides that property's setter to be told.
"""

from typing import Any

from rcl_interfaces.msg import ParameterEvent
from rclpy.executors import Executor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.time_source import TimeSource


def parameter_overrides(node: Node) -> dict[str, Parameter]:
    """Return the start-up parameter values of ``node`` (``-p``, params files, launch)."""
    overrides = node._parameter_overrides  # rclpy 7.1: dict name -> Parameter
    if not isinstance(overrides, dict):
        raise RuntimeError('rclpy changed Node._parameter_overrides '
                           '(see clot_ros.ros.rclpy_internals)')
    return overrides


def has_parameter_override(node: Node, name: str) -> bool:
    """Whether a start-up value was given for parameter ``name``."""
    return name in parameter_overrides(node)


def set_parameter_override(node: Node, parameter: Parameter) -> None:
    """Replace the start-up value of ``parameter.name`` (before it is declared)."""
    parameter_overrides(node)[parameter.name] = parameter


def initialise_empty_array(node: Node, name: str, type_: Parameter.Type) -> Parameter:
    """Give the declared, uninitialised array parameter ``name`` the value ``[]``.

    rclpy declares an array without a value as NOT_SET (it cannot infer a type from ``[]``),
    and its get_parameters service then answers nothing at all for the whole node.
    """
    parameter = Parameter(name, type_, [])
    node._parameters[name] = parameter  # rclpy 7.1: Node._parameters, name -> Parameter
    # The declaration's /parameter_events message carried NOT_SET: tell the followers of the
    # event stream (the recorder, Foxglove's Parameters panel) the value GetParameters answers.
    events = node._parameter_event_publisher  # rclpy 7.1: created in Node.__init__
    if events is not None:
        events.publish(ParameterEvent(stamp=node.get_clock().now().to_msg(),
                                      node=node.get_fully_qualified_name(),
                                      changed_parameters=[parameter.to_parameter_msg()]))
    return parameter


def time_source(node: Node) -> TimeSource:
    """Return the TimeSource that drives ``node``'s ROS clock."""
    source = node._time_source  # rclpy 7.1: created in Node.__init__
    if not isinstance(source, TimeSource):
        raise RuntimeError('rclpy changed Node._time_source (see clot_ros.ros.rclpy_internals)')
    return source


# rclpy 7.1: the C extension's exception types (RCLError subclasses RuntimeError).
RCLError: type[Exception] = _rclpy.RCLError
UnknownROSArgsError: type[Exception] = _rclpy.UnknownROSArgsError


def init_error(exc: BaseException) -> str | None:
    """Return one line for an error of ``rclpy.init`` (bad ROS arguments), None for others."""
    if isinstance(exc, UnknownROSArgsError):  # str(exc) is the list's repr: "['--bogus']"
        return f'unknown ROS arguments: {str(exc).strip("[]").replace(chr(39), "")}'
    if isinstance(exc, RCLError):
        # "failed to initialize rcl: Couldn't parse ...: '<arg>'. Error: ..., at /src/...c:271"
        return str(exc).split(', at /')[0].replace('failed to initialize rcl: ', '')
    return None


class ExecutorAwareNode(Node):
    """A Node whose :meth:`on_executor_changed` runs when it is added to an executor.

    rclpy 7.1's ``Executor.add_node`` (every executor, the EventsExecutor too) sets the
    ``Node.executor`` property; this class overrides its setter.
    """

    @property
    def executor(self) -> Executor | None:
        return Node.executor.fget(self)  # type: ignore[attr-defined]

    @executor.setter
    def executor(self, new_executor: Executor | None) -> None:
        Node.executor.fset(self, new_executor)  # type: ignore[attr-defined]
        self.on_executor_changed(new_executor)

    def on_executor_changed(self, executor: Any) -> None:
        """React to the node being added to ``executor`` (None: removed)."""


def delivers_message_info(executor: Any) -> bool:
    """Whether ``executor`` can call ``(msg, info)`` subscription callbacks.

    rclpy's wait-set executors (Single/MultiThreadedExecutor, subclasses of Executor) can; the
    EventsExecutor of rclpy 7.1 (``rclpy.experimental``, not an Executor subclass) cannot.
    """
    return isinstance(executor, Executor)

