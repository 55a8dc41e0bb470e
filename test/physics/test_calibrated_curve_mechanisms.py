"""Regression: the mechanisms model's shipped calibration (config/rig_mechanisms.yaml).

Physics v2 (``clot.contact_model: mechanisms``): contact nodes and fretting wear with E, μ, σ
and ε_r calibrated inside their physical ranges (docs/model.md, "Physics v2"). Its
trial-mean curve is pinned; the paper's figures that it does not reach are kept as strict
xfails, so that a model that meets them is noticed. The default model's pins are in
test_calibrated_curve.py.
"""

import numpy as np
import pytest

from clot_ros.physics import calibration, experiments

PAPER = {30.0: -0.230, 35.0: -0.834, 40.0: -0.315}
# The shipped calibration's trial-mean curve (mm³/min; docs/model.md, "Physics v2:
# calibration"), pinned so that a change of the physics or of the overlay that moves it is
# noticed.
PINNED = {20.0: -0.2851, 25.0: -0.4036, 30.0: -0.4672, 33.0: -0.4803, 34.0: -0.4807,
          35.0: -0.4797, 36.0: -0.4771, 37.0: -0.4733, 40.0: -0.4472, 45.0: -0.3695,
          50.0: -0.2702}
# The mechanisms with parameters in their physical ranges give a wider curve than the
# paper's (docs/model.md, "Where the paper's mechanisms cannot reach its numbers"): these
# checks of the paper's figures fail, and are kept, strictly, to notice a model that meets them.
NOT_REACHED = ("the fretting-wear curve is wider than the paper's (docs/model.md): "
               '30/35/40 Hz and the negligible tails are not reached')
PIN_TOLERANCE = 0.02


@pytest.fixture(scope='module')
def config(mechanisms_config):
    return mechanisms_config


@pytest.fixture(scope='module')
def trial_mean_curve(config):
    """Mean over the validation trials (the quantity calibrated and validated)."""
    frequencies = list(PINNED)
    rates = calibration.model_rates(config, frequencies, config.calibration.duration_s,
                                    config.validation.trials)
    return dict(zip(frequencies, rates))


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason=NOT_REACHED)
def test_removal_at_30_35_40_hz_matches_the_paper(config, trial_mean_curve):
    tolerance = config.validation.removal_tolerance_mm3_per_min
    for frequency, paper in PAPER.items():
        assert trial_mean_curve[frequency] == pytest.approx(paper, abs=tolerance)


@pytest.mark.slow
def test_removal_peaks_near_35_hz(config, trial_mean_curve):
    peak = min(trial_mean_curve, key=trial_mean_curve.get)
    assert abs(peak - 35.0) <= config.validation.peak_tolerance_hz
    assert np.all(np.array(list(trial_mean_curve.values())) <= 0.0)


@pytest.mark.slow
@pytest.mark.xfail(strict=True, reason=NOT_REACHED)
def test_removal_vanishes_outside_20_to_45_hz(config, trial_mean_curve):
    negligible = config.validation.negligible_removal_mm3_per_min
    for frequency in (20.0, 25.0, 45.0, 50.0):
        assert abs(trial_mean_curve[frequency]) <= negligible
    # at 45 Hz the paper finds rubbing not significantly different from lysis (Section III)
    assert abs(trial_mean_curve[45.0]) < 0.5 * abs(config.lysis.reference_rate_mm3_per_min)


@pytest.mark.slow
def test_trial_mean_curve_is_the_shipped_calibration(trial_mean_curve):
    for frequency, pinned in PINNED.items():
        assert trial_mean_curve[frequency] == pytest.approx(pinned, abs=PIN_TOLERANCE), frequency


def test_step_out_is_the_measured_67_3_hz(config):
    assert experiments.step_out_frequency_hz(config) == pytest.approx(
        67.3, abs=config.validation.step_out_tolerance_hz)
