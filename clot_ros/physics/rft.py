"""Resistive-force theory of the helical tail (paper eq. 6) and the head's drag (eqs. 7-8).

Sign convention (used everywhere in clot_ros): the hydrodynamic wrench on the robot is
``(F, T) = -K (U - u_fluid, Ω)``, with K a symmetric positive-definite 6x6 resistance matrix
about the robot's reference point (the head centre), in the robot's body frame.
"""

from dataclasses import dataclass
import math

import numpy as np
import numpy.typing as npt

FloatArray = npt.NDArray[np.float64]

# Lighthill (1976): optimal segment length q = 0.09 Λ (Λ = wavelength along the filament).
LIGHTHILL_LENGTH_FRACTION = 0.09


@dataclass(frozen=True)
class HelixGeometry:
    """A helix along body +x: P(u) = (x0 + pitch u / 2π, R cos u, h R sin u), u ∈ [0, 2πN]."""

    start_x_m: float
    axial_length_m: float
    helix_radius_m: float  # centre line radius R
    pitch_m: float
    wire_radius_m: float
    handedness: int  # +1 or -1

    @property
    def pitch_angle_rad(self) -> float:
        """θ with tan θ = 2πR / λ (angle between the filament and the helix axis)."""
        return math.atan2(2.0 * math.pi * self.helix_radius_m, self.pitch_m)

    @property
    def turns(self) -> float:
        return self.axial_length_m / self.pitch_m

    @property
    def wire_length_m(self) -> float:
        return self.axial_length_m / math.cos(self.pitch_angle_rad)

    def point(self, u: FloatArray) -> FloatArray:
        """Centre-line points (N, 3) at helix angles u (rad)."""
        u = np.asarray(u, dtype=np.float64)
        return np.stack([self.start_x_m + self.pitch_m * u / (2.0 * math.pi),
                         self.helix_radius_m * np.cos(u),
                         self.handedness * self.helix_radius_m * np.sin(u)], axis=-1)

    def tip_point(self) -> FloatArray:
        return self.point(np.array([2.0 * math.pi * self.turns]))[0]


def local_coefficients(geometry: HelixGeometry, viscosity_pa_s: float,
                       model: str) -> tuple[float, float, float]:
    """Return (c_t, c_n, c_b) in N·s/m² for the free-space tail (Brennen & Winet 1977)."""
    a = geometry.wire_radius_m
    lam = geometry.pitch_m
    mu = viscosity_pa_s
    if model == 'lighthill':
        q = LIGHTHILL_LENGTH_FRACTION * lam / math.cos(geometry.pitch_angle_rad)
        c_t = 2.0 * math.pi * mu / math.log(2.0 * q / a)
        c_n = 4.0 * math.pi * mu / (math.log(2.0 * q / a) + 0.5)
    elif model == 'gray_hancock':
        c_t = 2.0 * math.pi * mu / (math.log(2.0 * lam / a) - 0.5)
        c_n = 4.0 * math.pi * mu / (math.log(2.0 * lam / a) + 0.5)
    else:
        raise ValueError(f'unknown tail coefficient model {model!r}')
    return c_t, c_n, c_n


def skew(r: FloatArray) -> FloatArray:
    """Cross-product matrix S with S a = r × a."""
    return np.array([[0.0, -r[2], r[1]], [r[2], 0.0, -r[0]], [-r[1], r[0], 0.0]])


def tail_resistance(geometry: HelixGeometry, coefficients: tuple[float, float, float],
                    n_points: int) -> FloatArray:
    """6x6 resistance matrix of the tail about the body origin, by Frenet-Serret quadrature.

    Midpoint rule in the helix angle u over ``n_points`` segments:
    ``K = Σ [[C', -C'S], [S C', -S C' S]] ds`` with ``C' = [t n b] diag(c_t, c_n, c_b) [t n b]ᵀ``
    and S the cross-product matrix of the segment's position.
    """
    u_end = 2.0 * math.pi * geometry.turns
    du = u_end / n_points
    u = (np.arange(n_points) + 0.5) * du
    c_t, c_n, c_b = coefficients
    ds = geometry.wire_length_m / n_points
    resistance = np.zeros((6, 6))
    r_h = geometry.helix_radius_m
    k = geometry.pitch_m / (2.0 * math.pi)
    h = geometry.handedness
    for ui in u:
        # analytic derivatives of the centre line
        d1 = np.array([k, -r_h * math.sin(ui), h * r_h * math.cos(ui)])
        d2 = np.array([0.0, -r_h * math.cos(ui), -h * r_h * math.sin(ui)])
        t = d1 / np.linalg.norm(d1)
        n_vec = d2 - np.dot(d2, t) * t
        n_vec /= np.linalg.norm(n_vec)
        b = np.cross(t, n_vec)
        frame = np.column_stack([t, n_vec, b])
        c_local = frame @ np.diag([c_t, c_n, c_b]) @ frame.T
        s = skew(geometry.point(np.array([ui]))[0])
        resistance[:3, :3] += c_local * ds
        resistance[:3, 3:] += -c_local @ s * ds
        resistance[3:, :3] += s @ c_local * ds
        resistance[3:, 3:] += -s @ c_local @ s * ds
    return 0.5 * (resistance + resistance.T)


def helix_closed_form(geometry: HelixGeometry,
                      coefficients: tuple[float, float, float]) -> tuple[float, float, float]:
    """Axial (A, B, D) of an aligned helix: F = A U + B Ω, T = B U + D Ω (magnitudes).

    Purcell / Rodenborn et al. (2013) notation with filament length L:
    A = (c_t cos²θ + c_n sin²θ) L, B = (c_n - c_t) sinθ cosθ R L,
    D = (c_t sin²θ + c_n cos²θ) R² L.
    """
    c_t, c_n, _ = coefficients
    theta = geometry.pitch_angle_rad
    length = geometry.wire_length_m
    r_h = geometry.helix_radius_m
    a_coef = (c_t * math.cos(theta) ** 2 + c_n * math.sin(theta) ** 2) * length
    b_coef = (c_n - c_t) * math.sin(theta) * math.cos(theta) * r_h * length
    d_coef = (c_t * math.sin(theta) ** 2 + c_n * math.cos(theta) ** 2) * r_h ** 2 * length
    return a_coef, b_coef, d_coef


def sphere_translation_drag(viscosity_pa_s: float, radius_m: float) -> float:
    """Stokes drag coefficient 6πμa (N·s/m)."""
    return 6.0 * math.pi * viscosity_pa_s * radius_m


def haberman_sayre_factor(radius_ratio: float) -> float:
    """Wall factor of a sphere moving along the axis of a tube (Haberman & Sayre 1958)."""
    lam = radius_ratio
    return ((1.0 - 0.75857 * lam ** 5)
            / (1.0 - 2.1050 * lam + 2.0865 * lam ** 3 - 1.7068 * lam ** 5 + 0.72603 * lam ** 6))


def head_rotation_drag(viscosity_pa_s: float, head_radius_m: float, head_length_m: float,
                       zeta: tuple[float, float, float]) -> FloatArray:
    """Eq. (8): diag(8 ζ_i π μ r_x r_yz²) (N·m·s), r_x the head radius, r_yz its height."""
    base = 8.0 * math.pi * viscosity_pa_s * head_radius_m * head_length_m ** 2
    return np.diag([base * zeta[0], base * zeta[1], base * zeta[2]])
