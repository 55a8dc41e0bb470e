"""Parameters of the rig's nodes: declared with descriptors and ranges, validated, applied live.

Every parameter of ../shared/INTERFACE.md is described by a :class:`ParamSpec` and declared by
:class:`NodeParameters`, which

- gives each a ``ParameterDescriptor`` with a description and, for numbers, a range
  (``FloatingPointRange`` / ``IntegerRange``, enforced by rclpy); fixed ones are ``read_only``;
- rejects what rclpy lets through: non-finite numbers (rclpy's range check passes NaN),
  exclusive bounds, strings outside a fixed set of values; a rejected value leaves the running
  value as it was and the caller gets a one-line reason;
- accepts an integer for a double parameter (``ros2 param set /magnet_driver frequency_hz 40``,
  ``-p frequency_hz:=40``), which plain rclpy refuses as a type change;
- validates start-up overrides (``--ros-args -p ...``, launch YAML) before declaring, so a bad
  one stops the node with :class:`ParameterError` (one line, no traceback) instead of
  silently falling back to the default;
- keeps the current values in a dict and calls ``on_change(names)`` after a successful
  runtime change, so nodes apply changes without a restart.
"""

from collections.abc import Callable, Iterable
from dataclasses import dataclass
import math
from typing import Union

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.node import Node
from rclpy.parameter import Parameter

Value = Union[bool, int, float, str]


class ParameterError(Exception):
    """A parameter value given at start-up is invalid; the message is one line for the user."""


@dataclass(frozen=True)
class ParamSpec:
    """One declared parameter: name, default, description, and what values it takes."""

    name: str
    default: Value
    description: str
    range: tuple[float, float] | None = None  # inclusive [from, to] unless exclusive_min
    exclusive_min: bool = False
    choices: tuple[str, ...] | None = None
    read_only: bool = False

    @property
    def type_(self) -> Parameter.Type:
        return Parameter.Type.from_parameter_value(self.default)

    def descriptor(self) -> ParameterDescriptor:
        text = self.description
        if self.choices:
            text += ' One of: ' + ', '.join(self.choices) + '.'
        if self.exclusive_min and self.range:
            text += f' Must be greater than {self.range[0]:g}.'
        descriptor = ParameterDescriptor(
            name=self.name, type=self.type_.value, description=text, read_only=self.read_only)
        if self.range is not None and self.type_ == Parameter.Type.DOUBLE:
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=float(self.range[0]), to_value=float(self.range[1]), step=0.0)]
        elif self.range is not None and self.type_ == Parameter.Type.INTEGER:
            descriptor.integer_range = [IntegerRange(
                from_value=int(self.range[0]), to_value=int(self.range[1]), step=0)]
        if self.choices:
            descriptor.additional_constraints = 'one of: ' + ', '.join(self.choices)
        return descriptor

    def check(self, value: object) -> str | None:
        """Return why ``value`` is not acceptable, or None when it is."""
        expected = self.type_
        if expected == Parameter.Type.DOUBLE:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                return f'{self.name} must be a number, got {value!r}'
            if not math.isfinite(value):
                return f'{self.name} must be a finite number, got {value!r}'
        elif expected == Parameter.Type.INTEGER:
            if isinstance(value, bool) or not isinstance(value, int):
                return f'{self.name} must be an integer, got {value!r}'
        elif expected == Parameter.Type.BOOL:
            if not isinstance(value, bool):
                return f'{self.name} must be true or false, got {value!r}'
        elif expected == Parameter.Type.STRING and not isinstance(value, str):
            return f'{self.name} must be a string, got {value!r}'
        if self.range is not None:
            low, high = self.range
            if value < low or value > high or (self.exclusive_min and value <= low):
                bracket = '(' if self.exclusive_min else '['
                return f'{self.name} = {value!r} is out of range {bracket}{low:g}, {high:g}]'
        if self.choices is not None and value not in self.choices:
            return f'{self.name} must be one of {", ".join(self.choices)}, got {value!r}'
        return None


def _coerced(spec: ParamSpec, parameter: Parameter) -> Parameter:
    """Return ``parameter`` with an integer value turned into a double where ``spec`` wants one."""
    if (spec.type_ == Parameter.Type.DOUBLE and parameter.type_ == Parameter.Type.INTEGER):
        return Parameter(parameter.name, Parameter.Type.DOUBLE, float(parameter.value))
    return parameter


class NodeParameters:
    """Declares ``specs`` on ``node`` and keeps their current values (``params['name']``)."""

    def __init__(self, node: Node, specs: Iterable[ParamSpec],
                 on_change: Callable[[set[str]], None] | None = None) -> None:
        self._node = node
        self._specs = {spec.name: spec for spec in specs}
        self._on_change = on_change
        self.values: dict[str, Value] = {}
        overrides = node._parameter_overrides  # rclpy keeps --ros-args/-p values here
        for spec in self._specs.values():
            override = overrides.get(spec.name)
            if override is not None:
                override = _coerced(spec, override)
                reason = spec.check(override.value)
                if reason is not None:
                    raise ParameterError(f'{node.get_name()}: invalid parameter: {reason}')
                overrides[spec.name] = override
            declared = node.declare_parameter(spec.name, spec.default, spec.descriptor())
            self.values[spec.name] = declared.value
        node.add_pre_set_parameters_callback(self._pre_set)
        node.add_on_set_parameters_callback(self._on_set)
        node.add_post_set_parameters_callback(self._post_set)

    def __getitem__(self, name: str) -> Value:
        return self.values[name]

    def _pre_set(self, parameters: list[Parameter]) -> list[Parameter]:
        return [_coerced(self._specs[p.name], p) if p.name in self._specs else p
                for p in parameters]

    def _on_set(self, parameters: list[Parameter]) -> SetParametersResult:
        # Judge only our own parameters (rclpy's advice); leave use_sim_time & co. to rclpy.
        for parameter in parameters:
            spec = self._specs.get(parameter.name)
            if spec is None or parameter.type_ != spec.type_:
                continue  # a wrong type is refused by rclpy with its own reason
            reason = spec.check(parameter.value)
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
    """Switch ``node`` to simulated time unless ``use_sim_time`` was given explicitly.

    Every rig node but robot_sim runs on robot_sim's ``/clock`` (INTERFACE.md, "Time"), also
    when started on its own; ``-p use_sim_time:=false`` runs it on the wall clock instead.
    """
    if 'use_sim_time' not in node._parameter_overrides:
        node.set_parameters([Parameter('use_sim_time', Parameter.Type.BOOL, True)])
