"""``ros2 param set/get/list`` and ``ros2 topic list/echo`` of clot_ros's stand-in ``ros2``.

Arguments, output and messages follow ros2cli Jazzy (ros2param, ros2topic), so that the
README's commands behave the same with or without a ROS 2 install. There is no daemon: each
call is a short-lived, hidden DDS participant (node ``_ros2cli_clot_<pid>``). Instead of
ros2cli's fixed spin, it polls the graph until what it needs is there — the node, the
service, the topic — for at most ``--timeout`` / ``--spin-time`` seconds, and returns as soon
as it is.

Message YAML is the format of ``rosidl_runtime_py.convert.message_to_yaml`` (fields in
definition order, arrays as lists, truncated after ``--truncate-length`` items with ``...``),
followed by ``---``; rosidl_runtime_py itself is not on PyPI.
"""

import argparse
import array
from collections.abc import Callable, Iterable, Sequence, Sized
import importlib
import os
import sys
import time
from typing import TYPE_CHECKING, Any, TypeVar

if TYPE_CHECKING:  # imported when a verb runs (``ros2 --help`` starts without ROS)
    from rclpy.qos import QoSProfile
    from rclpy.task import Future
    from rosidl_parser.definition import AbstractNestedType, AbstractType

DEFAULT_SPIN_TIME_S = 10.0
DEFAULT_TRUNCATE_LENGTH = 128
POLL_S = 0.05
# The graph is taken as complete when it has not changed for this long (topic list).
GRAPH_SETTLE_S = 0.5
# A service reply can be lost while a fresh participant's reply reader is still being
# matched (DDS discovery race); parameter requests are idempotent, so they are re-sent when
# no reply came within this long.
REQUEST_RESEND_S = 2.0

_T = TypeVar('_T')
# A graph snapshot: node names, or (topic name, types) pairs.
_Snapshot = TypeVar('_Snapshot', bound=Sequence[str | tuple[str, tuple[str, ...]]])


class VerbError(Exception):
    """A ros2cli-style one-line error (printed to stderr, exit status 1)."""


# -- a short-lived participant -------------------------------------------------------------
class _Participant:
    def __init__(self, use_sim_time: bool = False) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rclpy.parameter import Parameter
        self._rclpy = rclpy
        self.context = Context()
        rclpy.init(args=[], context=self.context)
        self.node = Node(f'_ros2cli_clot_{os.getpid()}', context=self.context,
                         start_parameter_services=False,
                         parameter_overrides=[Parameter('use_sim_time', value=use_sim_time)])
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def __enter__(self) -> '_Participant':
        return self

    def __exit__(self, *exc: object) -> None:
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self.context)

    def wait(self, condition: Callable[[], _T], timeout_s: float) -> _T:
        """Poll ``condition()`` (spinning) until it returns a truthy value or time runs out."""
        end = time.monotonic() + timeout_s
        while True:
            value = condition()
            if value or time.monotonic() >= end:
                return value
            self.executor.spin_once(timeout_sec=POLL_S)

    def spin_until_done(self, future: 'Future', timeout_s: float | None) -> Any:
        end = None if timeout_s is None else time.monotonic() + timeout_s
        while not future.done():
            if end is not None and time.monotonic() >= end:
                return None
            self.executor.spin_once(timeout_sec=POLL_S)
        return future.result()

    def node_names(self, include_hidden: bool = False) -> list[str]:
        names = self.node.get_fully_qualified_node_names()
        return [n for n in names if include_hidden or not _hidden(n)]


def _hidden(name: str) -> bool:
    return any(token.startswith('_') for token in name.split('/') if token)


def _absolute(node_name: str) -> str:
    return node_name if node_name.startswith('/') else '/' + node_name


def _wait_for_node(p: _Participant, node_name: str, include_hidden: bool,
                   timeout_s: float) -> None:
    name = _absolute(node_name)
    if not p.wait(lambda: name in p.node_names(include_hidden), timeout_s):
        raise VerbError('Node not found')


