"""Regression: the shipped calibration reproduces the paper's removal curve and step-out.

These pin the calibrated default model to the paper's figures (Fig. 9, Section III) within
the validation tolerances of config/rig.yaml; a change of the physics that moves the curve
must come with a new calibration (``clot-ros calibrate``).
"""

import numpy as np
import pytest

from clot_ros.physics import calibration, experiments

PAPER = {30.0: -0.230, 35.0: -0.834, 40.0: -0.315}
# The shipped calibration's trial-mean curve (mm³/min; docs/model.md, "Calibration"), pinned
# so that a change of the physics or of the defaults that moves it is noticed.
PINNED = {20.0: 0.0, 25.0: 0.0, 30.0: -0.2423, 33.0: -0.6020, 35.0: -0.8700, 36.0: -0.9761,
          37.0: -0.9514, 40.0: -0.2693, 45.0: -0.0284, 50.0: -0.0081}
PIN_TOLERANCE = 0.02


@pytest.fixture(scope='module')
def trial_mean_curve(config):
    """Mean over the validation trials (the quantity calibrated and validated)."""
    frequencies = [20.0, 25.0, 30.0, 33.0, 35.0, 36.0, 37.0, 40.0, 45.0, 50.0]
    rates = calibration.model_rates(config, frequencies, config.calibration.duration_s,
                                    config.validation.trials)
    return dict(zip(frequencies, rates))


@pytest.mark.slow
def test_removal_at_30_35_40_hz_matches_the_paper(config, trial_mean_curve):
    tolerance = config.validation.removal_tolerance_mm3_per_min
    for frequency, paper in PAPER.items():
        assert trial_mean_curve[frequency] == pytest.approx(paper, abs=tolerance)


@pytest.mark.slow
def test_removal_peaks_near_35_hz_and_vanishes_outside_20_to_45_hz(config, trial_mean_curve):
    peak = min(trial_mean_curve, key=trial_mean_curve.get)
    assert abs(peak - 35.0) <= config.validation.peak_tolerance_hz
    negligible = config.validation.negligible_removal_mm3_per_min
    for frequency in (20.0, 25.0, 45.0, 50.0):
        assert abs(trial_mean_curve[frequency]) <= negligible
    # at 45 Hz the paper finds rubbing not significantly different from lysis (Section III):
    # the calibrated model stays well below the lysis rate there
    assert abs(trial_mean_curve[45.0]) < 0.5 * abs(config.lysis.reference_rate_mm3_per_min)
    assert np.all(np.array(list(trial_mean_curve.values())) <= 0.0)


@pytest.mark.slow
def test_trial_mean_curve_is_the_shipped_calibration(trial_mean_curve):
    for frequency, pinned in PINNED.items():
        assert trial_mean_curve[frequency] == pytest.approx(pinned, abs=PIN_TOLERANCE), frequency


def test_step_out_is_the_measured_67_3_hz(config):
    assert experiments.step_out_frequency_hz(config) == pytest.approx(
        67.3, abs=config.validation.step_out_tolerance_hz)
