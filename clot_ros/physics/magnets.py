"""Field of the rig's two rotating cylindrical magnets (paper eqs. 1–3).

Two identical NdFeB cylinders (diameter D, length L, remanence Br) are magnetised along their
own axis. Their centres sit at (0, ±d, 0) in frame ``catheter``; each spins about an axis
parallel to x through its centre, so both magnetisations point along
``u(φ) = (0, cos φ, sin φ)`` (../shared/INTERFACE.md, "The rig").

Two field models are offered:

- ``cylinder``: the exact field of a uniformly magnetised cylinder, Derby & Olbert,
  Am. J. Phys. 78, 229 (2010), with Bulirsch's complete elliptic integral ``cel``. This is the
  closed form of the paper's scalar-potential integral (eqs. 1–2) for a cylinder.
- ``dipole``: the point dipole of moment ``m = Br V / μ0``, with its analytic gradient.

The gradient of the exact model is a central difference of the exact field (step
``GRADIENT_STEP_FRACTION`` of the magnet radius); it is divergence- and curl-free to
round-off. Kernels are numba ``@njit`` functions so that the dynamics kernel can call them
inside its time loop; thin numpy wrappers (:func:`field_at`, :func:`field_and_gradient`)
serve everything else.
"""

from dataclasses import dataclass
import math

from numba import njit
import numpy as np
import numpy.typing as npt
from scipy import constants

FloatArray = npt.NDArray[np.float64]

MU_0 = constants.mu_0
MODEL_CYLINDER = 'cylinder'
MODEL_DIPOLE = 'dipole'
FIELD_MODELS = (MODEL_CYLINDER, MODEL_DIPOLE)
# Relative tolerance of Bulirsch's cel iteration; it converges quadratically, so this
# leaves the result at machine precision.
CEL_TOLERANCE = 1e-10
# Central-difference step of the exact model's gradient, as a fraction of the magnet radius.
# Truncation error ~ (h / distance)^2 ≈ 1e-12 at the rig's distances; round-off ≈ 1e-12 T/m.
GRADIENT_STEP_FRACTION = 1e-4
# Turn sampling for the mean |B| over one revolution (the field is a smooth periodic
# function of φ, so the trapezoidal rule converges spectrally).
MEAN_FIELD_SAMPLES = 256


