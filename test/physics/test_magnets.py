"""The magnet-pair field: exact cylinder model against closed forms and an independent model."""

import math

import numpy as np
import pytest
from scipy import integrate
from scipy.special import ellipe, ellipk

from clot_ros.physics import magnets

DIAMETER_M = 0.019
LENGTH_M = 0.019
POLE_FACE_FIELD_T = 0.552
REMANENCE_T = magnets.remanence_from_pole_face_field(POLE_FACE_FIELD_T, DIAMETER_M, LENGTH_M)


def pair(distance_m: float = 0.0667, model: str = magnets.MODEL_CYLINDER):
    return magnets.MagnetPairConfig(DIAMETER_M, LENGTH_M, REMANENCE_T, distance_m, model)


@pytest.mark.parametrize('k', [0.0, 0.3, 0.8, 0.999])
def test_cel_gives_complete_elliptic_integrals(k):
    kc = math.sqrt(1.0 - k * k)
    assert magnets.cel(kc, 1.0, 1.0, 1.0) == pytest.approx(ellipk(k * k), rel=1e-13)
    assert magnets.cel(kc, 1.0, 1.0, kc * kc) == pytest.approx(ellipe(k * k), rel=1e-13)


@pytest.mark.parametrize('z_m', [-0.004, 0.0, 0.0096, 0.02, 0.08])
def test_on_axis_field_matches_closed_form(z_m):
    radius, half = 0.5 * DIAMETER_M, 0.5 * LENGTH_M
    b_rho, b_z = magnets.cylinder_field_local(0.0, z_m, radius, half, REMANENCE_T)
    expected = 0.5 * REMANENCE_T * ((z_m + half) / math.hypot(z_m + half, radius)
                                    - (z_m - half) / math.hypot(z_m - half, radius))
    assert b_z == pytest.approx(expected, rel=1e-12)
    assert b_rho == 0.0


def test_pole_face_field_is_the_measured_0_552_t():
    _, b_z = magnets.cylinder_field_local(0.0, 0.5 * LENGTH_M + 1e-9, 0.5 * DIAMETER_M,
                                          0.5 * LENGTH_M, REMANENCE_T)
    assert b_z == pytest.approx(POLE_FACE_FIELD_T, rel=1e-6)


def _surface_charge_field(rho_m: float, z_m: float) -> tuple[float, float]:
    """Independent model: B = μ0 H of the ±M surface charges on the two pole faces."""
    radius, half = 0.5 * DIAMETER_M, 0.5 * LENGTH_M
    sigma = REMANENCE_T / magnets.MU_0

    def component(index: int, face_z: float, sign: float) -> float:
        def integrand(r, t):
            dx, dy, dz = rho_m - r * math.cos(t), -r * math.sin(t), z_m - face_z
            dist3 = (dx * dx + dy * dy + dz * dz) ** 1.5
            return sign * sigma * (dx, dz)[index] / dist3 * r
        value, _ = integrate.dblquad(integrand, 0.0, 2.0 * math.pi, 0.0, radius,
                                     epsabs=1e-12, epsrel=1e-10)
        return value

    b_rho = sum(component(0, fz, s) for fz, s in ((half, 1.0), (-half, -1.0)))
    b_z = sum(component(1, fz, s) for fz, s in ((half, 1.0), (-half, -1.0)))
    return magnets.MU_0 / (4.0 * math.pi) * b_rho, magnets.MU_0 / (4.0 * math.pi) * b_z


@pytest.mark.parametrize(('rho_m', 'z_m'), [(0.015, 0.0), (0.02, 0.03), (0.05, -0.04)])
def test_off_axis_field_matches_surface_charge_integral(rho_m, z_m):
    expected = _surface_charge_field(rho_m, z_m)
    got = magnets.cylinder_field_local(rho_m, z_m, 0.5 * DIAMETER_M, 0.5 * LENGTH_M,
                                       REMANENCE_T)
    np.testing.assert_allclose(got, expected, rtol=1e-7, atol=1e-12)


