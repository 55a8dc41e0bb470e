"""ROS parameters of every clot_ros node, derived from the settings schema (clot_ros.schema).

A node lists its parameters as a settings dataclass (or takes the fields of its library's
configuration, as the camera does); :func:`param_specs` turns the fields into
:class:`ParamSpec` and :class:`NodeParameters` declares them. So each parameter's type,
default, range, unit and description are written once, in the dataclass. NodeParameters

- gives each a ``ParameterDescriptor`` with the description, the unit and, for numbers, the
  range (``FloatingPointRange`` / ``IntegerRange``, enforced by rclpy); read-only ones are
  ``read_only``;
- rejects what rclpy lets through with :func:`clot_ros.schema.check_value`: non-finite numbers
  (rclpy's range check passes NaN), an open lower bound, strings outside the choices; a
  rejected value leaves the running value as it was and the caller gets a one-line reason;
- accepts an integer for a double parameter (``ros2 param set /magnet_driver frequency_hz
  40``, ``-p frequency_hz:=40``), which plain rclpy refuses as a type change, and a bool for
  a string parameter with a YAML 1.1 boolean word among its choices (``-p
  control_mode:=off`` arrives as false);
- validates start-up values (``--ros-args -p ...``, launch YAML) before declaring, and then
  all of them together with ``check``, so a bad one stops the node with
  :class:`ParameterError` (one line naming the node, exit 2) instead of being replaced by the
  default or accepted and found unusable later;
- finds the start-up values that no node they reached declares (:func:`unknown_overrides`):
  rclpy ignores them, so ``-p frequncy_hz:=30`` would run at the default; sim_node refuses
  them;
- refuses to change ``use_sim_time`` once the node runs (every rig node shares robot_sim's
  clock; sim_node even shares one TimeSource);
- keeps the current values (``params['name']``, or typed: ``params.build(Schema)``) and calls
  ``on_change(names)`` after a successful runtime change; ``check(values)`` judges a change
  that spans several parameters (the style of rclpy's on-set callbacks: only our own).
"""

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import MISSING, dataclass
import difflib
import typing
from typing import Any, TypeVar

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter

from clot_ros.ros import rclpy_internals
from clot_ros.ros.sim_time import WallClockRefused, use_simulated_time
from clot_ros.schema import Setting, check_value, from_values, settings_of

T = TypeVar('T')
_SCALAR_TYPES = {bool: Parameter.Type.BOOL, int: Parameter.Type.INTEGER,
                 float: Parameter.Type.DOUBLE, str: Parameter.Type.STRING}
_ARRAY_TYPES = {bool: Parameter.Type.BOOL_ARRAY, int: Parameter.Type.INTEGER_ARRAY,
                float: Parameter.Type.DOUBLE_ARRAY, str: Parameter.Type.STRING_ARRAY}


USE_SIM_TIME = 'use_sim_time'
USE_SIM_TIME_READ_ONLY = ("use_sim_time is read-only: every rig node runs on robot_sim's "
                          '/clock (the wall clock is not supported, at start-up either)')


# rclpy's QoS override parameters (``qos_overrides./topic.publisher.depth``): read only for
# publishers and subscriptions created with QoSOverridingOptions, which no clot_ros node uses.
_QOS_OVERRIDES_PREFIX = 'qos_overrides.'


class ParameterError(Exception):
    """A parameter value given at start-up is invalid; the message is one line for the user."""


def parameter_type(hint: Any) -> Parameter.Type:
    """Return the ROS parameter type of a settings field's Python type."""
    if hint in _SCALAR_TYPES:
        return _SCALAR_TYPES[hint]
    args = typing.get_args(hint)
    if typing.get_origin(hint) in (list, tuple) and args and args[0] in _ARRAY_TYPES:
        return _ARRAY_TYPES[args[0]]
    raise TypeError(f'no ROS parameter type for {hint!r}')


