"""Other nodes' parameters through their own parameter services, without waiting.

The one reader of other nodes' parameters in clot_ros: the Foxglove bridge (its Parameters
panel) and the recorder (every node's parameters in the log) use it.

Foxglove's Parameters panel names a parameter ``/node.name`` (the node's fully qualified name,
a dot, the parameter's name: ``/magnet_driver.frequency_hz``), as ROS's foxglove_bridge does.
:class:`RemoteParameters` gets, lists and sets them through ``/node/list_parameters``,
``/node/get_parameters`` and ``/node/set_parameters`` (rclpy service clients), so the nodes'
own checks hold: ranges, read-only flags and clot_ros's one-line reasons. Every call is
asynchronous and its answer handled on the executor thread; a node that does not answer in
``timeout_s`` counts as refused (:meth:`RemoteParameters.expire`, called by a timer).

A name whose node is not in the ROS graph is refused at once, without a service client: the
clients kept are those of nodes in the graph (dropped once a node leaves it), so no name a
caller sends leaves state behind.
"""

from collections.abc import Callable
from dataclasses import dataclass, field
import time
from typing import Any

from rcl_interfaces.msg import Parameter as ParameterMsg
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import GetParameters, ListParameters, SetParameters
from rclpy.client import Client
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.task import Future

# (parameter name, its value as a Python object; None: not set)
Value = tuple[str, Any]
# The nodes in the ROS graph (fully qualified names); an alias: RemoteParameters.set shadows
# the builtin in its class body.
Graph = set[str]
NODE_SEPARATOR = '.'


def split_name(name: str) -> tuple[str, str]:
    """Return (node, parameter) of ``/node.parameter``; ValueError with a reason otherwise."""
    node, sep, parameter = name.partition(NODE_SEPARATOR)
    if not node.startswith('/') or not sep or not parameter:
        raise ValueError(f'parameter {name!r} is not /node.parameter')
    return node, parameter


def full_name(node: str, parameter: str) -> str:
    """Return ``/node.parameter``, the name a Foxglove client sees."""
    return f'{node}{NODE_SEPARATOR}{parameter}'


def to_python(message: ParameterMsg) -> Any:
    """Return a parameter message's value as a Python object (None: not set)."""
    value = parameter_value_to_python(message.value)
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    if message.value.type == ParameterType.PARAMETER_BYTE_ARRAY:
        return b''.join(value)
    return list(value)


@dataclass
class _Join:
    """Answers being gathered for one request: ``done`` runs once nothing is outstanding."""

    done: Callable[[list[Value], list[str]], None]
    values: list[Value] = field(default_factory=list)
    refused: list[str] = field(default_factory=list)
    outstanding: int = 0

    def start(self) -> None:
        self.outstanding += 1

    def finish(self) -> None:
        self.outstanding -= 1
        if self.outstanding == 0:
            self.done(self.values, self.refused)


