"""``rate_controller``: closed-loop rubbing frequency from the camera alone.

Runs :class:`clot_ros.control.RateController` (seek: find and hold the frequency of fastest
removal; track: hold ``target_rate_mm3_per_min``; module docstring there) on simulated time
(``use_sim_time`` defaults to true). It sees only what a lab sees:

- subscribed: ``/camera/volume_mm3`` (std_msgs/Float64, STATE), ``/magnets/frequency_hz``
  (the driver's actual frequency, STATE), ``/camera/removal_rate_mm3_per_min`` (reported,
  not used for decisions: its 600-s window is far longer than a measured point) and
  ``/robot/stepped_out`` (std_msgs/Bool, robot_sim's step-out signal, 1 Hz);
- published: ``/magnets/cmd_frequency_hz`` (std_msgs/Float64, RELIABLE) on every change of set
  point (magnet_driver applies it as its ``frequency_hz`` parameter, with that parameter's
  range check), ``/controller/state`` and ``/diagnostics`` (diagnostic_msgs/DiagnosticArray,
  one status ``rate_controller: state`` with the key-values of
  :meth:`clot_ros.control.ControllerState.key_values`) every ``update_period_s``.

A camera volume is timed by the node's clock when it arrives (Float64 carries no stamp).
With ``control_mode`` off (the default) the node has no subscription and no timer: it costs
the rig nothing. Parameters: :class:`clot_ros.rig.parameters.RateControllerParameters`, all
live; a change of mode, bounds, target or stop ratio starts the controller over from the
driver's current frequency.
"""

from collections.abc import Callable
import sys
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node
from rclpy.subscription import Subscription
from rclpy.timer import Timer
from std_msgs.msg import Bool, Float64

from clot_ros.control.controller import (
    ERROR,
    OK,
    WARN,
    ControllerState,
    RateController,
    check_config,
)
from clot_ros.rig.parameters import CONTROL_OFF, RateControllerParameters
from clot_ros.ros import qos, topics
from clot_ros.ros.messages import diagnostic_array, diagnostic_status
from clot_ros.ros.parameters import NodeParameters, param_specs, use_sim_time_by_default
from clot_ros.ros.runner import run_single
from clot_ros.schema import from_values

NODE_NAME = 'rate_controller'
STATE_NAME = f'{NODE_NAME}: state'
LEVELS = {OK: DiagnosticStatus.OK, WARN: DiagnosticStatus.WARN, ERROR: DiagnosticStatus.ERROR}


class RateControllerNode(Node):
    """The rate controller node; see the module docstring."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        use_sim_time_by_default(self)
        self.params = NodeParameters(self, param_specs(RateControllerParameters),
                                     on_change=self._on_params_changed,
                                     check=_check_values)
        self.controller = RateController(self.params.build(RateControllerParameters))
        self.camera_rate_mm3_per_min: float | None = None
        self.callback_cpu_s = 0.0  # CPU time of this node's callbacks (bench_sim_node)
        command, state = topics.MAGNETS_CMD_FREQUENCY, topics.CONTROLLER_STATE
        self._pub_command = self.create_publisher(Float64, topics.relative(command),
                                                  qos.of(command))
        self._pub_state = self.create_publisher(DiagnosticArray, topics.relative(state),
                                                qos.of(state))
        self._pub_diagnostics = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS,
                                                      qos.of(topics.DIAGNOSTICS))
        self._subscriptions: list[Subscription] = []
        self._timer: Timer | None = None
        self._wire()

    # --- wiring: nothing while off --------------------------------------------------
    def _wire(self) -> None:
        active = self.controller.config.control_mode != CONTROL_OFF
        period = self.controller.config.update_period_s
        if self._timer is not None and (not active or self._timer.timer_period_ns
                                        != round(period * 1e9)):
            self.destroy_timer(self._timer)
            self._timer = None
        if not active:
            for sub in self._subscriptions:
                self.destroy_subscription(sub)
            self._subscriptions = []
            return
        if not self._subscriptions:
            inputs = ((Float64, topics.CAMERA_VOLUME, self._on_volume),
                      (Float64, topics.CAMERA_REMOVAL_RATE, self._on_camera_rate),
                      (Float64, topics.MAGNETS_FREQUENCY, self._on_frequency),
                      (Bool, topics.ROBOT_STEPPED_OUT, self._on_stepped_out))
            self._subscriptions = [
                self.create_subscription(msg_type, topics.relative(name), self._timed(callback),
                                         qos.of(name))
                for msg_type, name, callback in inputs]
        if self._timer is None:
            self._timer = self.create_timer(period, self._timed(self._on_update))

    def _timed(self, callback: Callable[..., None]) -> Callable[..., None]:
        """Wrap ``callback`` so that its CPU time adds to :attr:`callback_cpu_s`."""
        def timed(*args: Any) -> None:
            start = time.thread_time()
            try:
                callback(*args)
            finally:
                self.callback_cpu_s += time.thread_time() - start
        return timed

    def _on_params_changed(self, names: set[str]) -> None:
        config = self.params.build(RateControllerParameters)
        self.controller.configure(config, self._now_s())
        self._wire()
        self.get_logger().info(', '.join(f'{n} = {self.params[n]}' for n in sorted(names)))
        if config.control_mode == CONTROL_OFF:
            self._publish_state(self.controller.state())

    # --- inputs ----------------------------------------------------------------------
    def _now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_volume(self, msg: Float64) -> None:
        self.controller.add_volume(self._now_s(), float(msg.data))

    def _on_camera_rate(self, msg: Float64) -> None:
        self.camera_rate_mm3_per_min = float(msg.data)

    def _on_frequency(self, msg: Float64) -> None:
        self.controller.add_frequency(float(msg.data))

    def _on_stepped_out(self, msg: Bool) -> None:
        self.controller.add_step_out(self._now_s(), bool(msg.data))

    # --- the update ------------------------------------------------------------------
    def _on_update(self) -> None:
        command = self.controller.update(self._now_s())
        if command is not None:
            self._pub_command.publish(Float64(data=float(command)))
        self._publish_state(self.controller.state())

    def _publish_state(self, state: ControllerState) -> None:
        values = state.key_values()
        rate = self.camera_rate_mm3_per_min
        values['camera_rate_mm3_per_min'] = 'nan' if rate is None else f'{rate:.6g}'
        status = diagnostic_status(STATE_NAME, NODE_NAME, LEVELS[state.level], state.message,
                                   values)
        array = diagnostic_array(self.get_clock().now().nanoseconds, [status])
        self._pub_state.publish(array)
        self._pub_diagnostics.publish(array)
        if state.level != OK:
            self.get_logger().warning(state.message, throttle_duration_sec=10.0)


def _check_values(values: dict[str, Any]) -> str | None:
    return check_config(from_values(RateControllerParameters, values))


def main(args: list[str] | None = None) -> None:
    sys.exit(run_single(NODE_NAME, RateControllerNode, args))


if __name__ == '__main__':
    main()