def _call(p: _Participant, srv_type: Any, service: str, request: Any, timeout_s: float,
          service_timeout_s: float | None) -> Any:
    client = p.node.create_client(srv_type, service)
    try:
        if not p.wait(client.service_is_ready, timeout_s):
            raise VerbError(f'Could not contact service {service}')
        end = None if service_timeout_s is None else time.monotonic() + service_timeout_s
        while True:
            wait_s = REQUEST_RESEND_S if end is None else min(
                REQUEST_RESEND_S, max(0.0, end - time.monotonic()))
            response = p.spin_until_done(client.call_async(request), wait_s)
            if response is not None:
                return response
            if end is not None and time.monotonic() >= end:
                raise VerbError(
                    f'Exception while calling service of node: timeout on {service}')
    finally:
        p.node.destroy_client(client)


# -- ros2 param ----------------------------------------------------------------------------
def _param_set(args: argparse.Namespace) -> int:
    from rcl_interfaces.msg import Parameter as ParameterMsg
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import get_parameter_value
    node_name = _absolute(args.node_name)
    with _Participant(args.use_sim_time) as p:
        _wait_for_node(p, node_name, args.include_hidden_nodes, args.timeout)
        request = SetParameters.Request()
        request.parameters = [ParameterMsg(name=args.parameter_name,
                                           value=get_parameter_value(string_value=args.value))]
        response = _call(p, SetParameters, f'{node_name}/set_parameters', request,
                         args.timeout, args.service_timeout)
    result = response.results[0]
    if result.successful:
        msg = 'Set parameter successful'
        if result.reason:
            msg += ': ' + result.reason
        print(msg)
    else:
        msg = 'Setting parameter failed'
        if result.reason:
            msg += ': ' + result.reason
        print(msg, file=sys.stderr)
    return 0


_GET_LABELS = {
    1: ('Boolean value is:', 'bool_value'),
    2: ('Integer value is:', 'integer_value'),
    3: ('Double value is:', 'double_value'),
    4: ('String value is:', 'string_value'),
    5: ('Byte values are:', 'byte_array_value'),
    6: ('Boolean values are:', 'bool_array_value'),
    7: ('Integer values are:', 'integer_array_value'),
    8: ('Double values are:', 'double_array_value'),
    9: ('String values are:', 'string_array_value'),
}


def _param_get(args: argparse.Namespace) -> int:
    from rcl_interfaces.srv import GetParameters
    node_name = _absolute(args.node_name)
    with _Participant(args.use_sim_time) as p:
        _wait_for_node(p, node_name, args.include_hidden_nodes, args.timeout)
        request = GetParameters.Request(names=[args.parameter_name])
        response = _call(p, GetParameters, f'{node_name}/get_parameters', request,
                         args.timeout, None)
    if not response.values:
        raise VerbError('Parameter not set')
    value = response.values[0]
    if value.type == 0:
        print('Parameter not set.')
        return 0
    if value.type not in _GET_LABELS:
        raise VerbError(f"Unknown parameter type '{value.type}'")
    label, field = _GET_LABELS[value.type]
    shown = getattr(value, field)
    if value.type >= 5:
        shown = list(shown)
    if args.hide_type:
        print(shown)
    else:
        print(label, shown)
    return 0


_TYPE_STRINGS = {1: 'boolean', 2: 'integer', 3: 'double', 4: 'string', 5: 'byte array',
                 6: 'boolean array', 7: 'integer array', 8: 'double array',
                 9: 'string array'}