@dataclass(frozen=True)
class ParamSpec:
    """One declared parameter: name, Python type, default and its :class:`Setting`."""

    name: str
    hint: Any
    default: Any  # None: an array parameter declared without a value (unset)
    setting: Setting

    @property
    def type_(self) -> Parameter.Type:
        return parameter_type(self.hint)

    def descriptor(self) -> ParameterDescriptor:
        meta = self.setting
        text = meta.description
        if meta.choices:
            text += ' One of: ' + ', '.join(str(c) for c in meta.choices) + '.'
        if meta.low_open and meta.low is not None:
            text += f' Must be greater than {meta.low:g}.'
        descriptor = ParameterDescriptor(name=self.name, type=self.type_.value,
                                         description=text, read_only=meta.read_only)
        bounded = meta.low is not None or meta.high is not None
        if bounded and self.type_ == Parameter.Type.DOUBLE:
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=float(meta.low if meta.low is not None else -1e308),
                to_value=float(meta.high if meta.high is not None else 1e308), step=0.0)]
        elif bounded and self.type_ == Parameter.Type.INTEGER:
            descriptor.integer_range = [IntegerRange(
                from_value=int(meta.low if meta.low is not None else -2 ** 63),
                to_value=int(meta.high if meta.high is not None else 2 ** 63 - 1), step=0)]
        constraints = []
        if meta.choices:
            constraints.append('one of: ' + ', '.join(str(c) for c in meta.choices))
        if meta.unit:
            constraints.append(f'unit: {meta.unit}')
        descriptor.additional_constraints = '; '.join(constraints)
        return descriptor

    def check(self, value: object) -> str | None:
        """Return why ``value`` is not acceptable, or None when it is."""
        return check_value(self.name, self.hint, value, self.setting)[1]


def param_specs(schema: type, defaults: Mapping[str, Any] | None = None,
                exclude: Iterable[str] = ()) -> list[ParamSpec]:
    """Return the parameters of the settings dataclass ``schema`` (defaults: the fields').

    ``defaults`` supplies the defaults that come from elsewhere (a config file's values).
    """
    defaults = defaults or {}
    skip = set(exclude)
    specs = []
    for name, (hint, f, meta) in settings_of(schema).items():
        if name in skip:
            continue
        if name in defaults:
            default = defaults[name]
        elif f.default is not MISSING:
            default = f.default
        elif f.default_factory is not MISSING:
            default = f.default_factory()
        else:
            raise TypeError(f'{schema.__name__}.{name}: no default given')
        if isinstance(default, tuple):
            default = list(default)
        specs.append(ParamSpec(name, hint, default, meta))
    return specs


# YAML 1.1 spellings of a boolean: rcl and ros2cli read ``-p control_mode:=off`` and
# ``ros2 param set ... control_mode off`` as the bool false.
_YAML_BOOL_WORDS = {True: ('true', 'on', 'yes'), False: ('false', 'off', 'no')}


def _coerced(spec: ParamSpec, parameter: Parameter) -> Parameter:
    """Return ``parameter`` converted where ``spec`` wants it and nothing is lost.

    An integer becomes a double for a double parameter; a bool becomes the matching choice of
    a string parameter whose choices include a YAML 1.1 boolean word (``off``, ``on``, ...).
    """
    if spec.type_ == Parameter.Type.DOUBLE and parameter.type_ == Parameter.Type.INTEGER:
        return Parameter(parameter.name, Parameter.Type.DOUBLE, float(parameter.value))
    if spec.type_ == Parameter.Type.STRING and parameter.type_ == Parameter.Type.BOOL \
            and spec.setting.choices:
        for word in _YAML_BOOL_WORDS[bool(parameter.value)]:
            if word in spec.setting.choices:
                return Parameter(parameter.name, Parameter.Type.STRING, word)
    return parameter


