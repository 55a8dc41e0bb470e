"""The two-timescale (averaged) integrator against full integration, and combined therapy.

The benchmark (bench/bench_physics.py) compares the two at 25, 30, 35, 40 and 45 Hz and with
lysis; this test takes the cheapest of them (30 Hz and 30 Hz with lysis for 40 minutes, lysis alone
for 10: about 15 s of full integration) so that it stays under ~2 minutes on a loaded machine.
"""

import math

import pytest

from clot_ros.physics import averaging, experiments
from clot_ros.physics.simulation import RigInputs, RigSimulation

FORTY_MINUTES_S = 40 * 60.0
AGREEMENT = 0.02  # the 2 %
FULL_DOSE_IU_PER_ML = 1.5e5


def _trial(config, frequency_hz, concentration, integration, duration_s=FORTY_MINUTES_S):
    return experiments.run_trial(config, frequency_hz, duration_s, 0,
                                 config.validation.flow_rate_ml_per_h, concentration,
                                 integration=integration)


@pytest.mark.slow
@pytest.mark.parametrize('frequency_hz, concentration, duration_s', [
    (30.0, 0.0, FORTY_MINUTES_S), (30.0, FULL_DOSE_IU_PER_ML, FORTY_MINUTES_S),
    # lysis alone recedes at a constant speed (the jumps are exact): 10 minutes suffice
    (0.0, FULL_DOSE_IU_PER_ML, FORTY_MINUTES_S / 4)])
def test_averaged_long_trial_agrees_with_full_integration(config, frequency_hz, concentration,
                                                          duration_s):
    full = _trial(config, frequency_hz, concentration, 'full', duration_s)
    averaged = _trial(config, frequency_hz, concentration, 'averaged', duration_s)
    assert full.removal_rate_mm3_per_min < -0.1  # a trial that removes clot
    assert averaged.removal_rate_mm3_per_min == pytest.approx(full.removal_rate_mm3_per_min,
                                                             rel=AGREEMENT)
    assert averaged.volume_ratio == pytest.approx(full.volume_ratio, rel=AGREEMENT)
    assert (averaged.stepped_out, averaged.in_contact) == (full.stepped_out, full.in_contact)


@pytest.mark.parametrize('extra_turns', [0.0, 1.99])
def test_trial_starts_are_full_integration_bit_for_bit(config, extra_turns):
    # the approach and first impact (averaging.full_start_s, the 8-s validation and
    # calibration trials) and then less than two orbit solves: nothing is averaged
    inputs = RigInputs.constant(35.0, 10.0)
    full, averaged = RigSimulation(config, seed=2), RigSimulation(config, seed=2)
    turns = extra_turns * (config.averaging.settle_turns + config.averaging.measure_turns)
    start = config.averaging.full_start_s
    duration = start + turns / 35.0
    a = averaging.advance(full, start, inputs, 'full')
    if turns:  # the averaged advance integrates the start and the rest in two calls
        a = averaging.advance(full, duration - start, inputs, 'full')
    b = averaging.advance(averaged, duration, inputs, 'averaged')
    assert a.clot_volume_mm3 == b.clot_volume_mm3 < full.clot_shape().volume_mm3() + 1.0
    assert list(a.position_m) == list(b.position_m)


def test_jumps_book_every_removed_volume(config):
    sim = RigSimulation(config, seed=1)
    v0 = sim.state.clot_volume_mm3
    state = averaging.advance(sim, 120.0, RigInputs.constant(35.0, 10.0, FULL_DOSE_IU_PER_ML),
                              'averaged')
    assert state.time_s == pytest.approx(120.0, abs=1e-9)
    assert sim.rubbed_volume_mm3 > 0.0 and sim.lysed_volume_mm3 > 0.0
    assert sim.rubbed_volume_mm3 + sim.lysed_volume_mm3 == pytest.approx(
        v0 - state.clot_volume_mm3, rel=1e-9)
    assert math.isfinite(state.removal_rate_mm3_per_min) and state.removal_rate_mm3_per_min < 0


def test_unknown_integration_is_refused(config):
    with pytest.raises(ValueError, match='integration must be one of full, averaged'):
        averaging.advance(RigSimulation(config), 1.0, RigInputs.constant(35.0), 'exact')  # type: ignore[arg-type]


@pytest.mark.parametrize('frequency_hz, concentration', [
    (35.0, 0.0), (0.0, FULL_DOSE_IU_PER_ML)])
def test_synergy_leaves_each_therapy_alone_unchanged(config, frequency_hz, concentration):
    synergic = config.replace_values({'lysis.rubbing_synergy': 2.0})
    flow = config.validation.flow_rate_ml_per_h
    alone = experiments.trial_removal_rate(config, frequency_hz, 2.0, 0, flow, concentration)
    assert experiments.trial_removal_rate(synergic, frequency_hz, 2.0, 0, flow,
                                          concentration) == alone


def test_synergy_speeds_up_combined_therapy(config):
    flow = config.validation.flow_rate_ml_per_h
    rates = [experiments.trial_removal_rate(config.replace_values(
        {'lysis.rubbing_synergy': gamma}), 35.0, 2.0, 0, flow, FULL_DOSE_IU_PER_ML)
        for gamma in (0.0, 2.0)]
    assert rates[1] < rates[0] < 0.0
