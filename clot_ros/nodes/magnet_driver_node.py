"""``magnet_driver``: motor controller of the rig's two synchronised rotating magnets.

Ramps the actual rotation frequency toward ``frequency_hz`` at ``ramp_hz_per_s``, integrates
the joint angle φ exactly (:class:`clot_ros.rig.devices.MagnetDrive`) and publishes, on
simulated time (``use_sim_time`` defaults to true; robot_sim owns ``/clock``):

- ``/magnets/joint_states`` (sensor_msgs/JointState): 50 Hz (every tick), QoS STATE
  (reliable, volatile, depth 50);
- ``/magnets/field`` (geometry_msgs/Vector3Stamped): 10 Hz, STATE;
- ``/magnets/frequency_hz`` (std_msgs/Float64): 10 Hz and on a change of set point, STATE;
- ``/diagnostics`` (diagnostic_msgs/DiagnosticArray): 1 Hz, RELIABLE (depth 10), and at once
  when a command is refused;
- subscribed: ``/magnets/cmd_frequency_hz`` (std_msgs/Float64, RELIABLE; the rate
  controller's set point): sets the ``frequency_hz`` parameter with its range check, so
  ``ros2 param get /magnet_driver frequency_hz`` shows the set point in use; a refused command
  (out of range, not finite) leaves the set point as it was and is reported (WARN).

JointState: names ``magnet_1``, ``magnet_2`` (both the same φ, in [0, 2π)), velocity ω = 2πf
(rad/s), effort = each motor's load torque (N·m) against the robot's magnetic reaction
(:mod:`clot_ros.physics.reaction`, from the latest ``/robot/pose``, which robot_sim publishes
before the clock of the next tick; 0 before any pose), empty frame id, stamped at the tick.
The field is the magnet pair's field at the frame origin for that φ
(:func:`clot_ros.physics.magnets.field_at`).

Parameters: :class:`clot_ros.rig.parameters.MagnetDriverParameters` (``frequency_hz``,
``ramp_hz_per_s``, ``enabled``, read-only ``magnet_distance_m``); runtime changes apply at
the next tick.
"""

import math
import sys
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped, Vector3Stamped
import numpy as np
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from clot_ros.compile_kernels import compile_notice
from clot_ros.physics.magnets import MagnetPairConfig, field_at
from clot_ros.physics.model import magnet_pair, robot_properties
from clot_ros.physics.reaction import motor_load_torques_from_pose_nm
from clot_ros.rig.devices import MagnetDrive
from clot_ros.rig.lockstep import TICK_PERIOD_S
from clot_ros.rig.parameters import MagnetDriverParameters
from clot_ros.ros import qos, topics
from clot_ros.ros.cdr import joint_state_template, pose_from_cdr
from clot_ros.ros.messages import diagnostic_array, diagnostic_status
from clot_ros.ros.parameters import NodeParameters, param_specs, use_sim_time_by_default
from clot_ros.ros.rig_file import RunRig, run_rig
from clot_ros.ros.runner import run_single
from clot_ros.ros.topics import relative
from clot_ros.schema import ConfigError

NODE_NAME = 'magnet_driver'
# Periods from the rig table (the field turns at 35 Hz: any rate aliases it).
FREQUENCY_EVERY_TICKS = topics.every_ticks(topics.MAGNETS_FREQUENCY)
FIELD_EVERY_TICKS = topics.every_ticks(topics.MAGNETS_FIELD)
DIAGNOSTICS_EVERY_TICKS = topics.every_ticks(topics.DIAGNOSTICS)
ORIGIN = np.zeros((1, 3))


