"""From :class:`RigConfig` to the numbers the kernel uses: robot geometry, mass, drag, clot.

Everything derived here is a closed form of the configured values (docs/model.md); the
kernel (:mod:`clot_ros.physics.kernels`) only sees the flat parameter vector built by
:func:`kernel_parameters` from the named values of :func:`kernel_parameter_values`.
"""

from collections.abc import Mapping
from dataclasses import dataclass
import math

import numpy as np
import numpy.typing as npt
from scipy import constants

from clot_ros.physics import kernels as kn
from clot_ros.physics import rft, stokeslet
from clot_ros.physics.config import RigConfig
from clot_ros.physics.magnets import MagnetPairConfig, remanence_from_pole_face_field
from clot_ros.units import M3_PER_ML, MM3_PER_M3, SECONDS_PER_HOUR, SECONDS_PER_MINUTE

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class ClotSample:
    """Clot-to-clot variability of one trial: multipliers of the nominal clot (mean 1)."""

    stiffness: float = 1.0          # k_bc (paper) or E (mechanisms)
    damping: float = 1.0            # χ1 (paper) or the retardation times t_r, t_s (mechanisms)
    removal: float = 1.0            # κ (paper) or the wear coefficient 1 / ε_r (mechanisms)
    lysis: float = 1.0
    roughness_seed: int = 0         # initial front roughness
    strength: float = 1.0           # τ
    surface_roughness: float = 1.0  # σ (mechanisms)
    film_gap: float = 1.0           # h_eff of the rubbing film (mechanisms)


def lognormal_multiplier(rng: np.random.Generator, cv: float) -> float:
    """Draw a lognormal multiplier with mean 1 and coefficient of variation ``cv``."""
    if cv <= 0.0:
        return 1.0
    s2 = math.log1p(cv * cv)
    return float(math.exp(rng.normal(-0.5 * s2, math.sqrt(s2))))


def draw_clot(config: RigConfig, seed: int) -> ClotSample:
    """Return the clot of trial ``seed`` (deterministic)."""
    rng = np.random.default_rng(np.random.SeedSequence([seed]))
    v = config.variability
    return ClotSample(stiffness=lognormal_multiplier(rng, v.stiffness_cv),
                      damping=lognormal_multiplier(rng, v.damping_cv),
                      removal=lognormal_multiplier(rng, v.removal_cv),
                      lysis=lognormal_multiplier(rng, v.lysis_cv),
                      roughness_seed=int(rng.integers(0, 2 ** 31 - 1)),
                      strength=lognormal_multiplier(rng, v.strength_cv),
                      surface_roughness=lognormal_multiplier(rng, v.surface_roughness_cv),
                      # drawn last: the other multipliers of a seed stay what they were
                      film_gap=lognormal_multiplier(rng, v.film_gap_cv))


def magnet_pair(config: RigConfig, distance_m: float | None = None) -> MagnetPairConfig:
    m = config.magnets
    remanence = remanence_from_pole_face_field(m.pole_face_field_t, m.diameter_m, m.length_m)
    return MagnetPairConfig(m.diameter_m, m.length_m, remanence,
                            m.distance_m if distance_m is None else distance_m, m.model)


def helix(config: RigConfig) -> rft.HelixGeometry:
    r = config.robot
    wire_radius = 0.5 * r.tail_wire_diameter_m
    return rft.HelixGeometry(
        start_x_m=0.5 * r.head_length_m + r.neck_length_m,
        axial_length_m=r.tail_length_m,
        helix_radius_m=0.5 * r.tail_outer_diameter_m - wire_radius,
        pitch_m=r.tail_pitch_m, wire_radius_m=wire_radius, handedness=r.tail_handedness)


@dataclass(frozen=True)
class RobotProperties:
    head_volume_m3: float
    head_mass_kg: float
    tail_volume_m3: float
    tail_mass_kg: float
    moment_a_m2: float
    com_x_m: float
    cov_x_m: float
    head_equivalent_radius_m: float

    @property
    def mass_kg(self) -> float:
        return self.head_mass_kg + self.tail_mass_kg

    @property
    def volume_m3(self) -> float:
        return self.head_volume_m3 + self.tail_volume_m3