class NodeParameters:
    """Declares ``specs`` on ``node`` and keeps their current values (``params['name']``)."""

    def __init__(self, node: Node, specs: Iterable[ParamSpec],
                 on_change: Callable[[set[str]], None] | None = None,
                 check: Callable[[dict[str, Any]], str | None] | None = None) -> None:
        self._node = node
        self._specs = {spec.name: spec for spec in specs}
        self._on_change = on_change
        self._check = check
        self.values: dict[str, Any] = {}
        overrides = rclpy_internals.parameter_overrides(node)
        for spec in self._specs.values():
            override = overrides.get(spec.name)
            if override is not None:
                override = _coerced(spec, override)
                reason = spec.check(override.value)
                if reason is not None:
                    raise ParameterError(f'{node.get_name()}: invalid parameter: {reason}')
                rclpy_internals.set_parameter_override(node, override)
            try:
                if spec.default is None or spec.default == []:
                    # An empty array: declared by type (rclpy cannot type []) with [] as its
                    # value, not uninitialised: get_parameters (ros2 param dump, the
                    # recorder) answers nothing at all for a node with an uninitialised one.
                    declared = node.declare_parameter(spec.name, spec.type_, spec.descriptor())
                    if declared.type_ == Parameter.Type.NOT_SET:
                        declared = rclpy_internals.initialise_empty_array(
                            node, spec.name, spec.type_)
                else:
                    declared = node.declare_parameter(spec.name, spec.default,
                                                      spec.descriptor())
            except ParameterException as exc:  # rclpy's own refusal (a start-up value)
                raise ParameterError(f'{node.get_name()}: invalid parameter: {exc}') from None
            value = declared.value
            self.values[spec.name] = list(value) if isinstance(value, (list, tuple)) else (
                [] if value is None else value)
        if check is not None:
            # Start-up values are judged as a runtime change would be: together.
            reason = check(dict(self.values))
            if reason is not None:
                raise ParameterError(f'{node.get_name()}: invalid parameters: {reason}')
        # Registered last: use_sim_time was settled before (use_sim_time_by_default).
        node.add_pre_set_parameters_callback(self._pre_set)
        node.add_on_set_parameters_callback(self._on_set)
        node.add_post_set_parameters_callback(self._post_set)

    def __getitem__(self, name: str) -> Any:
        return self.values[name]

    def build(self, cls: type[T], **extra: Any) -> T:
        """Return an instance of the dataclass ``cls`` from the current values of its fields."""
        return from_values(cls, self.values, **extra)

    def _pre_set(self, parameters: list[Parameter]) -> list[Parameter]:
        return [_coerced(self._specs[p.name], p) if p.name in self._specs else p
                for p in parameters]

    def _on_set(self, parameters: list[Parameter]) -> SetParametersResult:
        # Judge only our own parameters (rclpy's advice), and use_sim_time: the rig's nodes
        # share robot_sim's clock, so one node switching clocks would break every stamp.
        mine = {}
        for parameter in parameters:
            if parameter.name == USE_SIM_TIME:
                return SetParametersResult(successful=False, reason=USE_SIM_TIME_READ_ONLY)
            spec = self._specs.get(parameter.name)
            if spec is None or parameter.type_ != spec.type_:
                continue  # a wrong type is refused by rclpy with its own reason
            reason = spec.check(parameter.value)
            if reason is not None:
                return SetParametersResult(successful=False, reason=reason)
            mine[parameter.name] = parameter.value
        if mine and self._check is not None:
            reason = self._check(dict(self.values, **mine))
            if reason is not None:
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def _post_set(self, parameters: list[Parameter]) -> None:
        changed = set()
        for parameter in parameters:
            spec = self._specs.get(parameter.name)
            if spec is not None and self.values.get(parameter.name) != parameter.value:
                self.values[parameter.name] = parameter.value
                changed.add(parameter.name)
        if changed and self._on_change is not None:
            self._on_change(changed)


def use_sim_time_by_default(node: Node) -> None:
    """Put ``node`` on simulated time (:func:`clot_ros.ros.sim_time.use_simulated_time`).

    Every rig node but robot_sim runs on robot_sim's ``/clock`` (INTERFACE.md, "Time"), also
    when started on its own; ``-p use_sim_time:=false`` is refused (:class:`ParameterError`,
    one line, exit 2).
    """
    try:
        use_simulated_time(node)
    except WallClockRefused as exc:
        raise ParameterError(str(exc)) from None


def unknown_overrides(nodes: Sequence[Node], known: Iterable[str] = ()) -> str | None:
    """Say which start-up parameters given to ``nodes`` none of them declares (None: all known).

    A value reaches every node of the process (``-p name:=v``, a params file's ``/**``) or one
    (``-p node:name:=v``); it is unknown when no node it reached declares it and it is not in
    ``known`` (the parameters of nodes this run leaves out). The answer is one line naming
    each, with the closest declared name (a typo runs at the default otherwise).
    """
    left_out = set(known)
    reached: dict[str, list[Node]] = {}
    for node in nodes:
        for name in rclpy_internals.parameter_overrides(node):
            reached.setdefault(name, []).append(node)
    unknown = sorted(name for name, receivers in reached.items() if name not in left_out
                     and not any(node.has_parameter(name) for node in receivers))
    if not unknown:
        return None
    declared = sorted({name for node in nodes
                       for name in node.list_parameters([], 0).names} | left_out)
    described = []
    for name in unknown:
        owners = [node.get_name() for node in nodes if node.has_parameter(name)]
        if owners:  # -p robot_sim:frequency_hz:=30
            given = ', '.join(node.get_name() for node in reached[name])
            described.append(f'{name} (given to {given}; it is a parameter of '
                             f'{", ".join(owners)})')
        elif name.startswith(_QOS_OVERRIDES_PREFIX):
            described.append(f'{name} (no clot_ros node takes QoS overrides)')
        else:
            close = difflib.get_close_matches(name, declared, n=1)
            described.append(f'{name} (did you mean {close[0]}?)' if close else name)
    one = len(unknown) == 1
    return (f'unknown parameter{"" if one else "s"} {", ".join(described)}: no node '
            f'{"it was" if one else "they were"} given to declares {"it" if one else "them"}')