class MagnetDriverNode(Node):
    """The magnet motor controller; see the module docstring for topics and parameters."""

    def __init__(self, rig: RunRig | None = None, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        use_sim_time_by_default(self)
        # The run's rig file; a ConfigError ends the executable in one line (exit 2).
        self.rig = run_rig(self, rig)
        rig_model = self.rig.config
        self.params = NodeParameters(
            self, param_specs(MagnetDriverParameters, self.rig.defaults()) + self.rig.specs(),
            on_change=self._on_params_changed)
        self.settings = self.params.build(MagnetDriverParameters)
        try:
            self._pair: MagnetPairConfig = magnet_pair(rig_model, self.settings.magnet_distance_m)
        except ValueError as exc:
            raise ConfigError(f'rig configuration: {exc}') from exc
        self.drive = MagnetDrive()
        self._robot_moment_a_m2 = robot_properties(rig_model).moment_a_m2
        self._robot_pose: tuple[float, ...] | None = None  # the latest /robot/pose
        with compile_notice(self.get_logger().info):  # the load torque's kernel
            motor_load_torques_from_pose_nm(0.0, self._pair, (0.0,) * 6 + (1.0,), 1.0)
        self._last_ns: int | None = None
        self._ticks = 0
        self._frequency_changed = True

        self._pub_joints = self.create_publisher(JointState, relative(topics.MAGNETS_JOINT_STATES),
                                                 qos.of(topics.MAGNETS_JOINT_STATES))
        self._pub_field = self.create_publisher(Vector3Stamped, relative(topics.MAGNETS_FIELD),
                                                qos.of(topics.MAGNETS_FIELD))
        self._pub_frequency = self.create_publisher(Float64, relative(topics.MAGNETS_FREQUENCY),
                                                    qos.of(topics.MAGNETS_FREQUENCY))
        self._pub_diagnostics = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS,
                                                      qos.of(topics.DIAGNOSTICS))
        self._cdr_joints = joint_state_template()  # published serialised, 50 Hz
        self._field_msg = Vector3Stamped()
        self._field_msg.header.frame_id = topics.FRAME_ID
        self.create_subscription(PoseStamped, relative(topics.ROBOT_POSE), self._on_pose,
                                 qos.of(topics.ROBOT_POSE), raw=True)
        self.create_subscription(Float64, relative(topics.MAGNETS_CMD_FREQUENCY),
                                 self._on_command, qos.of(topics.MAGNETS_CMD_FREQUENCY))
        self._refusal: str | None = None  # the last refused command, until the next status
        self._timer = self.create_timer(TICK_PERIOD_S, self._on_tick)

    def _on_pose(self, data: bytes) -> None:
        self._robot_pose = pose_from_cdr(data)

    def load_torques_nm(self, angle_rad: float) -> tuple[float, float]:
        """Each motor's load torque (N·m) from the robot's reaction; 0 before any pose."""
        pose = self._robot_pose
        if pose is None:
            return 0.0, 0.0
        return motor_load_torques_from_pose_nm(angle_rad, self._pair, pose,
                                               self._robot_moment_a_m2)

    def _on_command(self, msg: Float64) -> None:
        result = self.set_parameters([Parameter('frequency_hz', Parameter.Type.DOUBLE,
                                                float(msg.data))])[0]
        if not result.successful:
            self._refusal = f'frequency command refused: {result.reason}'
            self.get_logger().warning(self._refusal)
            self._publish_diagnostics(self.get_clock().now().nanoseconds)

    def _on_params_changed(self, names: set[str]) -> None:
        self.settings = self.params.build(MagnetDriverParameters)
        self._frequency_changed = True
        self.get_logger().info(', '.join(f'{n} = {self.params[n]}' for n in sorted(names)))

    def _on_tick(self) -> None:
        now = self.get_clock().now()
        now_ns = now.nanoseconds
        if self._last_ns is not None and now_ns > self._last_ns:
            settings = self.settings
            self.drive.advance((now_ns - self._last_ns) * 1e-9, settings.frequency_hz,
                               settings.ramp_hz_per_s, settings.enabled)
        self._last_ns = now_ns
        angle = self.drive.angle_rad
        omega = self.drive.angular_velocity_rad_per_s
        effort_1, effort_2 = self.load_torques_nm(angle)
        self._pub_joints.publish(self._cdr_joints.pack(
            now_ns, (angle, angle, omega, omega, effort_1, effort_2)))
        if self._ticks % FIELD_EVERY_TICKS == 0:
            field = self._field_msg
            field.header.stamp = now.to_msg()
            bx, by, bz = (float(v) for v in _field_at_origin(angle, self._pair))
            field.vector.x, field.vector.y, field.vector.z = bx, by, bz
            self._pub_field.publish(field)
        if self._ticks % FREQUENCY_EVERY_TICKS == 0 or self._frequency_changed:
            self._pub_frequency.publish(Float64(data=self.drive.frequency_hz))
            self._frequency_changed = False
        if self._ticks % DIAGNOSTICS_EVERY_TICKS == 0:
            self._publish_diagnostics(now_ns)
        self._ticks += 1

    def _publish_diagnostics(self, now_ns: int) -> None:
        settings = self.settings
        target = settings.frequency_hz if settings.enabled else 0.0
        actual = self.drive.frequency_hz
        if not settings.enabled:
            message = 'disabled' if actual == 0.0 else 'disabled, ramping down'
        elif math.isclose(actual, target, abs_tol=1e-9):
            message = f'rotating at {actual:.2f} Hz'
        else:
            message = f'ramping {actual:.2f} -> {target:.2f} Hz'
        level = DiagnosticStatus.OK
        if self._refusal is not None:
            level, message = DiagnosticStatus.WARN, f'{self._refusal}; {message}'
            self._refusal = None
        status = diagnostic_status(f'{NODE_NAME}: motors', 'magnet_pair', level,
                                   message, {
                                       'frequency_hz': f'{actual:.6g}',
                                       'set_point_hz': f'{settings.frequency_hz:.6g}',
                                       'enabled': str(settings.enabled).lower(),
                                       'angle_rad': f'{self.drive.angle_rad:.6f}',
                                       'magnet_distance_m':
                                           f'{self._pair.magnet_distance_m:.6g}'})
        self._pub_diagnostics.publish(diagnostic_array(now_ns, [status]))


def _field_at_origin(angle_rad: float, pair: MagnetPairConfig) -> np.ndarray:
    return field_at(ORIGIN, angle_rad, pair)[0]


def main(args: list[str] | None = None) -> None:
    sys.exit(run_single(NODE_NAME, MagnetDriverNode, args))


if __name__ == '__main__':
    main()