def test_exact_field_tends_to_dipole_far_away():
    errors = []
    for distance_m in (0.05, 0.2, 1.0):
        exact = magnets.field_at((0.0, 0.0, 0.0), 0.4, pair(distance_m))
        dipole = magnets.field_at((0.0, 0.0, 0.0), 0.4, pair(distance_m, magnets.MODEL_DIPOLE))
        errors.append(np.linalg.norm(exact - dipole) / np.linalg.norm(exact))
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 1e-4


@pytest.mark.parametrize('model', magnets.FIELD_MODELS)
def test_gradient_is_divergence_and_curl_free_and_matches_finite_differences(model):
    config = pair(model=model)
    point = np.array([0.0012, -0.0007, 0.0004])
    field, gradient = magnets.field_and_gradient(point, 1.1, config)
    scale = np.abs(gradient).max()
    assert abs(np.trace(gradient)) < 1e-6 * scale
    np.testing.assert_allclose(gradient, gradient.T, atol=1e-6 * scale)
    step = 1e-5
    for j in range(3):
        offset = np.zeros(3)
        offset[j] = step
        numeric = (magnets.field_at(point + offset, 1.1, config)
                   - magnets.field_at(point - offset, 1.1, config)) / (2 * step)
        np.testing.assert_allclose(gradient[:, j], numeric, rtol=1e-5, atol=1e-7 * scale)
    np.testing.assert_allclose(field, magnets.field_at(point, 1.1, config), rtol=1e-14)


def test_force_is_gradient_of_dipole_energy_and_torque_is_m_cross_b():
    config = pair()
    point = np.array([0.002, 0.0005, -0.0008])
    moment = np.array([0.0, 3e-4, 2e-4])
    field, gradient = magnets.field_and_gradient(point, 0.3, config)
    force, torque = magnets.force_and_torque_on_dipole(moment, gradient, field)
    step = 1e-6
    numeric = np.array([
        (moment @ magnets.field_at(point + step * e, 0.3, config)
         - moment @ magnets.field_at(point - step * e, 0.3, config)) / (2 * step)
        for e in np.eye(3)])
    np.testing.assert_allclose(force, numeric, rtol=1e-5, atol=1e-12)
    np.testing.assert_allclose(torque, np.cross(moment, field), rtol=1e-14)


def test_default_distance_gives_mean_field_of_5_5_mt():
    distance_m = magnets.magnet_distance_for_mean_field(pair(), 5.5e-3)
    assert 0.06 < distance_m < 0.07
    assert magnets.mean_field_magnitude_t(pair(distance_m)) == pytest.approx(5.5e-3, rel=1e-9)


def test_field_at_the_robot_rotates_opposite_to_the_magnets_in_the_yz_plane():
    config = pair()
    phis = np.linspace(0.0, 2.0 * np.pi, 73)
    fields = np.array([magnets.field_at((0.0, 0.0, 0.0), phi, config) for phi in phis])
    assert np.abs(fields[:, 0]).max() < 1e-15
    angle = np.unwrap(np.arctan2(fields[:, 2], fields[:, 1]))
    assert np.all(np.diff(angle) < 0.0)
    assert angle[0] - angle[-1] == pytest.approx(2.0 * np.pi, rel=1e-9)
    # elliptic, not circular: the axial pole points at the robot twice a turn
    magnitudes = np.linalg.norm(fields, axis=1)
    assert magnitudes.max() / magnitudes.min() > 1.5


@pytest.mark.parametrize(('field_name', 'value'), [
    ('magnet_diameter_m', -0.019), ('remanence_t', float('nan')), ('magnet_distance_m', 0.005),
])
def test_invalid_magnet_config_is_rejected_with_the_key(field_name, value):
    kwargs = {'magnet_diameter_m': DIAMETER_M, 'magnet_length_m': LENGTH_M,
              'remanence_t': REMANENCE_T, 'magnet_distance_m': 0.0667}
    kwargs[field_name] = value
    with pytest.raises(ValueError, match=field_name):
        magnets.MagnetPairConfig(**kwargs)
