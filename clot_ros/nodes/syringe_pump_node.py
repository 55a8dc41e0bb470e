"""``syringe_pump``: the rig's dual syringe pump (the paper's Genie Plus).

Delivers ``flow_rate_ml_per_h`` of ``agent`` from a syringe of ``syringe_volume_ml``
(:class:`clot_ros.nodes.devices.SyringePump`), on simulated time (``use_sim_time`` defaults
to true; robot_sim owns ``/clock``).

- ``/pump/flow_rate_ml_per_h`` (std_msgs/Float64): 50 Hz (every tick), QoS STATE (reliable,
  volatile, depth 50);
- ``/pump/lytic_concentration_iu_per_ml`` (std_msgs/Float64): 50 Hz, STATE;
- ``/diagnostics`` (diagnostic_msgs/DiagnosticArray): 1 Hz and at once when the syringe runs
  empty, DIAGNOSTICS;
- subscribed: ``/pump/cmd_flow_rate_ml_per_h`` (std_msgs/Float64), COMMAND (reliable, depth 10).

The delivered flow is 0 while stopped (``running`` false) or empty; the concentration is that
of the syringe's contents (``dose_iu`` / ``syringe_volume_ml`` for streptokinase: 150,000 IU/ml
for the paper's full dose, 0 for saline), 0 once empty. A command on
``/pump/cmd_flow_rate_ml_per_h`` sets the ``flow_rate_ml_per_h`` parameter (same range check;
an invalid command is refused with a warning), so ``ros2 param get`` always shows the set flow.

Parameters: ``flow_rate_ml_per_h`` (10.0, [0, 500]), ``agent`` (``saline`` |
``streptokinase``), ``running`` (true) — all runtime; ``syringe_volume_ml`` (10.0, (0, 60],
runtime: setting it puts in a full syringe of that volume), ``dose_iu`` (1.5e6, [0, 1e8]: the
streptokinase in a full syringe, runtime).
"""

import sys

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.time import Time
from std_msgs.msg import Float64

from clot_ros import qos, topics
from clot_ros.log.cdr import CdrTemplate
from clot_ros.nodes.devices import AGENTS, FULL_DOSE_IU, SYRINGE_VOLUME_ML, PumpOutput, SyringePump
from clot_ros.nodes.lifecycle import run_single
from clot_ros.nodes.lockstep import TICK_HZ, TICK_PERIOD_S
from clot_ros.nodes.parameters import NodeParameters, ParamSpec, use_sim_time_by_default

NODE_NAME = 'syringe_pump'
DIAGNOSTICS_EVERY_TICKS = TICK_HZ  # 1 Hz
HARDWARE_ID = 'genie_plus_gt-4201d-12'


