"""Robot dynamics: field cache, integrator, wall contact, step-out, rubbing behaviour."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from clot_ros.physics import experiments, magnets, model
from clot_ros.physics import kernels as kn
from clot_ros.physics.simulation import RigInputs, RigSimulation


def test_field_cache_matches_the_exact_field(config):
    params = model.kernel_parameters(config)
    pair = model.magnet_pair(config)
    coef = np.zeros((2 * config.simulation.field_harmonics + 1, kn.FIELD_VALUES))
    p0 = np.array([4e-3, 3e-4, -1.4e-3])
    kn.refresh_field_cache(*p0, params, coef)
    aux = np.zeros(kn.N_AUX)
    aux[kn.A_CACHE_P0:kn.A_CACHE_P0 + 3] = p0
    tol = config.simulation.field_cache_tolerance_m
    values = np.empty(kn.FIELD_VALUES)
    rng = np.random.default_rng(1)
    for phi in np.linspace(0.0, 2 * np.pi, 13):
        p = p0 + rng.uniform(-tol, tol, 3) / math.sqrt(3)
        kn.cached_field(*p, phi, params, coef, aux, values)
        exact_b, exact_g = magnets.field_and_gradient(p, phi, pair)
        assert np.linalg.norm(values[:3] - exact_b) < 1e-5 * np.linalg.norm(exact_b)
        gradient = values[3:].reshape(3, 3)
        assert np.linalg.norm(gradient - exact_g) < 1e-2 * np.linalg.norm(exact_g)


def test_quaternion_update_is_the_exact_rotation():
    q = np.array([0.0, 0.0, 0.0, 1.0])
    out = np.empty(4)
    rot = np.empty((3, 3))
    for _ in range(1000):
        kn.quat_rotate_lab(q, 2 * math.pi * 35.0, 0.0, 0.0, 1e-5, out)
        q = out.copy()
    kn.quat_to_matrix(q, rot)
    angle = 2 * math.pi * 35.0 * 1e-2
    assert rot[1, 1] == pytest.approx(math.cos(angle), abs=1e-12)
    assert rot[2, 1] == pytest.approx(math.sin(angle), abs=1e-12)
    assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-15)


def test_cholesky_solves_a_resistance_system(config):
    k = model.tail_resistance_matrix(config) + np.diag([1e-2] * 3 + [1e-8] * 3)
    rhs = np.arange(1.0, 7.0) * 1e-6
    x = np.empty(6)
    kn.cholesky_solve6(k, rhs, np.zeros((6, 6)), x)
    assert np.allclose(k @ x, rhs, rtol=1e-10, atol=0.0)


def test_resting_robot_wall_reaction_balances_buoyant_weight(config):
    """Still magnets, still fluid: the robot sinks to the wall; F_contact + F_g = 0."""
    sim = RigSimulation(config, clot_enabled=False, clot_sample=model.ClotSample())
    sim.place_robot((0.0, 0.0, 0.0))
    state = sim.advance(8.0, RigInputs.constant(0.0))  # sinks, then pivots onto its tail
    props = model.robot_properties(config)
    buoyant_weight = ((props.mass_kg - config.fluid.density_kg_per_m3 * props.volume_m3)
                      * config.fluid.gravity_m_per_s2)
    assert state.contact_force_n[2] + state.magnetic_force_n[2] == pytest.approx(
        buoyant_weight, rel=1e-3)
    assert abs(state.linear_velocity_m_per_s[2]) < 1e-7  # settled (only the field's slow
    assert np.linalg.norm(state.linear_velocity_m_per_s) < 1e-5  # centring along x remains)
    # eq. 10 statics: the springs alone carry the load, k Σδ = |F_c| (head and tail touch)
    wall_k, _ = model.wall_penalty(config)
    penetrations = sim.wall_penetrations_m
    assert wall_k * np.sum(np.maximum(penetrations, 0.0)) == pytest.approx(
        state.contact_force_n[2], rel=0.02)
    head_bottom = -state.position_m[2] + 0.5 * config.robot.head_diameter_m
    assert 0.0 < head_bottom - config.catheter.radius_m < state.contact_force_n[2] / wall_k


def test_positive_frequency_swims_toward_the_clot_linearly(config):
    speeds = [experiments.swimming_speed_m_per_s(config, f) for f in (20.0, 30.0, 40.0)]
    assert all(s > 0 for s in speeds)
    assert speeds[1] / speeds[0] == pytest.approx(1.5, rel=0.1)
    assert speeds[2] / speeds[0] == pytest.approx(2.0, rel=0.1)


def test_torque_balance_at_step_out(config):
    """At step-out the drag torque of synchronous rotation equals the magnetic torque.

    The rig's field is elliptic, so the balance lies between m |B|_min and m |B|_max over a
    turn; the effective rotational drag is the Schur complement of the 6x6 resistance (the
    robot translates force-free).
    """
    f_so = experiments.step_out_frequency_hz(config)
    k = model.tail_resistance_matrix(config)
    k[3:, 3:] += model.head_rotation_matrix(config)
    props = model.robot_properties(config)
    a_eq = props.head_equivalent_radius_m
    k[:3, :3] += np.eye(3) * 6 * math.pi * config.fluid.viscosity_pa_s * a_eq
    d_eff = k[3, 3] - k[3, :3] @ np.linalg.solve(k[:3, :3], k[:3, 3])
    pair = model.magnet_pair(config)
    fields = [np.linalg.norm(magnets.field_at((0.0, 0.0, 0.0), phi, pair))
              for phi in np.linspace(0, 2 * np.pi, 72, endpoint=False)]
    drag_torque = d_eff * 2 * math.pi * f_so
    assert props.moment_a_m2 * min(fields) < drag_torque < props.moment_a_m2 * max(fields)
    assert experiments.rotation_ratio(config, 1.1 * f_so) < 0.9


def test_rubbing_holds_x_oscillates_and_drifts_to_the_wall(config):
    """Fig. 4: x held by the clot, y/z oscillation, drift toward the catheter wall."""
    sim = RigSimulation(config, seed=0)
    inputs = RigInputs.constant(35.0, config.validation.flow_rate_ml_per_h)
    sim.advance(2.0, inputs)
    trace = sim.advance_traced(1.0, inputs, every_steps=1)
    x, y, z = trace[:, 1], trace[:, 2], trace[:, 3]
    penetration = trace[:, 7]
    assert penetration.max() > 0.0  # the tip keeps touching the clot ...
    assert penetration.min() > -30e-6  # ... and never backs off from it
    assert np.ptp(x) < 50e-6
    lateral_speed = np.std(trace[:, 5]) + np.std(trace[:, 6])
    assert lateral_speed > np.abs(np.mean(trace[:, 4])) * 10
    radial = np.hypot(y, z)
    assert radial.mean() > 0.5 * config.catheter.radius_m


def test_same_seed_and_calls_give_identical_results(config):
    def run(seed):
        sim = RigSimulation(config, seed=seed)
        inputs = RigInputs(0.3, 2 * math.pi * 35.0, 0.0, 10.0, 0.0)
        for _ in range(25):
            state = sim.advance(0.02, inputs)
        return state, sim.clot_shape()

    (a, shape_a), (b, shape_b) = run(3), run(3)
    assert np.array_equal(a.position_m, b.position_m)
    assert np.array_equal(shape_a.x_front_m, shape_b.x_front_m)
    c, shape_c = run(4)
    assert not np.array_equal(shape_a.x_front_m, shape_c.x_front_m)


def test_short_ticks_agree_with_one_long_call(config):
    inputs = RigInputs.constant(35.0, 10.0)
    long_run = RigSimulation(config, seed=1)
    long_run.advance(3.0, inputs)
    ticks = RigSimulation(config, seed=1)
    for _ in range(150):
        ticks.advance(0.02, inputs)
    assert ticks.state.time_s == pytest.approx(long_run.state.time_s)
    assert np.allclose(ticks.state.position_m, long_run.state.position_m, atol=2e-6)
    removed_long = long_run.rubbed_volume_mm3
    assert ticks.rubbed_volume_mm3 == pytest.approx(removed_long, rel=0.05, abs=1e-4)


def test_multi_rate_front_update_keeps_the_removal(config):
    """Updating the clot front every step or every 16 steps removes the same volume."""
    inputs = RigInputs.constant(35.0, 10.0)
    removed = []
    for interval in (1, config.simulation.front_update_interval_steps):
        cfg = config.replace_values({'simulation.front_update_interval_steps': interval})
        sim = RigSimulation(cfg, clot_sample=model.ClotSample())
        sim.advance(3.0, inputs)
        removed.append(sim.rubbed_volume_mm3)
    assert removed[0] > 0
    assert removed[1] == pytest.approx(removed[0], rel=0.02)


@settings(max_examples=12, deadline=None)
@given(frequency=st.floats(-80.0, 100.0), flow=st.floats(0.0, 200.0),
       seed=st.integers(0, 2 ** 16), y=st.floats(-1e-3, 1e-3), z=st.floats(-1e-3, 1e-3),
       phi=st.floats(0.0, 2 * math.pi))
def test_no_nan_and_no_escape_from_the_catheter(config, frequency, flow, seed, y, z, phi):
    sim = RigSimulation(config, seed=seed)
    sim.place_robot((config.clot.front_x_m - 4.5e-3, y, z))
    start = sim.state.clot_volume_mm3
    inputs = RigInputs(phi, 2 * math.pi * frequency, 0.0, flow, 0.0)
    state = sim.advance(0.25, inputs)
    values = np.concatenate([state.position_m, state.orientation_xyzw,
                             state.linear_velocity_m_per_s, state.angular_velocity_rad_per_s,
                             state.contact_force_n, state.magnetic_force_n])
    assert np.all(np.isfinite(values))
    limit = config.catheter.radius_m - 0.5 * config.robot.head_diameter_m
    assert math.hypot(state.position_m[1], state.position_m[2]) < limit + 20e-6
    assert 0.0 <= state.clot_volume_mm3 <= start
