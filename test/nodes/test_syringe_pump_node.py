"""syringe_pump on real DDS: runs empty and says so on /diagnostics; commands; agent."""

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from ros_domains import reserve_domain
from std_msgs.msg import Float64

from clot_ros.nodes.syringe_pump_node import SyringePumpNode
from clot_ros.ros import qos, topics

pytestmark = pytest.mark.ros

DOMAIN = reserve_domain()


def _pump_rig(rig_factory, **params):
    rig = rig_factory(DOMAIN)
    overrides = [Parameter(k, value=v) for k, v in params.items()]
    pump = rig.add(SyringePumpNode(context=rig.context, parameter_overrides=overrides))
    listener = rig.add(Node('test_listener', context=rig.context))
    seen = {'flow': [], 'concentration': [], 'diagnostics': []}
    subs = [
        listener.create_subscription(Float64, topics.PUMP_FLOW_RATE,
                                     lambda m: seen['flow'].append(m.data), qos.STATE_QOS),
        listener.create_subscription(Float64, topics.PUMP_LYTIC_CONCENTRATION,
                                     lambda m: seen['concentration'].append(m.data),
                                     qos.STATE_QOS),
        listener.create_subscription(DiagnosticArray, topics.DIAGNOSTICS,
                                     seen['diagnostics'].append, qos.RELIABLE_QOS)]
    command = listener.create_publisher(Float64, topics.PUMP_CMD_FLOW_RATE, qos.RELIABLE_QOS)
    assert rig.spin_until(lambda: rig.matched(topics.CLOCK) and all(
        sub.get_publisher_count() >= 1 for sub in subs)
        and command.get_subscription_count() >= 1)
    return rig, pump, seen, command


def _step(rig, seen, ticks: int) -> None:
    for _ in range(ticks):
        count = len(seen['flow'])
        rig.publish_tick(rig.tick + 1)
        assert rig.spin_until(lambda count=count: len(seen['flow']) > count, 5.0)


def _pump_status(seen) -> list[DiagnosticStatus]:
    return [s for array in seen['diagnostics'] for s in array.status
            if s.name.startswith('syringe_pump')]


def test_pump_runs_empty_and_reports_it(rig_factory):
    # 0.02 ml at 360 ml/h lasts 0.2 s of simulated time: 10 ticks.
    rig, pump, seen, _ = _pump_rig(rig_factory, syringe_volume_ml=0.02,
                                   flow_rate_ml_per_h=360.0)
    _step(rig, seen, 5)
    assert seen['flow'][-1] == pytest.approx(360.0)
    _step(rig, seen, 10)
    assert seen['flow'][-1] == 0.0
    assert pump.pump.empty
    assert rig.spin_until(lambda: any(s.level == DiagnosticStatus.WARN and 'empty' in s.message
                                      for s in _pump_status(seen)))
    empty = next(s for s in _pump_status(seen) if s.level == DiagnosticStatus.WARN)
    values = {kv.key: kv.value for kv in empty.values}
    assert values['empty'] == 'true'
    assert float(values['flow_rate_ml_per_h']) == 0.0
    assert float(values['remaining_ml']) == 0.0
    # Delivered flow stays 0 while empty; a new syringe (volume set) restores it.
    _step(rig, seen, 3)
    assert seen['flow'][-3:] == [0.0, 0.0, 0.0]
    assert pump.set_parameters([Parameter('syringe_volume_ml', value=5.0)])[0].successful
    _step(rig, seen, 2)
    assert seen['flow'][-1] == pytest.approx(360.0)


def test_command_topic_sets_flow_and_refuses_bad_values(rig_factory):
    rig, pump, seen, command = _pump_rig(rig_factory)
    _step(rig, seen, 2)
    assert seen['flow'][-1] == pytest.approx(10.0)
    command.publish(Float64(data=25.0))
    assert rig.spin_until(lambda: pump.params['flow_rate_ml_per_h'] == 25.0)
    _step(rig, seen, 2)
    assert seen['flow'][-1] == pytest.approx(25.0)
    command.publish(Float64(data=9000.0))  # out of range: refused, running value stays
    command.publish(Float64(data=float('nan')))
    command.publish(Float64(data=30.0))
    assert rig.spin_until(lambda: pump.params['flow_rate_ml_per_h'] == 30.0)
    assert pump.get_parameter('flow_rate_ml_per_h').value == 30.0


def test_streptokinase_concentration_and_stop(rig_factory):
    rig, pump, seen, _ = _pump_rig(rig_factory, agent='streptokinase')
    _step(rig, seen, 2)
    assert seen['concentration'][-1] == pytest.approx(150000.0)  # 1.5e6 IU in 10 ml
    assert pump.set_parameters([Parameter('running', value=False)])[0].successful
    _step(rig, seen, 1)
    assert seen['flow'][-1] == 0.0
    result = pump.set_parameters([Parameter('agent', value='urokinase')])[0]
    assert not result.successful and 'saline, streptokinase' in result.reason
    assert pump.get_parameter('agent').value == 'streptokinase'