def _param_list(args: argparse.Namespace) -> int:
    from rcl_interfaces.srv import DescribeParameters, ListParameters
    with _Participant(args.use_sim_time) as p:
        if args.node_name:
            node_name = _absolute(args.node_name)
            _wait_for_node(p, node_name, args.include_hidden_nodes, args.spin_time)
            targets = [node_name]
        else:
            targets = _settled(p, lambda: sorted(p.node_names(args.include_hidden_nodes)),
                               args.spin_time)
        for target in sorted(targets):
            request = ListParameters.Request(prefixes=list(args.param_prefixes))
            try:
                response = _call(p, ListParameters, f'{target}/list_parameters', request,
                                 args.spin_time, args.spin_time)
            except VerbError as exc:
                print(f"Exception while calling service of node '{target}': {exc}",
                      file=sys.stderr)
                continue
            names = sorted(response.result.names)
            types = {}
            if args.param_type and names:
                described = _call(p, DescribeParameters, f'{target}/describe_parameters',
                                  DescribeParameters.Request(names=names), args.spin_time,
                                  args.spin_time)
                types = {d.name: _TYPE_STRINGS.get(d.type, 'not set')
                         for d in described.descriptors}
            if not args.node_name:
                print(f'{target}:')
            for name in names:
                print(f'  {name} (type: {types[name]})' if args.param_type else f'  {name}')
    return 0


# -- ros2 topic ----------------------------------------------------------------------------
def _settled(p: _Participant, snapshot: Callable[[], _Snapshot], timeout_s: float) -> _Snapshot:
    """Poll ``snapshot()`` until it stops changing for GRAPH_SETTLE_S (or ``timeout_s``)."""
    end = time.monotonic() + timeout_s
    last = snapshot()
    changed = time.monotonic()
    while time.monotonic() < end:
        p.executor.spin_once(timeout_sec=POLL_S)
        now = snapshot()
        if now != last:
            last, changed = now, time.monotonic()
        elif time.monotonic() - changed >= GRAPH_SETTLE_S and _has_foreign(last):
            break
    return last


def _has_foreign(snapshot: Iterable[str | tuple[str, tuple[str, ...]]]) -> bool:
    # Something beyond our own /rosout and /parameter_events (or another node) is known.
    own = {'/rosout', '/parameter_events'}
    for item in snapshot:
        name = item[0] if isinstance(item, tuple) else item
        if name not in own and not name.startswith('/_ros2cli_clot_'):
            return True
    return False


def _topic_list(args: argparse.Namespace) -> int:
    with _Participant(args.use_sim_time) as p:
        def snapshot() -> list[tuple[str, tuple[str, ...]]]:
            return sorted((name, tuple(types))
                          for name, types in p.node.get_topic_names_and_types()
                          if args.include_hidden_topics or not _hidden(name))
        topics = _settled(p, snapshot, args.spin_time)
    if args.count_topics:
        print(len(topics))
        return 0
    for name, types in topics:
        print(f'{name} [{", ".join(types)}]' if args.show_types else name)
    return 0


def _message_class(type_name: str) -> type[Any]:
    parts = type_name.split('/')
    if len(parts) == 2:
        parts = [parts[0], 'msg', parts[1]]
    if len(parts) != 3 or not all(parts):
        raise VerbError('The passed message type is invalid')
    try:
        module = importlib.import_module(f'{parts[0]}.{parts[1]}')
        return getattr(module, parts[2])
    except (ImportError, AttributeError) as exc:
        raise VerbError('The passed message type is invalid') from exc


def _echo_qos(p: _Participant, topic: str, args: argparse.Namespace) -> 'QoSProfile':
    """Pick a QoS that matches the publishers (ros2cli's rule) unless the user chose one."""
    from rclpy.qos import (
        DurabilityPolicy,
        HistoryPolicy,
        QoSPresetProfiles,
        QoSProfile,
        ReliabilityPolicy,
    )
    if args.qos_profile:
        qos = QoSPresetProfiles.get_from_short_key(args.qos_profile)
    else:
        offers = [i.qos_profile for i in p.node.get_publishers_info_by_topic(topic)]
        reliable = bool(offers) and all(
            q.reliability == ReliabilityPolicy.RELIABLE for q in offers)
        latched = bool(offers) and all(
            q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offers)
        qos = QoSProfile(
            depth=10, history=HistoryPolicy.KEEP_LAST,
            reliability=ReliabilityPolicy.RELIABLE if reliable
            else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
            else DurabilityPolicy.VOLATILE)
    if args.qos_reliability:
        qos.reliability = ReliabilityPolicy.get_from_short_key(args.qos_reliability)
    if args.qos_durability:
        qos.durability = DurabilityPolicy.get_from_short_key(args.qos_durability)
    if args.qos_depth is not None:
        qos.depth = args.qos_depth
    return qos