@dataclass(frozen=True)
class MagnetPairConfig:
    """Geometry and material of the two actuation magnets (SI units)."""

    magnet_diameter_m: float
    magnet_length_m: float
    remanence_t: float
    magnet_distance_m: float  # centre of each magnet to the catheter axis (d)
    model: str = MODEL_CYLINDER

    def __post_init__(self) -> None:
        for name in ('magnet_diameter_m', 'magnet_length_m', 'remanence_t', 'magnet_distance_m'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise ValueError(f'{name} must be a positive finite number, got {value!r}')
        if self.magnet_distance_m <= 0.5 * self.magnet_diameter_m:
            raise ValueError(
                f'magnet_distance_m ({self.magnet_distance_m}) must exceed the magnet radius '
                f'({0.5 * self.magnet_diameter_m}): the catheter would be inside the magnet')
        if self.model not in FIELD_MODELS:
            raise ValueError(f'model must be one of {FIELD_MODELS}, got {self.model!r}')

    @property
    def magnet_radius_m(self) -> float:
        return 0.5 * self.magnet_diameter_m

    @property
    def dipole_moment_a_m2(self) -> float:
        """Moment of one magnet, Br V / μ0 (A·m²)."""
        volume_m3 = math.pi * self.magnet_radius_m ** 2 * self.magnet_length_m
        return self.remanence_t * volume_m3 / MU_0

    @property
    def use_dipole(self) -> bool:
        return self.model == MODEL_DIPOLE


def remanence_from_pole_face_field(pole_face_field_t: float, diameter_m: float,
                                   length_m: float) -> float:
    """Remanence Br that gives ``pole_face_field_t`` at the centre of a pole face.

    On the axis of an axially magnetised cylinder, at its face,
    ``B = (Br / 2) L / sqrt(R² + L²)``.
    """
    radius_m = 0.5 * diameter_m
    return 2.0 * pole_face_field_t * math.hypot(radius_m, length_m) / length_m


@njit(cache=True)
def cel(kc: float, p: float, c: float, s: float) -> float:
    """Bulirsch's complete elliptic integral (Derby & Olbert 2010, appendix).

    ``cel(kc, p, c, s) = ∫₀^{π/2} (c cos²φ + s sin²φ) /
    ((cos²φ + p sin²φ) sqrt(cos²φ + kc² sin²φ)) dφ``; K(k) = cel(k', 1, 1, 1) and
    E(k) = cel(k', 1, 1, k'²) with k' = sqrt(1 − k²).
    """
    if kc == 0.0:
        return math.nan
    k = abs(kc)
    pp = p
    cc = c
    ss = s
    em = 1.0
    if p > 0.0:
        pp = math.sqrt(p)
        ss = s / pp
    else:
        f = kc * kc
        q = 1.0 - f
        g = 1.0 - pp
        f = f - pp
        q = q * (ss - c * pp)
        pp = math.sqrt(f / g)
        cc = (c - ss) / g
        ss = -q / (g * g * pp) + cc * pp
    f = cc
    cc = cc + ss / pp
    g = k / pp
    ss = 2.0 * (ss + f * g)
    pp = g + pp
    g = em
    em = k + em
    kk = k
    while abs(g - k) > g * CEL_TOLERANCE:
        k = 2.0 * math.sqrt(kk)
        kk = k * em
        f = cc
        cc = cc + ss / pp
        g = kk / pp
        ss = 2.0 * (ss + f * g)
        pp = g + pp
        g = em
        em = k + em
    return 0.5 * math.pi * (ss + cc * em) / (em * (em + pp))


@njit(cache=True)
def cylinder_field_local(rho: float, z: float, radius_m: float, half_length_m: float,
                         remanence_t: float) -> tuple[float, float]:
    """Return (B_ρ, B_z) of an axially magnetised cylinder centred at the origin.

    Cylindrical coordinates about the magnet's own axis; Derby & Olbert (2010) eqs. for a
    finite solenoid with B0 = Br / π. Valid inside and outside the magnet, except on its
    edge circles (where the field is singular).
    """
    b0 = remanence_t / math.pi
    a = radius_m
    z_plus = z + half_length_m
    z_minus = z - half_length_m
    sum_sq = (rho + a) ** 2
    dif_sq = (a - rho) ** 2
    root_plus = math.sqrt(z_plus * z_plus + sum_sq)
    root_minus = math.sqrt(z_minus * z_minus + sum_sq)
    alpha_plus = a / root_plus
    alpha_minus = a / root_minus
    beta_plus = z_plus / root_plus
    beta_minus = z_minus / root_minus
    gamma = (a - rho) / (a + rho)
    k_plus = math.sqrt((z_plus * z_plus + dif_sq) / (z_plus * z_plus + sum_sq))
    k_minus = math.sqrt((z_minus * z_minus + dif_sq) / (z_minus * z_minus + sum_sq))
    b_rho = b0 * (alpha_plus * cel(k_plus, 1.0, 1.0, -1.0)
                  - alpha_minus * cel(k_minus, 1.0, 1.0, -1.0))
    b_z = (b0 * a / (a + rho)) * (beta_plus * cel(k_plus, gamma * gamma, 1.0, gamma)
                                  - beta_minus * cel(k_minus, gamma * gamma, 1.0, gamma))
    return b_rho, b_z


@njit(cache=True)
def _single_magnet_field(rx: float, ry: float, rz: float, ux: float, uy: float, uz: float,
                         radius_m: float, length_m: float, remanence_t: float,
                         use_dipole: bool) -> tuple[float, float, float]:
    """Field at offset r (from the magnet centre) of a magnet with unit axis u."""
    if use_dipole:
        moment = remanence_t * math.pi * radius_m * radius_m * length_m / MU_0
        r2 = rx * rx + ry * ry + rz * rz
        r = math.sqrt(r2)
        scale = 1e-7 * moment / (r2 * r)  # μ0 / 4π = 1e-7 (exact to 1e-10)
        m_dot_rhat = (ux * rx + uy * ry + uz * rz) / r
        return (scale * (3.0 * m_dot_rhat * rx / r - ux),
                scale * (3.0 * m_dot_rhat * ry / r - uy),
                scale * (3.0 * m_dot_rhat * rz / r - uz))
    z = rx * ux + ry * uy + rz * uz
    px = rx - z * ux
    py = ry - z * uy
    pz = rz - z * uz
    rho = math.sqrt(px * px + py * py + pz * pz)
    b_rho, b_z = cylinder_field_local(rho, z, radius_m, 0.5 * length_m, remanence_t)
    if rho > 0.0:
        return (b_z * ux + b_rho * px / rho, b_z * uy + b_rho * py / rho,
                b_z * uz + b_rho * pz / rho)
    return b_z * ux, b_z * uy, b_z * uz


# One magnet's field at an offset from its centre (the reaction torques, physics/reaction.py).
single_magnet_field = _single_magnet_field


@njit(cache=True)
def pair_field(px: float, py: float, pz: float, phi_rad: float, distance_m: float,
               radius_m: float, length_m: float, remanence_t: float,
               use_dipole: bool) -> tuple[float, float, float]:
    """Total field (T) of both magnets at point p (frame ``catheter``)."""
    uy = math.cos(phi_rad)
    uz = math.sin(phi_rad)
    b1 = _single_magnet_field(px, py - distance_m, pz, 0.0, uy, uz, radius_m, length_m,
                              remanence_t, use_dipole)
    b2 = _single_magnet_field(px, py + distance_m, pz, 0.0, uy, uz, radius_m, length_m,
                              remanence_t, use_dipole)
    return b1[0] + b2[0], b1[1] + b2[1], b1[2] + b2[2]


@njit(cache=True)
def _dipole_gradient(rx: float, ry: float, rz: float, ux: float, uy: float, uz: float,
                     moment_a_m2: float, gradient: np.ndarray) -> None:
    """Add ∂B_i/∂x_j of a point dipole (moment along u) at offset r to ``gradient``."""
    r2 = rx * rx + ry * ry + rz * rz
    r = math.sqrt(r2)
    # G_ij = 3 μ0 m / (4π r⁵) [(u·r) δ_ij + u_i r_j + u_j r_i − 5 (u·r) r_i r_j / r²]
    scale = 3e-7 * moment_a_m2 / (r2 * r2 * r)
    rv = (rx, ry, rz)
    uv = (ux, uy, uz)
    u_dot_r = ux * rx + uy * ry + uz * rz
    for i in range(3):
        for j in range(3):
            delta = u_dot_r if i == j else 0.0
            gradient[i, j] += scale * (delta + uv[i] * rv[j] + uv[j] * rv[i]
                                       - 5.0 * u_dot_r * rv[i] * rv[j] / r2)


@njit(cache=True)
def pair_field_and_gradient(px: float, py: float, pz: float, phi_rad: float,
                            distance_m: float, radius_m: float, length_m: float,
                            remanence_t: float,
                            use_dipole: bool) -> tuple[np.ndarray, np.ndarray]:
    """Field B (3,) in T and gradient G (3, 3) in T/m, G[i, j] = ∂B_i/∂x_j, at point p."""
    field = np.empty(3)
    gradient = np.zeros((3, 3))
    bx, by, bz = pair_field(px, py, pz, phi_rad, distance_m, radius_m, length_m,
                            remanence_t, use_dipole)
    field[0] = bx
    field[1] = by
    field[2] = bz
    if use_dipole:
        moment = remanence_t * math.pi * radius_m * radius_m * length_m / MU_0
        uy = math.cos(phi_rad)
        uz = math.sin(phi_rad)
        _dipole_gradient(px, py - distance_m, pz, 0.0, uy, uz, moment, gradient)
        _dipole_gradient(px, py + distance_m, pz, 0.0, uy, uz, moment, gradient)
        return field, gradient
    h = GRADIENT_STEP_FRACTION * radius_m
    for j in range(3):
        qx_p, qy_p, qz_p = px, py, pz
        qx_m, qy_m, qz_m = px, py, pz
        if j == 0:
            qx_p += h
            qx_m -= h
        elif j == 1:
            qy_p += h
            qy_m -= h
        else:
            qz_p += h
            qz_m -= h
        bp = pair_field(qx_p, qy_p, qz_p, phi_rad, distance_m, radius_m, length_m,
                        remanence_t, use_dipole)
        bm = pair_field(qx_m, qy_m, qz_m, phi_rad, distance_m, radius_m, length_m,
                        remanence_t, use_dipole)
        for i in range(3):
            gradient[i, j] = (bp[i] - bm[i]) / (2.0 * h)
    return field, gradient


@njit(cache=True)
def force_and_torque_on_dipole(moment: np.ndarray, gradient: np.ndarray,
                               field: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (3): force (m·∇)B = Gᵀ m (N) and torque m × B (N·m) on a point dipole."""
    force = gradient.T @ moment
    torque = np.empty(3)
    torque[0] = moment[1] * field[2] - moment[2] * field[1]
    torque[1] = moment[2] * field[0] - moment[0] * field[2]
    torque[2] = moment[0] * field[1] - moment[1] * field[0]
    return force, torque


def field_at(points_m: npt.ArrayLike, phi_rad: float, config: MagnetPairConfig) -> FloatArray:
    """Field (T) of the magnet pair at ``points_m`` (shape (N, 3) or (3,)) for angle φ."""
    points = np.asarray(points_m, dtype=np.float64)
    flat = points.reshape(-1, 3)
    out = np.empty_like(flat)
    for n, (px, py, pz) in enumerate(flat):
        out[n] = pair_field(px, py, pz, float(phi_rad), config.magnet_distance_m,
                            config.magnet_radius_m, config.magnet_length_m,
                            config.remanence_t, config.use_dipole)
    return out.reshape(points.shape)


def field_and_gradient(point_m: npt.ArrayLike, phi_rad: float,
                       config: MagnetPairConfig) -> tuple[FloatArray, FloatArray]:
    """Field (3,) in T and gradient (3, 3) in T/m of the magnet pair at one point."""
    px, py, pz = (float(v) for v in np.asarray(point_m, dtype=np.float64).reshape(3))
    return pair_field_and_gradient(px, py, pz, float(phi_rad), config.magnet_distance_m,
                                   config.magnet_radius_m, config.magnet_length_m,
                                   config.remanence_t, config.use_dipole)


def mean_field_magnitude_t(config: MagnetPairConfig,
                           point_m: npt.ArrayLike = (0.0, 0.0, 0.0)) -> float:
    """Mean |B| over one turn of the magnets at ``point_m`` (T)."""
    phis = np.linspace(0.0, 2.0 * np.pi, MEAN_FIELD_SAMPLES, endpoint=False)
    point = np.asarray(point_m, dtype=np.float64)
    return float(np.mean([np.linalg.norm(field_at(point, phi, config)) for phi in phis]))


def magnet_distance_for_mean_field(config: MagnetPairConfig, target_field_t: float) -> float:
    """Distance d at which the mean |B| over a turn at the origin equals ``target_field_t``.

    The mean field falls monotonically with d, so the root is bracketed between just outside
    the magnet and 1 m (the parameter's range, ../shared/INTERFACE.md).
    """
    if not (math.isfinite(target_field_t) and target_field_t > 0.0):
        raise ValueError(f'target field must be positive, got {target_field_t!r}')
    nearest_m = config.magnet_radius_m * (1.0 + 1e-6)
    farthest_m = 1.0

    def residual(distance_m: float) -> float:
        trial = MagnetPairConfig(config.magnet_diameter_m, config.magnet_length_m,
                                 config.remanence_t, distance_m, config.model)
        return mean_field_magnitude_t(trial) - target_field_t

    if residual(farthest_m) > 0.0 or residual(nearest_m * 1.0001) < 0.0:
        raise ValueError(f'no magnet distance in ({nearest_m}, {farthest_m}] m gives a mean '
                         f'field of {target_field_t} T')
    from scipy.optimize import brentq  # here: scipy.optimize costs ~0.2 s of every start-up

    return float(brentq(residual, nearest_m * 1.0001, farthest_m, xtol=1e-9, rtol=1e-12))