def robot_properties(config: RigConfig) -> RobotProperties:
    r = config.robot
    geometry = helix(config)
    head_volume = math.pi * (0.5 * r.head_diameter_m) ** 2 * r.head_length_m
    tail_volume = math.pi * geometry.wire_radius_m ** 2 * geometry.wire_length_m
    head_mass = head_volume * r.head_density_kg_per_m3
    tail_mass = tail_volume * r.tail_density_kg_per_m3
    tail_centre_x = geometry.start_x_m + 0.5 * geometry.axial_length_m
    return RobotProperties(
        head_volume_m3=head_volume, head_mass_kg=head_mass, tail_volume_m3=tail_volume,
        tail_mass_kg=tail_mass,
        moment_a_m2=r.head_remanence_t * head_volume / constants.mu_0,
        com_x_m=tail_mass * tail_centre_x / (head_mass + tail_mass),
        cov_x_m=tail_volume * tail_centre_x / (head_volume + tail_volume),
        head_equivalent_radius_m=(3.0 * head_volume / (4.0 * math.pi)) ** (1.0 / 3.0))


STOKESLET_METHODS = ('stokeslet', 'stokeslet_with_head')


def stokeslet_discretisation(config: RigConfig) -> stokeslet.StokesletDiscretisation:
    h = config.hydrodynamics
    return stokeslet.StokesletDiscretisation(
        points_per_blob=h.stokeslet_points_per_blob, blob_factor=h.stokeslet_blob_factor,
        head_points=h.stokeslet_head_points,
        surface_blob_fraction=h.stokeslet_surface_blob_fraction)


def head_cylinder(config: RigConfig) -> stokeslet.CylinderHead:
    return stokeslet.CylinderHead(0.5 * config.robot.head_diameter_m, config.robot.head_length_m)


def tail_resistance_matrix(config: RigConfig) -> FloatArray:
    """K_tail (6x6, body frame, head centre) by ``hydrodynamics.tail_coefficients``.

    RFT (lighthill, gray_hancock), the regularized-Stokeslet tail (stokeslet) or the tail's
    share of the Stokeslet head + tail pair (stokeslet_with_head: K_pair − K_head, the head
    itself staying the kernel's, with its wall factors and eq. 8).
    """
    geometry = helix(config)
    method = config.hydrodynamics.tail_coefficients
    mu = config.fluid.viscosity_pa_s
    if method == 'stokeslet':
        return stokeslet.tail_resistance(geometry, mu, stokeslet_discretisation(config))
    if method == 'stokeslet_with_head':
        return stokeslet.tail_with_head_interaction(geometry, head_cylinder(config), mu,
                                                    stokeslet_discretisation(config))
    coefficients = rft.local_coefficients(geometry, mu, method)
    return rft.tail_resistance(geometry, coefficients,
                               config.hydrodynamics.tail_quadrature_points)


def head_rotation_matrix(config: RigConfig) -> FloatArray:
    h = config.hydrodynamics
    return rft.head_rotation_drag(config.fluid.viscosity_pa_s, 0.5 * config.robot.head_diameter_m,
                                  config.robot.head_length_m, (h.zeta_x, h.zeta_y, h.zeta_z))


def wall_penalty(config: RigConfig) -> tuple[float, float]:
    """Eq. (10) with |F_c| = the robot's buoyant weight: (k, b) of the wall contact."""
    props = robot_properties(config)
    load = ((props.mass_kg - config.fluid.density_kg_per_m3 * props.volume_m3)
            * config.fluid.gravity_m_per_s2)
    load = max(abs(load), np.finfo(float).tiny)
    w = config.wall_contact
    return (w.weighting_w * load / w.reference_penetration_m,
            (1.0 - w.weighting_w) * load / w.reference_speed_m_per_s)


