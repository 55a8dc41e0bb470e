"""Clot model: lysis, zero-input response, rubbing + lysis, trial variability, front grid."""

import math

import numpy as np
import pytest

from clot_ros.physics import experiments, model
from clot_ros.physics.simulation import RigInputs, RigSimulation

NOMINAL = model.ClotSample()


def _rate(config, frequency_hz, duration_s, flow, concentration, sample=NOMINAL, seed=0):
    return experiments.trial_removal_rate(config, frequency_hz, duration_s, seed, flow,
                                          concentration, clot_sample=sample)


def test_full_dose_lysis_dissolves_at_the_paper_rate(config):
    lys = config.lysis
    rate = _rate(config, 0.0, 30.0, lys.reference_flow_rate_ml_per_h,
                 lys.reference_concentration_iu_per_ml)
    assert rate == pytest.approx(lys.reference_rate_mm3_per_min, rel=0.01)


@pytest.mark.parametrize(('frequency', 'flow', 'concentration'), [
    (0.0, 0.0, 0.0),        # zero input
    (0.0, 10.0, 0.0),       # saline flow only
    (0.0, 0.0, 1.5e5),      # agent but no delivery
])
def test_no_rubbing_and_no_lysis_leaves_the_clot_unchanged(config, frequency, flow,
                                                           concentration):
    sim = RigSimulation(config, seed=2)
    before = sim.clot_shape()
    sim.advance(5.0, RigInputs.constant(frequency, flow, concentration))
    assert np.array_equal(sim.clot_shape().x_front_m, before.x_front_m)


def test_lysis_rises_with_dose_and_saturates(config):
    lys = config.lysis
    speeds = [model.lysis_speed_m_per_s(config, lys.reference_flow_rate_ml_per_h, c)
              for c in (0.0, 1e4, 1e5, lys.reference_concentration_iu_per_ml, 1e7)]
    assert speeds[0] == 0.0
    assert all(b > a for a, b in zip(speeds, speeds[1:]))
    full = speeds[3]
    assert speeds[4] < 2.5 * full  # Michaelis-Menten: at most 1 + K/C_ref times the dose rate


def test_rubbing_and_lysis_combine(config):
    lys = config.lysis
    flow = lys.reference_flow_rate_ml_per_h
    dose = lys.reference_concentration_iu_per_ml
    rub = _rate(config, 35.0, 6.0, flow, 0.0)
    lysis = _rate(config, 0.0, 6.0, flow, dose)
    both = _rate(config, 35.0, 6.0, flow, dose)
    assert rub < 0 and lysis < 0
    assert both < min(rub, lysis)
    assert both == pytest.approx(rub + lysis, rel=0.1)


def test_trials_vary_from_clot_to_clot_but_repeat_by_seed(config):
    a = [experiments.trial_removal_rate(config, 35.0, 4.0, s, 10.0) for s in range(3)]
    b = [experiments.trial_removal_rate(config, 35.0, 4.0, s, 10.0) for s in range(3)]
    assert a == b
    assert len(set(a)) == 3


def test_lysis_trial_spread_matches_the_configured_variability(config):
    samples = [model.draw_clot(config, s).lysis for s in range(400)]
    assert np.mean(samples) == pytest.approx(1.0, abs=0.03)
    assert np.std(samples) == pytest.approx(config.variability.lysis_cv, rel=0.15)


def test_removal_never_passes_the_rear_face(config):
    sim = RigSimulation(config.replace_values({'clot.length_m': 5e-6,
                                               'variability.front_roughness_m': 0.0}),
                        clot_sample=NOMINAL)
    lys = config.lysis
    sim.advance(20.0, RigInputs.constant(0.0, lys.reference_flow_rate_ml_per_h,
                                         100 * lys.reference_concentration_iu_per_ml))
    shape = sim.clot_shape()
    assert np.all(shape.x_front_m <= shape.x_back_m)
    assert sim.state.clot_volume_mm3 == pytest.approx(shape.volume_mm3(), abs=1e-9)
    assert shape.volume_mm3() == pytest.approx(0.0, abs=1e-9)


def test_removed_volume_is_conserved(config):
    sim = RigSimulation(config, seed=5)
    start = sim.clot_shape().volume_mm3()
    sim.advance(4.0, RigInputs.constant(35.0, 10.0, 1.5e5))
    shape = sim.clot_shape()
    removed = sim.rubbed_volume_mm3 + sim.lysed_volume_mm3
    assert start - shape.volume_mm3() == pytest.approx(removed, rel=1e-9)
    assert sim.state.clot_volume_mm3 == pytest.approx(shape.volume_mm3(), rel=1e-12)
    assert math.isfinite(sim.state.removal_rate_mm3_per_min)
    assert sim.state.removal_rate_mm3_per_min < 0
