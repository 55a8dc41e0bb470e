"""``magnet_driver``: motor controller of the rig's two synchronised rotating magnets.

Ramps the actual rotation frequency toward ``frequency_hz`` at ``ramp_hz_per_s``, integrates
the joint angle φ exactly (:class:`clot_ros.nodes.devices.MagnetDrive`) and publishes, on
simulated time (``use_sim_time`` defaults to true; robot_sim owns ``/clock``):

- ``/magnets/joint_states`` (sensor_msgs/JointState): 50 Hz (every tick), QoS STATE
  (reliable, volatile, depth 50);
- ``/magnets/field`` (geometry_msgs/Vector3Stamped): 10 Hz, STATE;
- ``/magnets/frequency_hz`` (std_msgs/Float64): 10 Hz and on a change of set point, STATE;
- ``/diagnostics`` (diagnostic_msgs/DiagnosticArray): 1 Hz, DIAGNOSTICS (reliable, depth 10).

JointState: names ``magnet_1``, ``magnet_2`` (both the same φ, in [0, 2π)), velocity ω = 2πf
(rad/s), frame ``catheter``, stamped at the tick. The field is the magnet pair's field at the
frame origin for that φ (:func:`clot_ros.physics.magnets.field_at`).

Parameters (ParameterDescriptor with range; runtime ones apply at the next tick):
``frequency_hz`` (35.0, [−100, 100], sign = direction), ``ramp_hz_per_s`` (20.0, [0, 1000],
0 = step change), ``enabled`` (true; false ramps down to 0 Hz), ``magnet_distance_m``
(read-only, default from config/rig.yaml, (0.0095, 1] m).
"""

import math
import sys

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Vector3Stamped
import numpy as np
from rclpy.node import Node
from rclpy.time import Time
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from clot_ros import qos, topics
from clot_ros.log.cdr import CdrTemplate
from clot_ros.nodes.devices import MagnetDrive
from clot_ros.nodes.lifecycle import StartupError, run_single
from clot_ros.nodes.lockstep import TICK_HZ, TICK_PERIOD_S
from clot_ros.nodes.parameters import NodeParameters, ParamSpec, use_sim_time_by_default
from clot_ros.physics.config import ConfigError, load_rig_config
from clot_ros.physics.magnets import field_at
from clot_ros.physics.model import magnet_pair

NODE_NAME = 'magnet_driver'
JOINT_NAMES = ['magnet_1', 'magnet_2']
FREQUENCY_EVERY_TICKS = TICK_HZ // 10  # 10 Hz
FIELD_EVERY_TICKS = TICK_HZ // 10  # 10 Hz: the field turns at 35 Hz, any rate aliases it
DIAGNOSTICS_EVERY_TICKS = TICK_HZ  # 1 Hz
ORIGIN = np.zeros((1, 3))
MAGNET_DISTANCE_RANGE_M = (0.0095, 1.0)


def load_magnet_pair(distance_m: float | None = None):
    """Return the rig's MagnetPairConfig (config/rig.yaml), optionally at ``distance_m``."""
    try:
        config = load_rig_config()
        return magnet_pair(config, distance_m)
    except (ConfigError, ValueError) as exc:
        raise StartupError(f'rig configuration: {exc}') from exc


def default_magnet_distance_m() -> float:
    return float(load_magnet_pair().magnet_distance_m)


def magnet_distance_spec(default_m: float) -> ParamSpec:
    return ParamSpec(
        'magnet_distance_m', default_m,
        'Distance from each magnet centre to the catheter axis (m); the default gives a mean '
        '|B| of 5.5 mT at the origin over one turn (config/rig.yaml).',
        range=MAGNET_DISTANCE_RANGE_M, exclusive_min=True, read_only=True)