def kernel_parameter_values(config: RigConfig, sample: ClotSample | None = None,
                            distance_m: float | None = None,
                            clot_enabled: bool = True) -> dict[str, float | FloatArray]:
    """Return the kernel's parameters by name: key ``name`` fills slot ``kernels.P_<NAME>``.

    An array value fills consecutive slots from there (the quadrant weights).
    """
    sample = ClotSample() if sample is None else sample
    pair = magnet_pair(config, distance_m)
    props = robot_properties(config)
    geometry = helix(config)
    h = config.hydrodynamics
    c = config.clot
    s = config.simulation
    e_x, e_y, e_z = np.diag(head_rotation_matrix(config))
    wall_k, wall_b = wall_penalty(config)
    tip_x, tip_y, tip_z = geometry.tip_point()
    rc = config.catheter.radius_m
    weights = np.asarray(c.quadrant_weights, dtype=np.float64)
    total = weights.sum()
    return {
        # fluid and catheter
        'viscosity': config.fluid.viscosity_pa_s,
        'fluid_density': config.fluid.density_kg_per_m3,
        'gravity': config.fluid.gravity_m_per_s2,
        'catheter_radius': rc,
        # magnets and the head's moment
        'mag_distance': pair.magnet_distance_m,
        'mag_radius': pair.magnet_radius_m,
        'mag_length': pair.magnet_length_m,
        'mag_remanence': pair.remanence_t,
        'use_dipole': 1.0 if pair.use_dipole else 0.0,
        'moment': props.moment_a_m2,
        # head drag
        'head_eq_radius': props.head_equivalent_radius_m,
        'head_radius': 0.5 * config.robot.head_diameter_m,
        'head_half_length': 0.5 * config.robot.head_length_m,
        'upsilon_x': h.upsilon_x,
        'upsilon_rt': h.upsilon_r_theta,
        'interaction_angle': h.interaction_angle_rad,
        'min_gap': h.minimum_wall_gap_m,
        'wall_corrections': (0.0 if not h.wall_corrections
                             else 2.0 if h.head_axial_wall_factor == 'gap' else 1.0),
        'hs_factor': rft.haberman_sayre_factor(props.head_equivalent_radius_m / rc),
        'e_x': e_x,
        'e_y': e_y,
        'e_z': e_z,
        # tail geometry
        'tip_x': tip_x,
        'tip_y': tip_y,
        'tip_z': tip_z,
        'wire_radius': geometry.wire_radius_m,
        'helix_radius': geometry.helix_radius_m,
        'tail_envelope_radius': geometry.helix_radius_m + geometry.wire_radius_m,
        'tail_start_x': geometry.start_x_m,
        # mass and volume
        'mass': props.mass_kg,
        'volume': props.volume_m3,
        'com_x': props.com_x_m,
        'cov_x': props.cov_x_m,
        # wall contact
        'wall_k': wall_k,
        'wall_b': wall_b,
        # clot contact and fretting
        'clot_enabled': 1.0 if clot_enabled else 0.0,
        'tensile': c.tensile_strength_pa * sample.strength,
        'clot_k': c.contact_stiffness_n_per_m * sample.stiffness,
        'chi0': c.damping_chi0,
        # clot-to-clot variability of the rate dependence: χ1 scaled per clot (the frequency
        # at which the clot's damping takes over moves by the same factor, inversely)
        'chi1': c.damping_chi1_s * sample.damping,
        'damping_scale': 1.0,
        'cut_cap': 0.5 * geometry.wire_radius_m,
        # removal
        'sigma': c.removal_sigma,
        'eta': c.removal_eta,
        'kappa': c.removal_kappa * sample.removal,
        'quad_w0': 4.0 * weights / total if total > 0.0 else np.zeros(4),
        'clot_back_x': c.front_x_m + c.length_m,
        # numerics
        'front_interval': s.front_update_interval_steps,
        'cache_tol': s.field_cache_tolerance_m,
        'rate_tau': s.removal_rate_time_constant_s,
        'stepout_tau': s.step_out_time_constant_s,
        'harmonics': s.field_harmonics,
        # combined therapy
        'lysis_synergy': config.lysis.rubbing_synergy,
        # clot contact model, and the mechanisms model's contact and fretting wear
        'contact_model': (kn.CONTACT_MECHANISMS if c.contact_model == 'mechanisms'
                          else kn.CONTACT_PAPER),
        'clot_modulus': c.reduced_modulus_pa * sample.stiffness,
        'retardation_time': c.retardation_time_s * sample.damping,
        'friction': c.friction_coefficient,
        'removal_energy': c.removal_energy_j_per_m3 / sample.removal,
        'roughness': c.surface_roughness_m * sample.surface_roughness,
        'slip_speed': c.friction_slip_speed_m_per_s,
        # rate dependence of the clot's strength
        'strength_ratio': c.strength_stiffening_ratio,
        'strength_time': c.strength_relaxation_time_s * sample.damping,
        # closure: the head-clot film while rubbing
        'rub_film_drag': rubbing_film_drag_n_m_s(config, sample.film_gap),
    }


