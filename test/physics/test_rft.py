"""Resistive-force theory of the tail and head drag against closed forms and limits."""

import math

import numpy as np
import pytest

from clot_ros.physics import kernels as kn
from clot_ros.physics import model, rft


def _helix(config):
    geometry = model.helix(config)
    coefficients = rft.local_coefficients(geometry, config.fluid.viscosity_pa_s,
                                          config.hydrodynamics.tail_coefficients)
    return geometry, coefficients


def test_quadrature_matches_the_aligned_helix_closed_form(config):
    geometry, coefficients = _helix(config)
    k = rft.tail_resistance(geometry, coefficients, 64)
    a_coef, b_coef, d_coef = rft.helix_closed_form(geometry, coefficients)
    assert k[0, 0] == pytest.approx(a_coef, rel=1e-10)
    assert abs(k[0, 3]) == pytest.approx(b_coef, rel=1e-10)
    assert k[3, 3] == pytest.approx(d_coef, rel=1e-10)
    assert np.allclose(k, k.T)
    assert np.all(np.linalg.eigvalsh(k) > 0.0)


def test_force_free_helix_speed_matches_purcell_formula(config):
    geometry, coefficients = _helix(config)
    k = rft.tail_resistance(geometry, coefficients, 256)
    omega = 2.0 * math.pi
    speed = abs(k[0, 3] / k[0, 0] * omega)  # F_x = 0 with only Ω_x imposed
    rho = coefficients[0] / coefficients[1]
    theta = geometry.pitch_angle_rad
    expected = (geometry.pitch_m * (1 - rho) * math.sin(theta) ** 2
                / (rho * math.cos(theta) ** 2 + math.sin(theta) ** 2))
    assert speed == pytest.approx(expected, rel=1e-9)
    assert 0.0 < speed < geometry.pitch_m


def test_handedness_reverses_the_coupling(config):
    geometry, coefficients = _helix(config)
    mirrored = rft.HelixGeometry(geometry.start_x_m, geometry.axial_length_m,
                                 geometry.helix_radius_m, geometry.pitch_m,
                                 geometry.wire_radius_m, -geometry.handedness)
    k = rft.tail_resistance(geometry, coefficients, 64)
    k_mirror = rft.tail_resistance(mirrored, coefficients, 64)
    assert k_mirror[0, 3] == pytest.approx(-k[0, 3], rel=1e-12)


def test_haberman_sayre_factor_tends_to_free_space():
    assert rft.haberman_sayre_factor(1e-6) == pytest.approx(1.0, abs=1e-5)
    assert rft.haberman_sayre_factor(0.3) > rft.haberman_sayre_factor(0.1) > 1.0


def _rates(params, k_tail, p, q=(0.0, 0.0, 0.0, 1.0)):
    """Velocity (6,) at pose (p, q) with no field, no flow, a clot-free grid."""
    rot = np.empty((3, 3))
    kn.quat_to_matrix(np.asarray(q, float), rot)
    out = np.empty(6)
    kn.rates(np.asarray(p, float), rot, np.zeros(kn.FIELD_VALUES), 0.0, 0.0, 0.0, params,
             k_tail, np.zeros((1, 4)), np.array([0.0, 2e-3]), np.zeros(4), 0.0,
             np.empty((6, 6)), np.empty(6), out, np.empty(kn.N_WALL_POINTS),
             np.empty((kn.N_LOADS, 3)), np.zeros((0, kn.NODE_COLUMNS)), 1,
             np.zeros(kn.N_AUX))  # no contact nodes (the paper's model)
    return out


def test_head_alone_sinks_at_the_stokes_speed(config):
    """No tail, no field, no walls: a sphere of the head's volume sinks at W_b / (6πμa)."""
    cfg = config.replace_values({'hydrodynamics.wall_corrections': False})
    params = model.kernel_parameters(cfg, clot_enabled=False)
    params[kn.P_MOMENT] = 0.0
    out = _rates(params, np.zeros((6, 6)), (0.0, 0.0, 0.0))
    props = model.robot_properties(cfg)
    buoyant_weight = ((props.mass_kg - cfg.fluid.density_kg_per_m3 * props.volume_m3)
                      * cfg.fluid.gravity_m_per_s2)
    stokes = buoyant_weight / (6 * math.pi * cfg.fluid.viscosity_pa_s
                               * props.head_equivalent_radius_m)
    assert out[2] == pytest.approx(-stokes, rel=1e-12)
    assert np.allclose(out[[0, 1]], 0.0, atol=1e-15)


def test_wall_slows_sinking_near_the_wall(config):
    params = model.kernel_parameters(config, clot_enabled=False)
    params[kn.P_MOMENT] = 0.0
    k_tail = np.zeros((6, 6))
    centre = _rates(params, k_tail, (0.0, 0.0, 0.0))[2]
    near = _rates(params, k_tail, (0.0, 0.0, -1.45e-3))[2]
    assert near < 0.0 and centre < 0.0
    assert abs(near) < 0.2 * abs(centre)