class SyringePumpNode(Node):
    """The syringe pump; see the module docstring for topics and parameters."""

    def __init__(self, **kwargs) -> None:
        super().__init__(NODE_NAME, **kwargs)
        use_sim_time_by_default(self)
        self.params = NodeParameters(self, [
            ParamSpec('flow_rate_ml_per_h', 10.0, 'Set flow rate of the pump (ml/h).',
                      range=(0.0, 500.0)),
            ParamSpec('agent', 'saline', 'Fluid in the syringe.', choices=AGENTS),
            ParamSpec('running', True, 'Pump running; false stops the flow.'),
            ParamSpec('syringe_volume_ml', SYRINGE_VOLUME_ML,
                      'Volume of a full syringe (ml); setting it puts in a full syringe.',
                      range=(0.0, 60.0), exclusive_min=True),
            ParamSpec('dose_iu', FULL_DOSE_IU,
                      "Streptokinase in a full syringe (IU); the paper's full dose is "
                      '1,500,000 IU in 10 ml.', range=(0.0, 1e8)),
        ], on_change=self._on_params_changed)
        self.pump = SyringePump(float(self.params['syringe_volume_ml']),
                                float(self.params['dose_iu']))
        self._last_ns: int | None = None
        self._ticks = 0
        self._was_empty = False
        self.output = PumpOutput(0.0, 0.0, self.pump.remaining_ml, False)

        self._pub_flow = self.create_publisher(Float64, topics.PUMP_FLOW_RATE, qos.STATE_QOS)
        self._pub_concentration = self.create_publisher(
            Float64, topics.PUMP_LYTIC_CONCENTRATION, qos.STATE_QOS)
        self._pub_diagnostics = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS,
                                                      qos.DIAGNOSTICS_QOS)
        self.create_subscription(Float64, topics.PUMP_CMD_FLOW_RATE, self._on_command,
                                 qos.COMMAND_QOS)
        self._cdr_float = float64_template()  # the two 50 Hz values, published serialised
        self._timer = self.create_timer(TICK_PERIOD_S, self._on_tick)

    def _on_params_changed(self, names: set[str]) -> None:
        if 'syringe_volume_ml' in names:
            self.pump.refill(float(self.params['syringe_volume_ml']))
        if 'dose_iu' in names:
            self.pump.dose_iu = float(self.params['dose_iu'])
        self.get_logger().info(', '.join(f'{n} = {self.params[n]}' for n in sorted(names)))

    def _on_command(self, msg: Float64) -> None:
        result = self.set_parameters([Parameter('flow_rate_ml_per_h', Parameter.Type.DOUBLE,
                                                float(msg.data))])[0]
        if not result.successful:
            self.get_logger().warning(f'flow command refused: {result.reason}')

    def _on_tick(self) -> None:
        now = self.get_clock().now()
        now_ns = now.nanoseconds
        dt_s = 0.0
        if self._last_ns is not None and now_ns > self._last_ns:
            dt_s = (now_ns - self._last_ns) * 1e-9
        self._last_ns = now_ns
        self.output = self.pump.advance(dt_s, float(self.params['flow_rate_ml_per_h']),
                                        bool(self.params['running']), str(self.params['agent']))
        pack = self._cdr_float.pack
        self._pub_flow.publish(pack(0, (self.output.flow_rate_ml_per_h,)))
        self._pub_concentration.publish(pack(0, (self.output.lytic_concentration_iu_per_ml,)))
        ran_empty = self.output.empty and not self._was_empty
        if ran_empty:
            self.get_logger().warning('syringe empty: delivered flow is 0 ml/h')
        self._was_empty = self.output.empty
        if ran_empty or self._ticks % DIAGNOSTICS_EVERY_TICKS == 0:
            self._publish_diagnostics(now)
        self._ticks += 1

    def _publish_diagnostics(self, now: Time) -> None:
        out = self.output
        status = DiagnosticStatus(name=f'{NODE_NAME}: syringe', hardware_id=HARDWARE_ID)
        agent = str(self.params['agent'])
        if out.empty:
            status.level = DiagnosticStatus.WARN
            status.message = 'syringe empty'
        elif not self.params['running']:
            status.level = DiagnosticStatus.OK
            status.message = 'stopped'
        else:
            status.level = DiagnosticStatus.OK
            status.message = f'delivering {out.flow_rate_ml_per_h:g} ml/h of {agent}'
        status.values = [
            KeyValue(key='flow_rate_ml_per_h', value=f'{out.flow_rate_ml_per_h:.6g}'),
            KeyValue(key='set_flow_rate_ml_per_h',
                     value=f'{float(self.params["flow_rate_ml_per_h"]):.6g}'),
            KeyValue(key='agent', value=agent),
            KeyValue(key='lytic_concentration_iu_per_ml',
                     value=f'{out.lytic_concentration_iu_per_ml:.6g}'),
            KeyValue(key='remaining_ml', value=f'{out.remaining_ml:.6g}'),
            KeyValue(key='empty', value=str(out.empty).lower()),
            KeyValue(key='running', value=str(bool(self.params['running'])).lower()),
        ]
        array = DiagnosticArray(status=[status])
        array.header.stamp = now.to_msg()
        self._pub_diagnostics.publish(array)


def _set_float64(msg: Float64, v) -> None:
    msg.data = v[0]


def float64_template() -> CdrTemplate:
    """std_msgs/Float64 (no stamp)."""
    return CdrTemplate(Float64(), _set_float64, 1, stamped=False)


def main(args: list[str] | None = None) -> None:
    sys.exit(run_single(NODE_NAME, SyringePumpNode, args))


if __name__ == '__main__':
    main()