def _topic_echo(args: argparse.Namespace) -> int:
    topic = args.topic_name if args.topic_name.startswith('/') else '/' + args.topic_name
    with _Participant(args.use_sim_time) as p:
        type_name = args.message_type
        if type_name is None:
            def find() -> list[str] | None:
                types = dict(p.node.get_topic_names_and_types()).get(topic)
                return types
            types = p.wait(find, args.spin_time)
            if not types:
                raise VerbError('Could not determine the type for the passed topic')
            if len(types) > 1:
                raise VerbError(f"Cannot echo topic '{topic}', as it contains more than one "
                                f"type: [{', '.join(types)}]")
            type_name = types[0]
        msg_class = _message_class(type_name)
        qos = _echo_qos(p, topic, args)
        received = []
        truncate = None if args.full_length else args.truncate_length

        def on_message(msg: Any) -> None:
            if args.csv:
                print(message_to_csv(msg, truncate_length=truncate, no_arr=args.no_arr,
                                     no_str=args.no_str), flush=True)
            else:
                print(message_to_yaml(msg, truncate_length=truncate, no_arr=args.no_arr,
                                      no_str=args.no_str, flow_style=args.flow_style),
                      end='---\n', flush=True)
            received.append(1)
        p.node.create_subscription(msg_class, topic, on_message, qos)
        end = None if args.timeout is None else time.monotonic() + args.timeout
        while p.context.ok() and not (args.once and received):
            if end is not None and time.monotonic() >= end:
                if args.once:
                    raise VerbError(f'Timeout after {args.timeout} seconds while waiting '
                                    f'for a message on {topic}')
                break
            p.executor.spin_once(timeout_sec=POLL_S)
    return 0


# -- message formatting (rosidl_runtime_py.convert's formats) ------------------------------
def _type_name(value_type: 'AbstractType') -> str:
    from rosidl_parser import definition as d
    if isinstance(value_type, d.BasicType):
        return value_type.typename
    if isinstance(value_type, d.AbstractString):
        return 'string'
    if isinstance(value_type, d.AbstractWString):
        return 'wstring'
    if isinstance(value_type, d.NamespacedType):
        return '/'.join(value_type.namespaced_name())
    return 'unknown'


def _array_info(value: Sized, field_type: 'AbstractNestedType') -> str:
    from rosidl_parser import definition as d
    name = _type_name(field_type.value_type)
    if isinstance(field_type, d.Array):
        return f'<array type: {name}[{field_type.size}]>'
    if isinstance(field_type, d.BoundedSequence):
        return f'<sequence type: {name}[{field_type.maximum_size}], length: {len(value)}>'
    return f'<sequence type: {name}, length: {len(value)}>'


def _is_message(value: object) -> bool:
    return hasattr(value, 'get_fields_and_field_types') and hasattr(value, 'SLOT_TYPES')


def _convert(value: object, field_type: 'AbstractType | None', truncate_length: int | None,
             no_arr: bool, no_str: bool) -> object:
    import numpy as np
    if isinstance(value, bytes):
        shown = value if truncate_length is None else value[:truncate_length]
        text = ''.join(chr(c) for c in shown)
        return text + '...' if len(shown) < len(value) else text
    if isinstance(value, str):
        if no_str:
            return f'<string length: <{len(value)}>>'
        if truncate_length is not None and len(value) > truncate_length:
            return value[:truncate_length] + '...'
        return value
    if isinstance(value, (list, tuple, array.array, np.ndarray)):
        if no_arr and field_type is not None:
            return _array_info(value, field_type)
        items = list(value)
        cut = truncate_length is not None and len(items) > truncate_length
        if cut:
            items = items[:truncate_length]
        items = [_convert(v, None, truncate_length, no_arr, no_str) for v in items]
        if cut:
            items.append('...')
        return tuple(items) if isinstance(value, tuple) else items
    if isinstance(value, np.generic):
        return value.item()
    if _is_message(value):
        return message_to_dict(value, truncate_length=truncate_length, no_arr=no_arr,
                               no_str=no_str)
    return value