class MagnetDriverNode(Node):
    """The magnet motor controller; see the module docstring for topics and parameters."""

    def __init__(self, **kwargs) -> None:
        super().__init__(NODE_NAME, **kwargs)
        use_sim_time_by_default(self)
        self.params = NodeParameters(self, [
            ParamSpec('frequency_hz', 35.0,
                      "Set point of the magnets' rotation frequency (Hz); the sign is the "
                      'rotation direction.', range=(-100.0, 100.0)),
            ParamSpec('ramp_hz_per_s', 20.0,
                      'Ramp rate of the actual frequency toward the set point (Hz/s); '
                      '0 = step change.', range=(0.0, 1000.0)),
            ParamSpec('enabled', True,
                      'Motors on; false ramps the magnets down to rest.'),
            magnet_distance_spec(default_magnet_distance_m()),
        ], on_change=self._on_params_changed)
        self._pair = load_magnet_pair(float(self.params['magnet_distance_m']))
        self.drive = MagnetDrive()
        self._last_ns: int | None = None
        self._ticks = 0
        self._frequency_changed = True

        self._pub_joints = self.create_publisher(JointState, topics.MAGNETS_JOINT_STATES,
                                                 qos.STATE_QOS)
        self._pub_field = self.create_publisher(Vector3Stamped, topics.MAGNETS_FIELD,
                                                qos.STATE_QOS)
        self._pub_frequency = self.create_publisher(Float64, topics.MAGNETS_FREQUENCY,
                                                    qos.STATE_QOS)
        self._pub_diagnostics = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS,
                                                      qos.DIAGNOSTICS_QOS)
        self._cdr_joints = joint_state_template()  # published serialised, 50 Hz
        self._field_msg = Vector3Stamped()
        self._field_msg.header.frame_id = topics.FRAME_ID
        self._timer = self.create_timer(TICK_PERIOD_S, self._on_tick)

    def _on_params_changed(self, names: set[str]) -> None:
        self._frequency_changed = True
        self.get_logger().info(', '.join(f'{n} = {self.params[n]}' for n in sorted(names)))

    def _on_tick(self) -> None:
        now = self.get_clock().now()
        now_ns = now.nanoseconds
        if self._last_ns is not None and now_ns > self._last_ns:
            self.drive.advance((now_ns - self._last_ns) * 1e-9,
                               float(self.params['frequency_hz']),
                               float(self.params['ramp_hz_per_s']),
                               bool(self.params['enabled']))
        self._last_ns = now_ns
        angle = self.drive.angle_rad
        omega = self.drive.angular_velocity_rad_per_s
        self._pub_joints.publish(self._cdr_joints.pack(now_ns, (angle, angle, omega, omega)))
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
            self._publish_diagnostics(now)
        self._ticks += 1

    def _publish_diagnostics(self, now: Time) -> None:
        target = float(self.params['frequency_hz']) if self.params['enabled'] else 0.0
        actual = self.drive.frequency_hz
        status = DiagnosticStatus(name=f'{NODE_NAME}: motors', hardware_id='magnet_pair')
        status.level = DiagnosticStatus.OK
        if not self.params['enabled']:
            status.message = 'disabled' if actual == 0.0 else 'disabled, ramping down'
        elif math.isclose(actual, target, abs_tol=1e-9):
            status.message = f'rotating at {actual:.2f} Hz'
        else:
            status.message = f'ramping {actual:.2f} -> {target:.2f} Hz'
        status.values = [
            KeyValue(key='frequency_hz', value=f'{actual:.6g}'),
            KeyValue(key='set_point_hz', value=f'{float(self.params["frequency_hz"]):.6g}'),
            KeyValue(key='enabled', value=str(bool(self.params['enabled'])).lower()),
            KeyValue(key='angle_rad', value=f'{self.drive.angle_rad:.6f}'),
            KeyValue(key='magnet_distance_m', value=f'{self._pair.magnet_distance_m:.6g}'),
        ]
        array = DiagnosticArray(status=[status])
        array.header.stamp = now.to_msg()
        self._pub_diagnostics.publish(array)


def _set_joints(msg: JointState, v) -> None:
    msg.position = [v[0], v[1]]
    msg.velocity = [v[2], v[3]]


def joint_state_template() -> CdrTemplate:
    """``/magnets/joint_states``: φ of both magnets, then ω of both; frame ``catheter``."""
    msg = JointState(name=list(JOINT_NAMES))
    msg.header.frame_id = topics.FRAME_ID
    return CdrTemplate(msg, _set_joints, 4)


def _field_at_origin(angle_rad: float, pair) -> np.ndarray:
    return field_at(ORIGIN, angle_rad, pair)[0]


def main(args: list[str] | None = None) -> None:
    sys.exit(run_single(NODE_NAME, MagnetDriverNode, args))


if __name__ == '__main__':
    main()
