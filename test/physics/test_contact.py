"""Clot contact along the helix and fretting wear: stiffness, friction, threshold, kinetics.

The mechanisms model of the clot contact (physics v2, ``clot.contact_model: mechanisms``,
config/rig_mechanisms.yaml).
"""

import math

import numpy as np
import pytest

from clot_ros.physics import averaging, experiments, magnets, model
from clot_ros.physics import kernels as kn
from clot_ros.physics.clot_geometry import ClotShape
from clot_ros.physics.simulation import RigInputs, RigSimulation

NOMINAL = model.ClotSample()


@pytest.fixture(scope='module')
def config(mechanisms_config):
    """Return these tests' model: the mechanisms (config/rig_mechanisms.yaml)."""
    return mechanisms_config


def _contact(config, penetration_m, omega_rad_per_s=0.0, overrides=None):
    """Return the contact loads and wear of the untilted robot, tip ``penetration_m`` deep."""
    params = model.kernel_parameters(config, NOMINAL)
    for slot, value in (overrides or {}).items():
        params[slot] = value
    geometry = model.contact_nodes(config)
    c = config.clot
    shape = ClotShape.cylinder(config.catheter.radius_m, c.front_x_m, c.length_m, c.n_rings,
                               c.n_sectors)
    tip_reach = geometry[:, 0].max() + params[kn.P_WIRE_RADIUS]
    p = np.array([c.front_x_m - tip_reach + penetration_m, 0.0, 0.0])
    nodes = np.zeros((geometry.shape[0], kn.NODE_COLUMNS))
    nodes[:, :kn.NODE_GEOMETRY_COLUMNS] = geometry
    nodes[:, kn.NODE_DELTA] = 1.0  # deeper than now: no damper
    k_body = np.zeros((6, 6))
    loads = np.zeros((kn.N_LOADS, 3))
    aux = np.zeros(kn.N_AUX)
    aux[kn.A_OMEGA] = omega_rad_per_s  # the previous step's velocity: turning about x
    aux[kn.A_FRONT_MIN] = float(shape.x_front_m.min())
    deepest = kn.node_contact(p, np.eye(3), params, shape.x_front_m.copy(),
                              shape.ring_edges_m.copy(), nodes, 1, aux, k_body, loads)
    wear = aux[kn.A_STAGE_WEAR:kn.A_STAGE_WEAR + 4]
    return deepest, nodes[:, kn.NODE_DELTA + 1], loads, wear, params, geometry


def test_a_node_pressed_into_a_flat_front_pushes_back_with_k_prime_delta_per_length(config):
    delta = 20e-6  # less than the tip node's rise over one node spacing: only the tip touches
    deepest, node_out, loads, _, params, nodes = _contact(config, delta)
    assert deepest == pytest.approx(delta)
    assert np.sum(node_out > 0.0) == 1
    tip = int(np.argmax(node_out))
    k_prime = config.clot.winkler_factor * config.clot.reduced_modulus_pa  # N/m per m of wire
    assert loads[kn.LOAD_FORCE_CONTACT, 0] == pytest.approx(-k_prime * delta * nodes[tip, 5])
    # twice as deep, twice the force (linear foundation)
    _, _, loads2, _, _, _ = _contact(config, 2 * delta)
    assert loads2[kn.LOAD_FORCE_CONTACT, 0] == pytest.approx(2 * loads[kn.LOAD_FORCE_CONTACT, 0])


def test_friction_opposes_the_sliding_of_the_turning_wire(config):
    omega = 2 * math.pi * 35.0
    _, node_out, loads, _, params, nodes = _contact(config, 20e-6, omega)
    tip = int(np.argmax(node_out))
    ry, rz = nodes[tip, 1], nodes[tip, 2]
    sliding = np.array([-omega * rz, omega * ry])  # Ω × r in the front's plane
    friction = loads[kn.LOAD_FORCE_CONTACT, 1:3]
    assert np.dot(friction, sliding) < 0.0
    cosine = np.dot(friction, sliding) / np.linalg.norm(friction) / np.linalg.norm(sliding)
    assert cosine == pytest.approx(-1.0)
    normal = -loads[kn.LOAD_FORCE_CONTACT, 0]
    assert np.linalg.norm(friction) <= params[kn.P_FRICTION] * normal