def rubbing_film_drag_n_m_s(config: RigConfig, gap_multiplier: float = 1.0) -> float:
    """Rotational drag of the film between the head's face and the clot (N·m·s; 0: off).

    A disc of radius a (the head's) turning at Ω over a Newtonian film of thickness h of the
    medium (viscosity μ) feels the torque π μ Ω a⁴ / (2 h) (Couette flow between parallel
    discs, r dA = 2π r² dr, shear rate Ω r / h). ``clot.rubbing_film_gap_m`` is h_eff (the
    closure's calibrated value; 0 switches the closure off), scaled by the clot's
    ``gap_multiplier`` (variability.film_gap_cv).
    """
    gap = config.clot.rubbing_film_gap_m * gap_multiplier
    if config.clot.contact_model != 'mechanisms' or gap <= 0.0:
        return 0.0
    radius = 0.5 * config.robot.head_diameter_m
    return math.pi * config.fluid.viscosity_pa_s * radius ** 4 / (2.0 * gap)


def parameter_slot_name(index: int) -> str:
    """Name of slot ``index`` of the parameter vector, e.g. ``P_MASS`` or ``P_QUAD_W0+2``."""
    starts = sorted((value, name) for name, value in vars(kn).items()
                    if name.startswith('P_') and isinstance(value, int))
    value, name = max((v, n) for v, n in starts if v <= index)
    return name if value == index else f'{name}+{index - value}'


def parameter_vector(values: Mapping[str, float | FloatArray]) -> FloatArray:
    """Pack named values (see :func:`kernel_parameter_values`) into the kernel's vector.

    Raises ValueError for a name without a ``kernels.P_*`` slot and unless every slot is
    filled exactly once.
    """
    p = np.zeros(kn.N_PARAMS)
    count = np.zeros(kn.N_PARAMS, dtype=np.int64)
    for name, value in values.items():
        start = getattr(kn, f'P_{name.upper()}', None)
        if not isinstance(start, int):
            raise ValueError(f'no kernel parameter slot P_{name.upper()}')
        block = np.atleast_1d(np.asarray(value, dtype=np.float64))
        if start + block.size > kn.N_PARAMS:
            raise ValueError(f'{name}: {block.size} values overrun the parameter vector')
        p[start:start + block.size] = block
        count[start:start + block.size] += 1
    wrong = [f'{parameter_slot_name(i)} ({n}x)' for i, n in enumerate(count) if n != 1]
    if wrong:
        raise ValueError('kernel parameter slots not filled exactly once: ' + ', '.join(wrong))
    return p


def kernel_parameters(config: RigConfig, sample: ClotSample | None = None,
                      distance_m: float | None = None, clot_enabled: bool = True) -> FloatArray:
    """Flat parameter vector (``kernels.N_PARAMS``,) for :func:`kernels.run_steps`."""
    return parameter_vector(kernel_parameter_values(config, sample, distance_m, clot_enabled))