def message_to_dict(msg: Any, *, truncate_length: int | None = None, no_arr: bool = False,
                    no_str: bool = False) -> dict[str, object]:
    """Fields of ``msg`` in definition order, nested messages as dicts."""
    return {name: _convert(getattr(msg, name), field_type, truncate_length, no_arr, no_str)
            for name, field_type in zip(msg.get_fields_and_field_types(), msg.SLOT_TYPES)}


def message_to_yaml(msg: Any, *, truncate_length: int | None = None, no_arr: bool = False,
                    no_str: bool = False, flow_style: bool = False) -> str:
    """Return ``msg`` as YAML, in the layout of ``ros2 topic echo``."""
    import yaml

    class _Dumper(yaml.SafeDumper):
        pass

    _Dumper.add_representer(dict, lambda dumper, data: dumper.represent_mapping(
        'tag:yaml.org,2002:map', data.items()))
    return yaml.dump(message_to_dict(msg, truncate_length=truncate_length, no_arr=no_arr,
                                     no_str=no_str),
                     Dumper=_Dumper, allow_unicode=True, width=sys.maxsize,
                     default_flow_style=flow_style, sort_keys=False)


def message_to_csv(msg: Any, *, truncate_length: int | None = None, no_arr: bool = False,
                   no_str: bool = False) -> str:
    """Return ``msg`` as comma-separated values, as ``ros2 topic echo --csv``."""
    def flat(value: object) -> list[str]:
        if isinstance(value, dict):
            return [item for v in value.values() for item in flat(v)]
        if isinstance(value, (list, tuple)):
            return [item for v in value for item in flat(v)]
        return [str(value)]
    return ','.join(flat(message_to_dict(msg, truncate_length=truncate_length,
                                         no_arr=no_arr, no_str=no_str)))


# -- argument parsing ----------------------------------------------------------------------
def _common(parser: argparse.ArgumentParser, spin_time: bool = True) -> None:
    if spin_time:
        parser.add_argument(
            '--spin-time', type=float, default=DEFAULT_SPIN_TIME_S,
            help='Longest time in seconds to wait for discovery (there is no daemon; the '
                 'call returns as soon as what it needs is discovered) (default %(default)s)')
    parser.add_argument('-s', '--use-sim-time', action='store_true',
                        help='Enable ROS simulation time')
    parser.add_argument('--no-daemon', action='store_true',
                        help='Accepted for compatibility: this front end never uses a daemon')


def _nonnegative_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        value = -1
    if value < 0:
        raise argparse.ArgumentTypeError('value must be non-negative integer')
    return value


