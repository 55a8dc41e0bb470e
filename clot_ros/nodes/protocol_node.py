"""``protocol``: runs a protocol file against the rig's nodes, in simulated time.

The file (parameter ``protocol``, read-only) is read and checked at start-up
(:func:`clot_ros.protocol.parse.load_protocol`): a bad one is one line naming the step and the
key, and exit status 2, before anything runs. So is a protocol that sets a node that is not
running (``/rate_controller`` before it exists): its parameter services must answer within
``SERVICE_TIMEOUT_S`` wall seconds (inside sim_node: the node must be one of sim_node's). Then
every set value is checked against what the running node declares (its descriptors: type,
range, read-only; :func:`clot_ros.protocol.parse.check_declared`), also before anything runs.

Each set step is one ``set_parameters_atomically`` call to the node's parameter service, so
the node's ranges, read-only flags and callbacks apply as for ``ros2 param set``; a refusal
ends the protocol as failed. Waits run on the node's clock (robot_sim's ``/clock``; one-shot
timers at the deadlines, no per-tick work); the steps' logic is the pure
:class:`clot_ros.protocol.sequencer.Sequencer`.

- ``/protocol/step`` (diagnostic_msgs/DiagnosticArray, STATE QoS, recorded): one status
  ``protocol: step`` per step event (``started``, ``done``, ``timed_out``, ``failed``) and one
  for the protocol's end (kind ``protocol``, event ``finished`` or ``failed``), stamped with
  the simulated time; key-values ``protocol``, ``index``, ``steps``, ``name``, ``kind``,
  ``event`` and the values the step sets. Each is also an INFO line (ERROR when failed).
- subscribed: ``/camera/volume_mm3`` (for ``wait_volume_ratio``), ``/controller/state``
  (``wait_converged`` and ``{controller_state: KEY}`` values).

Standalone the protocol begins at the first ``/clock`` once its nodes' services answer, and the
executable exits when it ends: 0 finished, 1 failed (the rig runs on). In sim_node
(``-p protocol:=FILE``; empty = none, the node is idle) it begins at t = 0 and the clock
starts only once the steps before the first wait are applied, so the run starts in the
protocol's initial state; when the protocol ends, sim_node ends the run (exit 1 if it failed).
"""

from collections.abc import Sequence
import sys
import time
from typing import Any, cast

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import ParameterDescriptor, ParameterType
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import ParameterNotDeclaredException
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.task import Future
from rclpy.timer import Timer
from std_msgs.msg import Float64

from clot_ros.protocol.parse import Declared, check_declared, load_protocol
from clot_ros.protocol.sequencer import FAILED, TIMED_OUT, Apply, Output, Record, Sequencer
from clot_ros.protocol.steps import (
    CONTROLLER_STATUS,
    ControllerStateRef,
    Protocol,
    SetParameters,
    WaitConverged,
    WaitVolumeRatio,
)
from clot_ros.rig.parameters import ProtocolParameters
from clot_ros.ros import qos, rclpy_internals, topics
from clot_ros.ros.messages import diagnostic_array, diagnostic_status
from clot_ros.ros.parameters import NodeParameters, param_specs, use_sim_time_by_default
from clot_ros.ros.runner import StartupError, run_nodes

NODE_NAME = 'protocol'
STEP_STATUS = 'protocol: step'
BEGIN_POLL_S = 0.05  # wall seconds between checks that the protocol can begin
SERVICE_TIMEOUT_S = 10.0  # wall seconds for the parameter services of the nodes it sets
_LEVELS = {FAILED: DiagnosticStatus.ERROR, TIMED_OUT: DiagnosticStatus.WARN}


