"""ROS parameters derived from a settings dataclass (clot_ros.ros.parameters) on real rclpy."""

from dataclasses import dataclass

import pytest
import rclpy
from rclpy.context import Context
from rclpy.node import Node
from rclpy.parameter import Parameter
from ros_domains import reserve_domain

from clot_ros.ros.parameters import NodeParameters, ParameterError, param_specs
from clot_ros.schema import setting

pytestmark = pytest.mark.ros
DOMAIN = reserve_domain()


@dataclass(frozen=True, kw_only=True)
class Gains:
    gain: float = setting('Proportional gain.', default=1.0, unit='1/s', low=0.0, high=10.0)
    limit: float = setting('Upper limit.', default=5.0, low=0.0, high=10.0)
    names: list[str] = setting('Topic names (unset: all).', default=None, read_only=True)
    mode: str = setting('Mode.', default='on', choices=('on', 'off'), read_only=True)


def _check(values: dict) -> str | None:
    return 'gain must not exceed limit' if values['gain'] > values['limit'] else None


@pytest.fixture
def make_node():
    context = Context()
    rclpy.init(context=context, domain_id=DOMAIN)
    nodes = []

    def make(overrides=(), **kwargs):
        node = Node('gains', context=context, parameter_overrides=list(overrides))
        changes: list[set[str]] = []
        params = NodeParameters(node, param_specs(Gains, **kwargs), on_change=changes.append,
                                check=_check)
        nodes.append(node)
        return node, params, changes
    yield make
    for node in nodes:
        node.destroy_node()
    rclpy.try_shutdown(context=context)


def test_declared_with_descriptor_default_and_typed_values(make_node):
    node, params, _ = make_node()
    assert params.build(Gains) == Gains(names=[])
    descriptor = node.describe_parameter('gain')
    assert descriptor.description == 'Proportional gain.'
    assert 'unit: 1/s' in descriptor.additional_constraints
    assert descriptor.floating_point_range[0].to_value == 10.0
    assert node.describe_parameter('mode').read_only
    assert node.has_parameter('names')
    # An array declared without a value reads [] (not uninitialised: get_parameters would
    # answer nothing for the whole node).
    assert node.get_parameter('names').value == []


def test_runtime_change_checked_alone_and_together(make_node):
    node, params, changes = make_node()
    assert node.set_parameters([Parameter('gain', value=4)])[0].successful  # int for double
    assert params['gain'] == 4.0 and changes == [{'gain'}]
    refused = node.set_parameters([Parameter('gain', value=6.0)])[0]
    assert not refused.successful and refused.reason == 'gain must not exceed limit'
    assert not node.set_parameters([Parameter('gain', value=float('nan'))])[0].successful
    assert params['gain'] == 4.0 and len(changes) == 1


def test_bad_start_up_value_is_one_line_naming_it(make_node):
    with pytest.raises(ParameterError, match=r'^gains: invalid parameter: mode must be one of'):
        make_node([Parameter('mode', value='maybe')])


def test_defaults_from_elsewhere_and_start_up_overrides(make_node):
    _, params, _ = make_node([Parameter('gain', value=2)], defaults={'limit': 8.0})
    assert params['gain'] == 2.0 and params['limit'] == 8.0


def test_start_up_values_are_also_checked_together(make_node):
    with pytest.raises(ParameterError, match=r'^gains: invalid parameters: gain must not exceed'):
        make_node([Parameter('gain', value=6.0)])


def test_use_sim_time_is_read_only_once_the_node_runs(make_node):
    node, _, _ = make_node()
    result = node.set_parameters([Parameter('use_sim_time', value=True)])[0]
    assert not result.successful and 'use_sim_time is read-only' in result.reason
    assert node.get_parameter('use_sim_time').value is False
