"""The robot's magnetic reaction on the two driving magnets: the motors' load torque.

The driving magnets pull on the robot's head (a point dipole ``m_r`` at ``p``: force
``F_i = G_iᵀ m_r`` and torque ``m_r × B_i(p)`` from magnet i, eq. 3); by Newton's third law and
the conservation of angular momentum the head pulls back on magnet i, about the magnet's centre
``c_i``, with

    τ_i = −m_r × B_i(p) − (p − c_i) × F_i

for any field model of the magnet (cylinder or dipole: the head, 1 mm across at 67 mm, is a
point dipole to (a/r)² ≈ 2e-4). The motor of magnet i, spinning it about an axis parallel to x
at the commanded rate, supplies the opposite of the axial component: its load torque
``−τ_i · x`` (N·m), ``/magnets/joint_states``' ``effort``. Not included (docs/model.md): the two
driving magnets' torque on each other (a function of φ alone, the same for every run), bearing
friction and the magnets' inertia.
"""

from collections.abc import Sequence
import math

from numba import njit
import numpy as np
import numpy.typing as npt

from clot_ros.physics.magnets import (
    GRADIENT_STEP_FRACTION,
    MagnetPairConfig,
    single_magnet_field,
)

FloatArray = npt.NDArray[np.float64]


def magnet_centres_m(pair: MagnetPairConfig) -> tuple[FloatArray, FloatArray]:
    """Centres of magnet_1 (+d on y) and magnet_2 (−d on y), frame ``catheter``."""
    d = pair.magnet_distance_m
    return np.array([0.0, d, 0.0]), np.array([0.0, -d, 0.0])


@njit(cache=True)
def _reaction_about_centre(cx: float, cy: float, cz: float, phi_rad: float, px: float,
                           py: float, pz: float, mx: float, my: float, mz: float,
                           radius_m: float, length_m: float, remanence_t: float,
                           use_dipole: bool) -> tuple[float, float, float]:
    """τ_i (N·m) on the magnet centred at c (axis (0, cos φ, sin φ)) from the dipole m at p."""
    uy = math.cos(phi_rad)
    uz = math.sin(phi_rad)
    rx, ry, rz = px - cx, py - cy, pz - cz
    bx, by, bz = single_magnet_field(rx, ry, rz, 0.0, uy, uz, radius_m, length_m,
                                     remanence_t, use_dipole)
    # F = (m·∇)B = Gᵀ m, G[i, j] = ∂B_i/∂x_j by central differences.
    h = GRADIENT_STEP_FRACTION * radius_m
    force = [0.0, 0.0, 0.0]
    for j in range(3):
        dx = h if j == 0 else 0.0
        dy = h if j == 1 else 0.0
        dz = h if j == 2 else 0.0
        plus = single_magnet_field(rx + dx, ry + dy, rz + dz, 0.0, uy, uz, radius_m,
                                   length_m, remanence_t, use_dipole)
        minus = single_magnet_field(rx - dx, ry - dy, rz - dz, 0.0, uy, uz, radius_m,
                                    length_m, remanence_t, use_dipole)
        force[j] = (mx * (plus[0] - minus[0]) + my * (plus[1] - minus[1])
                    + mz * (plus[2] - minus[2])) / (2.0 * h)
    fx, fy, fz = force[0], force[1], force[2]
    # −m × B − r × F
    return (-(my * bz - mz * by) - (ry * fz - rz * fy),
            -(mz * bx - mx * bz) - (rz * fx - rx * fz),
            -(mx * by - my * bx) - (rx * fy - ry * fx))


def reaction_torques_nm(phi_rad: float, pair: MagnetPairConfig, robot_position_m: FloatArray,
                        robot_moment_a_m2: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Torque (N·m, about each magnet's centre) the robot's dipole exerts on magnet 1 and 2."""
    px, py, pz = (float(v) for v in robot_position_m)
    mx, my, mz = (float(v) for v in robot_moment_a_m2)
    torques = []
    for centre in magnet_centres_m(pair):
        torques.append(np.array(_reaction_about_centre(
            float(centre[0]), float(centre[1]), float(centre[2]), float(phi_rad), px, py, pz,
            mx, my, mz, pair.magnet_radius_m, pair.magnet_length_m, pair.remanence_t,
            pair.use_dipole)))
    return torques[0], torques[1]


def motor_load_torques_nm(phi_rad: float, pair: MagnetPairConfig,
                          robot_position_m: FloatArray,
                          robot_moment_a_m2: FloatArray) -> tuple[float, float]:
    """Return the torque each motor supplies about its spin axis (x) against the reaction."""
    tau_1, tau_2 = reaction_torques_nm(phi_rad, pair, robot_position_m, robot_moment_a_m2)
    return -float(tau_1[0]), -float(tau_2[0])


def motor_load_torques_from_pose_nm(phi_rad: float, pair: MagnetPairConfig,
                                    pose: Sequence[float],
                                    moment_a_m2: float) -> tuple[float, float]:
    """:func:`motor_load_torques_nm` for a pose (x, y, z, qx, qy, qz, qw), in plain floats.

    The magnet driver's 50 Hz path: the same numbers in one compiled call (4x cheaper).
    """
    px, py, pz, x, y, z, w = (float(v) for v in pose)
    return _motor_loads(float(phi_rad), px, py, pz, x, y, z, w, float(moment_a_m2),
                        pair.magnet_distance_m, pair.magnet_radius_m, pair.magnet_length_m,
                        pair.remanence_t, pair.use_dipole)


@njit(cache=True)
def _motor_loads(phi_rad: float, px: float, py: float, pz: float, x: float, y: float, z: float,
                 w: float, moment_a_m2: float, distance_m: float, radius_m: float,
                 length_m: float, remanence_t: float, use_dipole: bool) -> tuple[float, float]:
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    if norm == 0.0:
        norm = 1.0
    x, y, z, w = x / norm, y / norm, z / norm, w / norm
    mx = moment_a_m2 * 2.0 * (x * y - w * z)
    my = moment_a_m2 * (1.0 - 2.0 * (x * x + z * z))
    mz = moment_a_m2 * 2.0 * (y * z + w * x)
    tau_1 = _reaction_about_centre(0.0, distance_m, 0.0, phi_rad, px, py, pz, mx, my, mz,
                                   radius_m, length_m, remanence_t, use_dipole)
    tau_2 = _reaction_about_centre(0.0, -distance_m, 0.0, phi_rad, px, py, pz, mx, my, mz,
                                   radius_m, length_m, remanence_t, use_dipole)
    return -tau_1[0], -tau_2[0]


def robot_moment_a_m2(orientation_xyzw: FloatArray, moment_a_m2: float) -> FloatArray:
    """Return the head's moment in frame ``catheter`` (body y, as kernels.magnetic_wrench)."""
    x, y, z, w = (float(v) for v in orientation_xyzw)
    norm = (x * x + y * y + z * z + w * w) ** 0.5 or 1.0
    x, y, z, w = x / norm, y / norm, z / norm, w / norm
    # Second column of the rotation matrix of the unit quaternion.
    body_y = np.array([2.0 * (x * y - w * z), 1.0 - 2.0 * (x * x + z * z),
                       2.0 * (y * z + w * x)])
    return moment_a_m2 * body_y
