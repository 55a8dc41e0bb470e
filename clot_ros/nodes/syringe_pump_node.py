"""``syringe_pump``: the rig's dual syringe pump (the paper's Genie Plus).

Delivers ``flow_rate_ml_per_h`` of ``agent`` from a syringe of ``syringe_volume_ml``
(:class:`clot_ros.rig.devices.SyringePump`), on simulated time (``use_sim_time`` defaults
to true; robot_sim owns ``/clock``).

- ``/pump/flow_rate_ml_per_h`` (std_msgs/Float64): 50 Hz (every tick), QoS STATE (reliable,
  volatile, depth 50);
- ``/pump/lytic_concentration_iu_per_ml`` (std_msgs/Float64): 50 Hz, STATE;
- ``/diagnostics`` (diagnostic_msgs/DiagnosticArray): 1 Hz and at once when the syringe runs
  empty, RELIABLE;
- subscribed: ``/pump/cmd_flow_rate_ml_per_h`` (std_msgs/Float64), RELIABLE (depth 10).

The delivered flow is 0 while stopped (``running`` false) or empty; the concentration is that
of the syringe's contents (``dose_iu`` / ``syringe_volume_ml`` for streptokinase: 150,000 IU/ml
for the paper's full dose, 0 for saline), 0 once empty. A command on
``/pump/cmd_flow_rate_ml_per_h`` sets the ``flow_rate_ml_per_h`` parameter (same range check;
an invalid command is refused with a warning), so ``ros2 param get`` always shows the set flow.

Parameters: :class:`clot_ros.rig.parameters.SyringePumpParameters` (``flow_rate_ml_per_h``,
``agent``, ``running``, ``syringe_volume_ml``: setting it puts in a full syringe of that volume,
``dose_iu``: the streptokinase in a full syringe), all runtime.
"""

import sys
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Float64

from clot_ros.rig.devices import PumpOutput, SyringePump
from clot_ros.rig.lockstep import TICK_PERIOD_S
from clot_ros.rig.parameters import SyringePumpParameters
from clot_ros.ros import qos, topics
from clot_ros.ros.cdr import float64_template
from clot_ros.ros.messages import diagnostic_array, diagnostic_status
from clot_ros.ros.parameters import NodeParameters, param_specs, use_sim_time_by_default
from clot_ros.ros.runner import run_single
from clot_ros.ros.topics import relative

NODE_NAME = 'syringe_pump'
DIAGNOSTICS_EVERY_TICKS = topics.every_ticks(topics.DIAGNOSTICS)
HARDWARE_ID = 'genie_plus_gt-4201d-12'


class SyringePumpNode(Node):
    """The syringe pump; see the module docstring for topics and parameters."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        use_sim_time_by_default(self)
        self.params = NodeParameters(self, param_specs(SyringePumpParameters),
                                     on_change=self._on_params_changed)
        self.settings = self.params.build(SyringePumpParameters)
        self.pump = SyringePump(self.settings.syringe_volume_ml, self.settings.dose_iu)
        self._last_ns: int | None = None
        self._ticks = 0
        self._was_empty = False
        self.output = PumpOutput(0.0, 0.0, self.pump.remaining_ml, False)

        self._pub_flow = self.create_publisher(Float64, relative(topics.PUMP_FLOW_RATE),
                                               qos.of(topics.PUMP_FLOW_RATE))
        concentration = topics.PUMP_LYTIC_CONCENTRATION
        self._pub_concentration = self.create_publisher(Float64, relative(concentration),
                                                        qos.of(concentration))
        self._pub_diagnostics = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS,
                                                      qos.of(topics.DIAGNOSTICS))
        self.create_subscription(Float64, relative(topics.PUMP_CMD_FLOW_RATE), self._on_command,
                                 qos.of(topics.PUMP_CMD_FLOW_RATE))
        self._cdr_float = float64_template()  # the two 50 Hz values, published serialised
        self._timer = self.create_timer(TICK_PERIOD_S, self._on_tick)

    def _on_params_changed(self, names: set[str]) -> None:
        self.settings = self.params.build(SyringePumpParameters)
        if 'syringe_volume_ml' in names:
            self.pump.refill(self.settings.syringe_volume_ml)
        if 'dose_iu' in names:
            self.pump.dose_iu = self.settings.dose_iu
        self.get_logger().info(', '.join(f'{n} = {self.params[n]}' for n in sorted(names)))

    def _on_command(self, msg: Float64) -> None:
        result = self.set_parameters([Parameter('flow_rate_ml_per_h', Parameter.Type.DOUBLE,
                                                float(msg.data))])[0]
        if not result.successful:
            self.get_logger().warning(f'flow command refused: {result.reason}')

    def _on_tick(self) -> None:
        now_ns = self.get_clock().now().nanoseconds
        dt_s = 0.0
        if self._last_ns is not None and now_ns > self._last_ns:
            dt_s = (now_ns - self._last_ns) * 1e-9
        self._last_ns = now_ns
        settings = self.settings
        self.output = self.pump.advance(dt_s, settings.flow_rate_ml_per_h, settings.running,
                                        settings.agent)
        pack = self._cdr_float.pack
        self._pub_flow.publish(pack(0, (self.output.flow_rate_ml_per_h,)))
        self._pub_concentration.publish(pack(0, (self.output.lytic_concentration_iu_per_ml,)))
        ran_empty = self.output.empty and not self._was_empty
        if ran_empty:
            self.get_logger().warning('syringe empty: delivered flow is 0 ml/h')
        self._was_empty = self.output.empty
        if ran_empty or self._ticks % DIAGNOSTICS_EVERY_TICKS == 0:
            self._publish_diagnostics(now_ns)
        self._ticks += 1

    def _publish_diagnostics(self, now_ns: int) -> None:
        out, settings = self.output, self.settings
        level = DiagnosticStatus.OK
        if out.empty:
            level, message = DiagnosticStatus.WARN, 'syringe empty'
        elif not settings.running:
            message = 'stopped'
        else:
            message = f'delivering {out.flow_rate_ml_per_h:g} ml/h of {settings.agent}'
        status = diagnostic_status(f'{NODE_NAME}: syringe', HARDWARE_ID, level, message, {
            'flow_rate_ml_per_h': f'{out.flow_rate_ml_per_h:.6g}',
            'set_flow_rate_ml_per_h': f'{settings.flow_rate_ml_per_h:.6g}',
            'agent': settings.agent,
            'lytic_concentration_iu_per_ml': f'{out.lytic_concentration_iu_per_ml:.6g}',
            'remaining_ml': f'{out.remaining_ml:.6g}',
            'empty': str(out.empty).lower(),
            'running': str(settings.running).lower()})
        self._pub_diagnostics.publish(diagnostic_array(now_ns, [status]))


def main(args: list[str] | None = None) -> None:
    sys.exit(run_single(NODE_NAME, SyringePumpNode, args))


if __name__ == '__main__':
    main()