def contact_nodes(config: RigConfig) -> FloatArray:
    """Return the clot-contact nodes (n, 6) of the robot's body: the mechanisms model's.

    The paper's model (``clot.contact_model: paper``) has none: (0, 6).

    Columns: body x, y, z (m), stiffness per unit E* (m), area (m²), wire length (m; 0 on
    the head's face).

    Tail: ``clot.tail_contact_nodes`` nodes on the wire's centre line, equally spaced in arc
    length and ending at the tip, each the end of a segment ds: Winkler stiffness
    ``winkler_factor E* ds`` and projected area 2 a ds. Head: ``clot.head_contact_nodes`` on
    the front face (body x = +head length / 2) on the ring of radius a_h/√2 (the face's
    equal-area ring), sharing the flat-punch stiffness 2 E* a_h (Sneddon) and the face area.
    """
    c = config.clot
    if c.contact_model != 'mechanisms':
        return np.zeros((0, 6))
    geometry = helix(config)
    n_tail = c.tail_contact_nodes
    ds = geometry.wire_length_m / n_tail
    u = 2.0 * math.pi * geometry.turns * np.arange(1, n_tail + 1) / n_tail
    tail = np.zeros((n_tail, 6))
    tail[:, 0:3] = geometry.point(u)
    tail[:, 3] = c.winkler_factor * ds
    tail[:, 4] = 2.0 * geometry.wire_radius_m * ds
    tail[:, 5] = ds
    n_head = c.head_contact_nodes
    a_head = 0.5 * config.robot.head_diameter_m
    angles = 2.0 * math.pi * np.arange(n_head) / n_head
    head = np.zeros((n_head, 6))
    head[:, 0] = 0.5 * config.robot.head_length_m
    head[:, 1] = a_head / math.sqrt(2.0) * np.cos(angles)
    head[:, 2] = a_head / math.sqrt(2.0) * np.sin(angles)
    head[:, 3] = 2.0 * a_head / n_head
    head[:, 4] = math.pi * a_head ** 2 / n_head
    return np.vstack([tail, head])


def poiseuille_mean_speed_m_per_s(config: RigConfig, flow_rate_ml_per_h: float) -> float:
    """Mean axial speed Q / (π R²) of the pump's flow (m/s); centreline is twice this."""
    area = math.pi * config.catheter.radius_m ** 2
    return flow_rate_ml_per_h * M3_PER_ML / SECONDS_PER_HOUR / area


def lysis_speed_m_per_s(config: RigConfig, flow_rate_ml_per_h: float,
                        concentration_iu_per_ml: float, multiplier: float = 1.0) -> float:
    """Recession speed of exposed clot front under streptokinase (m/s, >= 0).

    Michaelis-Menten in the delivered concentration and saturating in the delivery flow,
    scaled so that the reference dose (1.5e6 IU in 10 ml at 10 ml/h) recedes a flat front of
    the full catheter cross-section at the reference rate (-0.17 mm³/min, Group 1). Zero
    concentration or zero flow gives zero.
    """
    lys = config.lysis
    if concentration_iu_per_ml <= 0.0 or flow_rate_ml_per_h <= 0.0:
        return 0.0
    c_ref = lys.reference_concentration_iu_per_ml
    k_c = lys.half_saturation_concentration_iu_per_ml
    q_ref = lys.reference_flow_rate_ml_per_h
    k_q = lys.half_saturation_flow_rate_ml_per_h
    shape = ((concentration_iu_per_ml / (k_c + concentration_iu_per_ml)) / (c_ref / (k_c + c_ref))
             * (flow_rate_ml_per_h / (k_q + flow_rate_ml_per_h)) / (q_ref / (k_q + q_ref)))
    area_m2 = math.pi * config.catheter.radius_m ** 2
    reference_speed = (-lys.reference_rate_mm3_per_min / MM3_PER_M3 / SECONDS_PER_MINUTE
                       / area_m2)
    return reference_speed * shape * multiplier
