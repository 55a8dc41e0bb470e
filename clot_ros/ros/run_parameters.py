"""Every parameter of every node of one rig, kept current: what a log stores as ``parameters``.

:class:`RunParameters` asks each node of the rig once for all its parameters (through
:class:`clot_ros.ros.remote_parameters.RemoteParameters`; a node not ready or silent is asked
again at the next :meth:`RunParameters.query`) and follows ``/parameter_events`` for every
change after that; a change an event reported is never overwritten by an older answer.
The rig's nodes are those in the owner's namespace, except hidden ones (``/_ros2cli_*``).
"""

import functools
from typing import Any

from rcl_interfaces.msg import ParameterEvent
from rclpy.node import Node
from rclpy.qos import qos_profile_parameter_events

from clot_ros.ros.remote_parameters import RemoteParameters, to_python
from clot_ros.ros.topics import PARAMETER_EVENTS

# Wall seconds a node has to answer for its parameters.
PARAMETER_TIMEOUT_S = 10.0


class RunParameters:
    """The parameters of ``node``'s rig, by fully qualified node name (:attr:`values`).

    :attr:`dirty` turns true at each change; the owner clears it once it has written them.
    Executor thread only.
    """

    def __init__(self, node: Node, timeout_s: float = PARAMETER_TIMEOUT_S) -> None:
        self._node = node
        self.namespace = node.get_namespace()
        self.values: dict[str, dict[str, Any]] = {}
        self.dirty = False
        self._from_event: set[tuple[str, str]] = set()
        self._queried: set[str] = set()
        self._remote = RemoteParameters(node, timeout_s)
        node.create_subscription(ParameterEvent, PARAMETER_EVENTS, self.on_event,
                                 qos_profile_parameter_events)

    def is_rig_node(self, fqn: str) -> bool:
        """Whether ``fqn`` is a node of this rig: in the owner's namespace, not hidden."""
        namespace, _, name = fqn.rpartition('/')
        return not name.startswith('_') and (namespace or '/') == self.namespace

    def on_event(self, event: ParameterEvent) -> None:
        node = event.node
        if not self.is_rig_node(node):
            return
        params = self.values.setdefault(node, {})
        for p in list(event.new_parameters) + list(event.changed_parameters):
            params[p.name] = to_python(p)
            self._from_event.add((node, p.name))
        for p in event.deleted_parameters:
            params.pop(p.name, None)
        self.dirty = True

    def query(self) -> None:
        """Ask the rig's nodes not asked yet (the owner's own are read directly)."""
        self._remote.expire()
        me = self._node.get_fully_qualified_name()
        for name, namespace in self._node.get_node_names_and_namespaces():
            fqn = (namespace.rstrip('/') + '/' + name) if namespace else '/' + name
            if fqn in self._queried or not self.is_rig_node(fqn):
                continue
            self._queried.add(fqn)
            if fqn == me:
                names = self._node.list_parameters([], 0).names
                self.values[me] = {p.name: to_python(p.to_parameter_msg())
                                   for p in self._node.get_parameters(names)}
                self.dirty = True
                continue
            self._remote.get_node(fqn, functools.partial(self._on_answer, fqn))

    def _on_answer(self, fqn: str, values: dict[str, Any], refused: list[str]) -> None:
        if refused:  # not ready yet, or no answer in time: asked again at the next query
            self._queried.discard(fqn)
            return
        params = self.values.setdefault(fqn, {})
        for name, value in values.items():
            if (fqn, name) not in self._from_event:  # an event is newer than this answer
                params[name] = value
        self.dirty = True