class ProtocolNode(Node):
    """Runs the protocol file of parameter ``protocol``; see the module docstring.

    :param in_rig: inside sim_node (an empty ``protocol`` leaves the node idle; the protocol
        begins at once, at t = 0, and :meth:`clock_may_start` holds robot_sim's clock).
    """

    def __init__(self, in_rig: bool = False, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        # use_sim_time is settled before the parameters are declared (NodeParameters), and
        # only with a protocol: idle in sim_node, its clock drives nothing (as foxglove_bridge).
        given = rclpy_internals.parameter_overrides(self).get('protocol')
        if not in_rig or (given is not None and given.value):
            use_sim_time_by_default(self)
        self.params = NodeParameters(self, param_specs(ProtocolParameters))
        self.path: str = self.params.build(ProtocolParameters).protocol
        self.finished_future = Future()  # completes with the outcome (FINISHED or FAILED)
        self.steps_published = 0  # step records published on /protocol/step
        self.protocol: Protocol | None = None
        self.sequencer: Sequencer | None = None
        self._in_rig = in_rig
        self._param_clients: dict[str, AsyncParameterClient] = {}
        self._deadline_timer: Timer | None = None
        self._armed_ns: int | None = None  # the deadline _deadline_timer is set for
        self._begin_timer: Timer | None = None
        self._checked = False  # checked against the running nodes (check_peers, wait_until_ready)
        if not self.path:
            if not in_rig:
                raise StartupError('no protocol file: give one with -p protocol:=FILE '
                                   "(config/protocols/ ships the paper's)")
            return
        self.protocol = protocol = load_protocol(self.path)
        self.sequencer = Sequencer(protocol)
        self._param_clients = {node: AsyncParameterClient(self, node) for node in protocol.nodes()}
        self._pub = self.create_publisher(DiagnosticArray, topics.relative(topics.PROTOCOL_STEP),
                                          qos.of(topics.PROTOCOL_STEP))
        if protocol.uses(WaitVolumeRatio):
            self.create_subscription(Float64, topics.relative(topics.CAMERA_VOLUME),
                                     self._on_volume, qos.of(topics.CAMERA_VOLUME))
        if protocol.uses(WaitConverged) or _uses_controller_state(protocol):
            self.create_subscription(DiagnosticArray, topics.relative(topics.CONTROLLER_STATE),
                                     self._on_controller_state, qos.of(topics.CONTROLLER_STATE))
        self._begin_timer = self.create_timer(BEGIN_POLL_S, self._try_begin,
                                              clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.get_logger().info(f'protocol {protocol.name} ({protocol.path}): '
                               f'{len(protocol.steps)} steps')

    # -- start-up -------------------------------------------------------------------------
    def check_peers(self, nodes: Sequence[Node]) -> None:
        """Inside sim_node: check the protocol against the nodes it sets, at start-up.

        One line (StartupError, ConfigError) if a node is absent or declares a set value
        otherwise (range, type, read-only) than the protocol file's own checks assumed.
        """
        if self.protocol is None:
            return
        peers = {node.get_name(): node for node in nodes}
        for name, step in self.protocol.nodes().items():
            if name not in peers:
                raise StartupError(f'{self.protocol.path}: {step.label}: /{name} is not running '
                                   f'(sim_node has no {name} node)')

        def declared(node: str, key: str) -> Declared:
            try:
                return declared_of(peers[node].describe_parameter(key))
            except ParameterNotDeclaredException:
                return Declared('')

        check_declared(self.protocol, declared)
        self._checked = True

    def wait_until_ready(self) -> None:
        """Standalone: wait for the nodes the protocol sets and check it against them."""
        if self.protocol is None or self._in_rig:
            return
        needed = self.protocol.nodes()
        for node, client in self._param_clients.items():
            if not client.wait_for_services(timeout_sec=SERVICE_TIMEOUT_S):
                raise StartupError(
                    f'{self.protocol.path}: {needed[node].label}: /{node} is not running (its '
                    f'parameter services did not answer within {SERVICE_TIMEOUT_S:g} s)')
        descriptors = self._describe()
        check_declared(self.protocol, lambda node, key: declared_of(descriptors[node, key]))
        self._checked = True

    def _describe(self) -> dict[tuple[str, str], ParameterDescriptor | None]:
        """Ask the nodes the protocol sets for the descriptors of the parameters it sets."""
        assert self.protocol is not None
        futures = {}
        for step in self.protocol.steps:
            action = step.action
            if isinstance(action, SetParameters):
                for key in action.values:
                    if (action.node, key) not in futures:
                        client = self._param_clients[action.node]
                        # One name a request: a name the node lacks empties the whole answer.
                        futures[action.node, key] = client.describe_parameters([key])
        executor = SingleThreadedExecutor(context=self.context)
        executor.add_node(self)
        try:
            end = time.monotonic() + SERVICE_TIMEOUT_S
            while not all(f.done() for f in futures.values()) and time.monotonic() < end:
                executor.spin_once(timeout_sec=BEGIN_POLL_S)
        finally:
            executor.remove_node(self)
            executor.shutdown()
        result: dict[tuple[str, str], ParameterDescriptor | None] = {}
        for (node, key), future in futures.items():
            if not future.done() or future.result() is None:
                raise StartupError(f'{self.protocol.path}: /{node} did not describe its parameter '
                                   f'{key} within {SERVICE_TIMEOUT_S:g} s')
            answer = future.result().descriptors
            result[node, key] = answer[0] if answer else None
        return result

    def clock_may_start(self) -> bool:
        """Whether robot_sim may start the clock: the steps before the first wait are done."""
        return self.sequencer is None or self.sequencer.waiting_for_time

    def _try_begin(self) -> None:
        sequencer = self.sequencer
        if sequencer is None or sequencer.begun or not self._checked:
            return
        if not all(client.services_are_ready() for client in self._param_clients.values()):
            return
        if self._pub.get_subscription_count() < self.count_subscribers(topics.PROTOCOL_STEP):
            return  # the recorder must see the first record
        now_ns = self._now_ns()
        if not self._in_rig and now_ns == 0:
            return  # standalone: begin at the first /clock
        if self._begin_timer is not None:
            self.destroy_timer(self._begin_timer)
            self._begin_timer = None
        self._handle(sequencer.begin(now_ns))

    # -- events ---------------------------------------------------------------------------
    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _on_volume(self, msg: Float64) -> None:
        if self.sequencer is not None:
            self._handle(self.sequencer.on_volume(self._now_ns(), float(msg.data)))

    def _on_controller_state(self, msg: DiagnosticArray) -> None:
        if self.sequencer is None:
            return
        for status in msg.status:
            if status.name == CONTROLLER_STATUS:
                values = {kv.key: kv.value for kv in status.values}
                self._handle(self.sequencer.on_controller_state(self._now_ns(), values))

    def _on_deadline(self) -> None:
        if self._deadline_timer is not None:
            self.destroy_timer(self._deadline_timer)
            self._deadline_timer = None
            self._armed_ns = None
        if self.sequencer is not None:
            self._handle(self.sequencer.on_time(self._now_ns()))

    def _on_applied(self, future: Future) -> None:
        reason: str | None = None
        try:
            response = future.result()
        except Exception as exc:  # noqa: BLE001 - the service went away: the step failed
            reason = f'no answer ({exc})'
        else:
            result = response.result if response is not None else None
            if result is None:
                reason = 'no answer'
            elif not result.successful:
                reason = result.reason or 'refused'
        if self.sequencer is not None:
            self._handle(self.sequencer.on_applied(self._now_ns(), reason))

    # -- outputs --------------------------------------------------------------------------
    def _handle(self, outputs: list[Output]) -> None:
        for output in outputs:
            if isinstance(output, Apply):
                parameters = [Parameter(name, value=value)
                              for name, value in output.values.items()]
                future = self._param_clients[output.node].set_parameters_atomically(parameters)
                future.add_done_callback(self._on_applied)
            else:
                self._record(output)
        self._arm_deadline()
        sequencer = self.sequencer
        if sequencer is not None and sequencer.over and not self.finished_future.done():
            self.finished_future.set_result(sequencer.outcome)

    def _arm_deadline(self) -> None:
        """Keep one one-shot timer at the sequencer's deadline (re-made only when it moves)."""
        deadline = self.sequencer.deadline_ns if self.sequencer is not None else None
        if deadline == self._armed_ns and (deadline is None) == (self._deadline_timer is None):
            return
        if self._deadline_timer is not None:
            self.destroy_timer(self._deadline_timer)
            self._deadline_timer = None
        self._armed_ns = deadline
        if deadline is not None:
            period_s = max((deadline - self._now_ns()) * 1e-9, 1e-9)
            self._deadline_timer = self.create_timer(period_s, self._on_deadline)

    def _record(self, record: Record) -> None:
        protocol = self.protocol
        assert protocol is not None  # only a node with a protocol has a sequencer
        step = record.step
        values = {'protocol': protocol.name, 'steps': str(len(protocol.steps)),
                  'index': str(step.index) if step else '',
                  'name': step.name if step else protocol.name,
                  'kind': step.kind if step else 'protocol', 'event': record.event}
        values.update({k: str(v) for k, v in record.values.items()})
        if step is None:
            where = f'protocol {protocol.name}'
        else:
            where = step.label if step.name == step.kind else f'{step.label} {step.kind}'
        line = f'{where} {record.event}: {record.detail} (t = {record.t_ns * 1e-9:.2f} s)'
        level = _LEVELS.get(record.event, DiagnosticStatus.OK)
        if record.event == FAILED:
            self.get_logger().error(line)
        elif record.event == TIMED_OUT:
            self.get_logger().warning(line)
        else:
            self.get_logger().info(line)
        status = diagnostic_status(STEP_STATUS, protocol.name, level, line, values)
        self._pub.publish(diagnostic_array(record.t_ns, [status]))
        self.steps_published += 1

    @property
    def step_topic(self) -> str:
        """The resolved name of the step records' topic (``/protocol/step`` in the namespace)."""
        return self._pub.topic_name

    @property
    def failed(self) -> bool:
        return self.sequencer is not None and self.sequencer.outcome == FAILED

    @property
    def failure(self) -> str:
        return self.sequencer.failure if self.sequencer is not None else ''

    def close(self) -> None:
        """Say where the protocol stood if the run ended before it did."""
        sequencer = self.sequencer
        if sequencer is not None and sequencer.begun and not sequencer.over:
            self.get_logger().warning(f'protocol {sequencer.protocol.name} stopped at '
                                      f'{sequencer.position()}: the run ended first')


_PARAMETER_TYPES = {ParameterType.PARAMETER_BOOL: 'bool',
                    ParameterType.PARAMETER_INTEGER: 'integer',
                    ParameterType.PARAMETER_DOUBLE: 'double',
                    ParameterType.PARAMETER_STRING: 'string'}


def declared_of(descriptor: ParameterDescriptor | None) -> Declared:
    """Return what ``descriptor`` declares (None or type NOT_SET: not declared)."""
    if descriptor is None or descriptor.type == ParameterType.PARAMETER_NOT_SET:
        return Declared('')
    low = high = None
    if descriptor.floating_point_range:
        span = descriptor.floating_point_range[0]
        low, high = span.from_value, span.to_value
    elif descriptor.integer_range:
        span = descriptor.integer_range[0]
        low, high = float(span.from_value), float(span.to_value)
    return Declared(_PARAMETER_TYPES.get(descriptor.type, f'parameter type {descriptor.type}'),
                    bool(descriptor.read_only), low, high)


def _uses_controller_state(protocol: Protocol) -> bool:
    return any(isinstance(step.action, SetParameters)
               and any(isinstance(v, ControllerStateRef) for v in step.action.values.values())
               for step in protocol.steps)


def main(args: list[str] | None = None) -> None:
    def done(nodes: Sequence[Node]) -> Future:
        return cast(ProtocolNode, nodes[0]).finished_future

    def exit_code(nodes: Sequence[Node]) -> int:
        return 1 if cast(ProtocolNode, nodes[0]).failed else 0

    sys.exit(run_nodes(NODE_NAME, lambda context: [ProtocolNode(context=context)], args,
                       done=done, exit_code=exit_code))


if __name__ == '__main__':
    main()