def add_verbs(verbs: 'argparse._SubParsersAction[argparse.ArgumentParser]') -> None:
    """Add the ``param`` and ``topic`` commands to the ``ros2`` parser's subparsers."""
    param = verbs.add_parser('param', help='Various param related sub-commands')
    param.set_defaults(verb_parser=param)
    param_verbs = param.add_subparsers(dest='param_verb',
                                       metavar='Call `ros2 param <command> -h` for more detail')
    p_set = param_verbs.add_parser('set', help='Set parameter')
    _common(p_set, spin_time=False)
    p_set.add_argument('node_name', help='Name of the ROS node')
    p_set.add_argument('--include-hidden-nodes', action='store_true',
                       help='Consider hidden nodes as well')
    p_set.add_argument('parameter_name', help='Name of the parameter')
    p_set.add_argument('value', help='Value of the parameter')
    p_set.add_argument('--timeout', metavar='N', type=float, default=DEFAULT_SPIN_TIME_S,
                       help='Wait for N seconds until node becomes available '
                            '(default %(default)s sec; ros2cli: 1, with a daemon)')
    p_set.add_argument('--service-timeout', metavar='N', type=float,
                       help='Maximum time to wait for service response in seconds '
                            '(default: waits indefinitely)')
    p_set.set_defaults(func=_param_set)

    p_get = param_verbs.add_parser('get', help='Get parameter')
    _common(p_get, spin_time=False)
    p_get.add_argument('node_name', help='Name of the ROS node')
    p_get.add_argument('--include-hidden-nodes', action='store_true',
                       help='Consider hidden nodes as well')
    p_get.add_argument('parameter_name', help='Name of the parameter')
    p_get.add_argument('--hide-type', action='store_true', help='Hide the type information')
    p_get.add_argument('--timeout', metavar='N', type=float, default=DEFAULT_SPIN_TIME_S,
                       help='Wait for N seconds until node becomes available '
                            '(default %(default)s sec)')
    p_get.set_defaults(func=_param_get)

    p_list = param_verbs.add_parser('list', help='Output a list of available parameters')
    _common(p_list)
    p_list.add_argument('node_name', nargs='?', help='Name of the ROS node')
    p_list.add_argument('--include-hidden-nodes', action='store_true',
                        help='Consider hidden nodes as well')
    p_list.add_argument('--param-prefixes', nargs='+', default=[],
                        help='Only list parameters with the provided prefixes')
    p_list.add_argument('--param-type', action='store_true',
                        help='Print parameter types with parameter names')
    p_list.set_defaults(func=_param_list)

    topic = verbs.add_parser('topic', help='Various topic related sub-commands')
    topic.set_defaults(verb_parser=topic)
    topic_verbs = topic.add_subparsers(dest='topic_verb',
                                       metavar='Call `ros2 topic <command> -h` for more detail')
    t_list = topic_verbs.add_parser('list', help='Output a list of available topics')
    _common(t_list)
    t_list.add_argument('-t', '--show-types', action='store_true',
                        help='Additionally show the topic type')
    t_list.add_argument('-c', '--count-topics', action='store_true',
                        help='Only display the number of topics discovered')
    t_list.add_argument('--include-hidden-topics', action='store_true',
                        help='Consider hidden topics as well')
    t_list.set_defaults(func=_topic_list)

    echo = topic_verbs.add_parser('echo', help='Output messages from a topic')
    _common(echo)
    echo.add_argument('topic_name', help="Name of the ROS topic to listen to (e.g. '/chatter')")
    echo.add_argument('message_type', nargs='?',
                      help="Type of the ROS message (e.g. 'std_msgs/msg/String')")
    echo.add_argument('--qos-profile', choices=['unknown', 'system_default', 'sensor_data',
                                                'services_default', 'parameters',
                                                'parameter_events', 'action_status_default'],
                      help='Quality of service preset profile to subscribe with')
    echo.add_argument('--qos-depth', metavar='N', type=int,
                      help='Queue size setting to subscribe with')
    echo.add_argument('--qos-history', choices=['system_default', 'keep_last', 'keep_all'],
                      help='History of samples setting to subscribe with (accepted)')
    echo.add_argument('--qos-reliability', choices=['system_default', 'reliable',
                                                    'best_effort'],
                      help='Quality of service reliability setting to subscribe with')
    echo.add_argument('--qos-durability', choices=['system_default', 'transient_local',
                                                   'volatile'],
                      help='Quality of service durability setting to subscribe with')
    echo.add_argument('--csv', action='store_true',
                      help='Output all recursive fields separated by commas')
    echo.add_argument('--full-length', '-f', action='store_true',
                      help='Output all elements for arrays, bytes, and string')
    echo.add_argument('--truncate-length', '-l', type=_nonnegative_int,
                      default=DEFAULT_TRUNCATE_LENGTH,
                      help='The length to truncate arrays, bytes, and string to '
                           '(default: %(default)s)')
    echo.add_argument('--no-arr', action='store_true', help="Don't print array fields")
    echo.add_argument('--no-str', action='store_true', help="Don't print string fields")
    echo.add_argument('--flow-style', action='store_true',
                      help='Print collections in the block style (not available with csv)')
    echo.add_argument('--once', action='store_true', help='Print the first message and exit')
    echo.add_argument('--timeout', type=float,
                      help='Seconds to wait for a message (with --once: fail after it)')
    echo.set_defaults(func=_topic_echo)
