"""Regression: the shipped calibrations reproduce the paper's removal curve and step-out.

These pin the paper's own model (``clot.contact_model: paper``, config/rig_paper.yaml) to the
paper's simulated figures (Fig. 9, Section III) within the validation tolerances; a change of
the physics that moves the curve must come with a new calibration (``clot-ros calibrate
--config config/rig_paper.yaml``). The default model's 40-minute curve on the held-out clots
is pinned by test_heldout_curve.py. The mechanisms model (physics v2,
config/rig_mechanisms.yaml: E, μ, σ, ε_r calibrated inside their physical ranges) has its curve
pinned too; the paper's figures that it does not reach are strict xfails, so that a model that
meets them is noticed.
"""

import numpy as np
import pytest

from clot_ros.physics import calibration, experiments, paper

# What the paper model's calibration fits (config/rig_paper.yaml calibration): the paper's own
# simulated peak (Fig. 4) and the representative trials at 30 and 40 Hz (Fig. 8)
PAPER = {30.0: paper.REPRESENTATIVE_TRIALS_MM3_PER_MIN[30.0],
         35.0: paper.SIMULATION_PEAK_MM3_PER_MIN,
         40.0: paper.REPRESENTATIVE_TRIALS_MM3_PER_MIN[40.0]}
# Each shipped calibration's trial-mean curve (mm³/min; docs/model.md, "Calibration" and
# "Physics v2"), pinned so that a change of the physics or of the defaults that moves it is
# noticed.
PINNED = {
    'paper': {20.0: 0.0, 25.0: 0.0, 30.0: -0.2423, 33.0: -0.6020, 35.0: -0.8700,
              36.0: -0.9761, 37.0: -0.9514, 40.0: -0.2693, 45.0: -0.0284, 50.0: -0.0081},
    'mechanisms': {20.0: -0.2851, 25.0: -0.4036, 30.0: -0.4672, 33.0: -0.4803, 34.0: -0.4807,
                   35.0: -0.4797, 36.0: -0.4771, 37.0: -0.4733, 40.0: -0.4472,
                   45.0: -0.3695, 50.0: -0.2702},
}
PIN_TOLERANCE = 0.02
# The mechanisms with parameters in their physical ranges give a wider curve than the
# paper's (docs/model.md, "Where the paper's mechanisms cannot reach its numbers"): these
# checks of the paper's figures fail for them, and are kept, strictly, to notice a model that
# meets them.
NOT_REACHED = ("the fretting-wear curve is wider than the paper's (docs/model.md): "
               '30/35/40 Hz and the negligible tails are not reached')
BOTH = pytest.mark.parametrize('model', sorted(PINNED), scope='module')
REACHES_THE_PAPER = pytest.mark.parametrize('model', [
    'paper', pytest.param('mechanisms', marks=pytest.mark.xfail(strict=True, reason=NOT_REACHED))
], scope='module')


@pytest.fixture(scope='module')
def model_config(model, paper_config, mechanisms_config):
    chosen = mechanisms_config if model == 'mechanisms' else paper_config
    assert chosen.clot.contact_model == model
    return chosen


@pytest.fixture(scope='module')
def trial_mean_curve(model, model_config):
    """Mean over the validation trials (the quantity calibrated and validated)."""
    frequencies = list(PINNED[model])
    rates = calibration.model_rates(model_config, frequencies,
                                    model_config.calibration.duration_s,
                                    model_config.validation.trials)
    return dict(zip(frequencies, rates))


@pytest.mark.slow
@REACHES_THE_PAPER
def test_removal_at_30_35_40_hz_matches_the_paper(model_config, trial_mean_curve):
    tolerance = model_config.validation.removal_tolerance_mm3_per_min
    for frequency, expected in PAPER.items():
        assert trial_mean_curve[frequency] == pytest.approx(expected, abs=tolerance)


@pytest.mark.slow
@BOTH
def test_removal_peaks_near_35_hz(model_config, trial_mean_curve):
    peak = min(trial_mean_curve, key=trial_mean_curve.get)
    assert abs(peak - 35.0) <= model_config.validation.peak_tolerance_hz
    assert np.all(np.array(list(trial_mean_curve.values())) <= 0.0)


@pytest.mark.slow
@REACHES_THE_PAPER
def test_removal_vanishes_outside_20_to_45_hz(model_config, trial_mean_curve):
    negligible = model_config.validation.negligible_removal_mm3_per_min
    for frequency in (20.0, 25.0, 45.0, 50.0):
        assert abs(trial_mean_curve[frequency]) <= negligible
    # at 45 Hz the paper finds rubbing not significantly different from lysis (Section III):
    # the calibrated model stays well below the lysis rate there
    assert abs(trial_mean_curve[45.0]) < 0.5 * abs(model_config.lysis.reference_rate_mm3_per_min)


@pytest.mark.slow
@BOTH
def test_trial_mean_curve_is_the_shipped_calibration(model, trial_mean_curve):
    for frequency, pinned in PINNED[model].items():
        assert trial_mean_curve[frequency] == pytest.approx(pinned, abs=PIN_TOLERANCE), frequency


@BOTH
def test_step_out_is_the_measured_67_3_hz(model_config):
    assert experiments.step_out_frequency_hz(model_config) == pytest.approx(
        67.3, abs=model_config.validation.step_out_tolerance_hz)