class RemoteParameters:
    """Get, list and set other nodes' parameters from ``node`` (executor thread only)."""

    def __init__(self, node: Node, timeout_s: float) -> None:
        self._node = node
        self._timeout_s = timeout_s
        self._clients: dict[tuple[str, str], Client] = {}
        # pending calls: future -> (deadline, client, what to do on timeout)
        self._pending: dict[Future, tuple[float, Client, Callable[[], None]]] = {}

    def _client(self, srv_type: Any, node: str, service: str) -> Client:
        key = (node, service)
        client = self._clients.get(key)
        if client is None:
            client = self._node.create_client(srv_type, f'{node}/{service}')
            self._clients[key] = client
        return client

    def _graph(self) -> Graph:
        """Return the nodes in the graph now; drop the idle clients of nodes gone from it."""
        nodes = set(self._node.get_fully_qualified_node_names())
        busy = {client for _, client, _ in self._pending.values()}
        for key, client in list(self._clients.items()):
            if key[0] not in nodes and client not in busy:
                del self._clients[key]
                self._node.destroy_client(client)
        return nodes

    def _call(self, srv_type: Any, node: str, service: str, request: Any, join: _Join,
              answer: Callable[[Any], None], graph: Graph | None = None) -> None:
        """Call ``node``'s ``service``; ``answer(response)``, else a refusal; then finish.

        ``graph``: the nodes in the graph (looked up if not given); a node not in it is
        refused without creating a client.
        """
        join.start()
        if node not in (self._graph() if graph is None else graph):
            join.refused.append(f'{node}: no such node')
            join.finish()
            return
        client = self._client(srv_type, node, service)
        if not client.service_is_ready():
            join.refused.append(f'{node}: no {service} service (no such node?)')
            join.finish()
            return

        def on_timeout() -> None:
            join.refused.append(f'{node}: no answer from {service} in {self._timeout_s:g} s')
            join.finish()

        def on_done(future: Future) -> None:
            if self._pending.pop(future, None) is None:
                return  # timed out already
            try:
                answer(future.result())
            except Exception as exc:  # a reply we cannot read: refused, the rig runs on
                join.refused.append(f'{node}: {service}: {exc}')
            join.finish()

        future = client.call_async(request)
        self._pending[future] = (time.monotonic() + self._timeout_s, client, on_timeout)
        future.add_done_callback(on_done)

    def expire(self) -> None:
        """Count calls older than ``timeout_s`` as refused (call from a timer)."""
        now = time.monotonic()
        for future, (deadline, client, on_timeout) in list(self._pending.items()):
            if now > deadline:
                del self._pending[future]
                client.remove_pending_request(future)
                future.cancel()
                on_timeout()

    def get(self, names: list[str],
            done: Callable[[list[Value], list[str]], None]) -> None:
        """Get ``names`` (``/node.parameter``; [] = every parameter of every node).

        ``done(values, refused)`` runs on the executor thread once every node answered or
        timed out: the values found and one reason per name or node that failed.
        """
        join = _Join(done)
        join.start()  # held until every call is issued
        graph = self._graph()
        if names:
            by_node: dict[str, list[str]] = {}
            for name in names:
                try:
                    node, parameter = split_name(name)
                except ValueError as exc:
                    join.refused.append(str(exc))
                    continue
                by_node.setdefault(node, []).append(parameter)
            for node, parameters in by_node.items():
                self._get_node(node, parameters, join, graph)
        else:
            for node in sorted(graph):
                self._list_node(node, join, graph)
        join.finish()

    def get_node(self, node: str,
                 done: Callable[[dict[str, Any], list[str]], None]) -> None:
        """Get every parameter of ``node`` (its list, then their values).

        ``done(values, refused)`` on the executor thread: the values by parameter name, and a
        reason if the node did not answer (no service yet, or not in ``timeout_s``).
        """
        def finished(values: list[Value], refused: list[str]) -> None:
            done({split_name(name)[1]: value for name, value in values}, refused)
        join = _Join(finished)
        join.start()
        self._list_node(node, join)
        join.finish()

    def _list_node(self, node: str, join: _Join, graph: Graph | None = None) -> None:
        def answer(response: Any) -> None:
            self._get_node(node, list(response.result.names), join)
        self._call(ListParameters, node, 'list_parameters', ListParameters.Request(), join,
                   answer, graph)

    def _get_node(self, node: str, parameters: list[str], join: _Join,
                  graph: Graph | None = None) -> None:
        def answer(response: Any) -> None:
            for parameter, value in zip(parameters, response.values, strict=True):
                message = ParameterMsg(name=parameter, value=value)
                join.values.append((full_name(node, parameter), to_python(message)))
        self._call(GetParameters, node, 'get_parameters',
                   GetParameters.Request(names=parameters), join, answer, graph)

    def set(self, values: list[Value],
            done: Callable[[list[Value], list[str]], None]) -> None:
        """Set ``values`` (``/node.parameter``, Python value), node by node.

        ``done(values, refused)``: the values the nodes hold afterwards (the new value where
        accepted, the running one where refused) and the node's reason for each refusal.
        """
        join = _Join(done)
        join.start()
        graph = self._graph() if values else Graph()
        by_node: dict[str, list[Parameter]] = {}
        for name, value in values:
            try:
                node, parameter = split_name(name)
                by_node.setdefault(node, []).append(Parameter(parameter, value=value))
            except (ValueError, TypeError) as exc:  # a value rclpy has no type for
                join.refused.append(f'{name}: {exc}')
        for node, parameters in by_node.items():
            self._set_node(node, parameters, join, graph)
        join.finish()

    def _set_node(self, node: str, parameters: list[Parameter], join: _Join,
                  graph: Graph) -> None:
        def answer(response: Any) -> None:
            for parameter, result in zip(parameters, response.results, strict=True):
                if not result.successful:
                    join.refused.append(f'{full_name(node, parameter.name)}: {result.reason}')
            self._get_node(node, [p.name for p in parameters], join)
        request = SetParameters.Request(parameters=[p.to_parameter_msg() for p in parameters])
        self._call(SetParameters, node, 'set_parameters', request, join, answer, graph)