def test_no_wear_below_the_clot_strength_and_power_over_it_above(config):
    omega = 2 * math.pi * 35.0
    _, _, _, wear, _, _ = _contact(config, 60e-6, omega, {kn.P_TENSILE: 1e9})
    assert np.all(wear == 0.0)
    _, _, loads, wear, params, _ = _contact(config, 60e-6, omega, {kn.P_TENSILE: 0.0})
    assert wear.sum() > 0.0
    friction = np.linalg.norm(loads[kn.LOAD_FORCE_CONTACT, 1:3])
    speed_bound = omega * (config.robot.tail_outer_diameter_m / 2)
    assert wear.sum() <= friction * speed_bound / params[kn.P_REMOVAL_ENERGY] * (1 + 1e-9)


def test_a_stronger_clot_needs_a_higher_frequency_to_be_rubbed(config):
    """τ sets the low cut-off: wear only where μ p exceeds it."""
    frequencies = [5.0, 7.0, 10.0, 12.0, 15.0, 20.0]
    onsets, totals = [], []
    for factor in (0.8, 1.0, 1.25):
        cfg = config.replace_values(
            {'clot.tensile_strength_pa': factor * config.clot.tensile_strength_pa})
        rates = experiments.nominal_removal_rates(cfg, frequencies, 4.0, 10.0)
        removing = [f for f, r in zip(frequencies, rates) if r < -0.01]
        onsets.append(removing[0] if removing else math.inf)
        totals.append(float(np.sum(rates)))
    assert onsets[0] <= onsets[1] <= onsets[2]
    assert onsets[0] < onsets[2]
    assert totals[0] < totals[1] < totals[2] <= 0.0  # more strength, less removal


def test_the_removal_rate_at_35_hz_is_steady_over_40_minutes(config):
    """Fig. 7: constant rates; last 10 minutes within 25 % of the first 10."""
    sim = RigSimulation(config, clot_sample=NOMINAL)
    inputs = RigInputs.constant(35.0, config.validation.flow_rate_ml_per_h)
    volumes = [sim.state.clot_volume_mm3]
    for _ in range(4):
        averaging.advance(sim, 600.0, inputs, 'averaged')
        volumes.append(sim.state.clot_volume_mm3)
    first = volumes[0] - volumes[1]
    last = volumes[3] - volumes[4]
    assert first > 0.0
    assert last == pytest.approx(first, rel=0.25)
    # the robot rubs between the magnets all along: 5.5 mT where it rubs, within 5 %
    field = magnets.mean_field_magnitude_t(model.magnet_pair(config), sim.state.position_m)
    assert field == pytest.approx(config.magnets.target_mean_field_t, rel=0.05)


def test_the_contact_springs_are_soft_against_the_drag(config):
    """Realistic clot stiffness needs no stability cap: k dt / drag << 1 for every node."""
    nodes = model.contact_nodes(config)
    k_total = config.clot.reduced_modulus_pa * config.clot.winkler_factor * nodes[:, 3].sum()
    params = model.kernel_parameters(config)
    drag = (model.tail_resistance_matrix(config)[0, 0] + 6 * math.pi * params[kn.P_VISCOSITY]
            * params[kn.P_HEAD_EQ_RADIUS] * params[kn.P_HS_FACTOR])
    dt = RigSimulation(config).time_step_s(0.0)  # the longest step
    assert k_total * dt / drag < 0.5  # even with every node of the wire and face in contact


def test_the_paper_model_has_no_contact_nodes_and_rubs_with_the_tail_tip(config):
    paper = config.replace_values({'clot.contact_model': 'paper'})
    assert model.contact_nodes(paper).shape == (0, 6)
    assert model.contact_nodes(config).shape == (config.clot.tail_contact_nodes
                                                 + config.clot.head_contact_nodes, 6)
