"""The motors' load torque: the robot's magnetic reaction on the driving magnets."""

import numpy as np
import pytest

from clot_ros.physics.config import load_rig_config
from clot_ros.physics.magnets import MODEL_DIPOLE, MagnetPairConfig, single_magnet_field
from clot_ros.physics.model import magnet_pair, robot_properties
from clot_ros.physics.reaction import (
    magnet_centres_m,
    motor_load_torques_from_pose_nm,
    motor_load_torques_nm,
    reaction_torques_nm,
    robot_moment_a_m2,
)
from clot_ros.physics.simulation import RigInputs, RigSimulation

RIG = load_rig_config()


def _energy_of_one(index: int, phi: float, pair: MagnetPairConfig, p, m_r) -> float:
    """−U = m_r · B_i(p) of the robot in magnet i's field (magnet i at angle φ)."""
    centre = magnet_centres_m(pair)[index]
    r = p - centre
    b = single_magnet_field(*r, 0.0, np.cos(phi), np.sin(phi), pair.magnet_radius_m,
                            pair.magnet_length_m, pair.remanence_t, pair.use_dipole)
    return float(np.dot(m_r, b))


@pytest.mark.parametrize('model', ['cylinder', MODEL_DIPOLE])
def test_axial_reaction_is_the_energy_derivative(model):
    """τ_i · x = ∂(m_r · B_i(p))/∂φ_i: the virtual work of turning magnet i alone."""
    exact = magnet_pair(RIG)
    pair = MagnetPairConfig(exact.magnet_diameter_m, exact.magnet_length_m,
                            exact.remanence_t, exact.magnet_distance_m, model)
    rng = np.random.default_rng(3)
    moment = robot_properties(RIG).moment_a_m2
    for _ in range(20):
        phi = rng.uniform(0, 2 * np.pi)
        p = rng.uniform(-2e-3, 2e-3, 3) + np.array([rng.uniform(-0.01, 0.01), 0, 0])
        m_r = moment * rng.normal(size=3) / np.linalg.norm(rng.normal(size=3))
        tau = reaction_torques_nm(phi, pair, p, m_r)
        loads = motor_load_torques_nm(phi, pair, p, m_r)
        h = 1e-6
        for i in range(2):
            derivative = (_energy_of_one(i, phi + h, pair, p, m_r)
                          - _energy_of_one(i, phi - h, pair, p, m_r)) / (2 * h)
            assert tau[i][0] == pytest.approx(derivative, rel=1e-5, abs=1e-15)
            assert loads[i] == -tau[i][0]
        assert abs(tau[0][0]) > 1e-10  # not trivially zero: ~µN·m at the rig's distance


def test_robot_moment_follows_the_simulated_head():
    """The head's moment from its pose gives the simulator's own magnetic torque m × B."""
    sim = RigSimulation(RIG, seed=0)
    for _ in range(10):
        state = sim.advance(0.02, RigInputs(0.3, 2 * np.pi * 35.0, 0.0, 10.0, 0.0))
    m = robot_moment_a_m2(state.orientation_xyzw, robot_properties(RIG).moment_a_m2)
    # The state's torque is the last integrator stage's (a fraction of a step earlier than
    # the pose): equal to within the head's rotation over that stage, well under 2 %.
    assert np.cross(m, state.field_at_robot_t) == pytest.approx(
        state.magnetic_torque_nm, rel=2e-2, abs=1e-12)


def test_the_pose_fast_path_gives_the_same_loads():
    pair = magnet_pair(RIG)
    moment = robot_properties(RIG).moment_a_m2
    rng = np.random.default_rng(5)
    for _ in range(20):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        p = rng.uniform(-3e-3, 3e-3, 3)
        phi = rng.uniform(0, 2 * np.pi)
        expected = motor_load_torques_nm(phi, pair, p, robot_moment_a_m2(q, moment))
        assert motor_load_torques_from_pose_nm(phi, pair, (*p, *q), moment) == pytest.approx(
            expected, rel=1e-12, abs=1e-20)
