"""Physics v3: the rubbing-film closure, the rubbing step-out it sets, and what moves it.

The closure (clot.rubbing_film_gap_m = h_eff > 0, mechanisms model only) adds the rotational
drag π μ a⁴ / (2 h_eff) of the film between the head's face and the clot while the robot
rubs (docs/model.md, "Physics v3"). Short trials of the nominal clot: fast, the directions
and rough sizes of the input-change table, not its numbers.
"""

import math

import pytest

from clot_ros.physics import calibration, experiments, model

SHORT_S = 4.0   # s: approach, impact and a few hundred turns of rubbing


def _rubbing(config, frequency_hz, **changes):
    placed = config.replace_values(changes) if changes else config
    return experiments.run_trial(placed, frequency_hz, SHORT_S, 0,
                                 placed.validation.flow_rate_ml_per_h,
                                 clot_sample=model.ClotSample())


def test_film_drag_is_the_parallel_disc_couette_torque(experiment_config):
    c = experiment_config
    a = 0.5 * c.robot.head_diameter_m
    expected = math.pi * c.fluid.viscosity_pa_s * a ** 4 / (2.0 * c.clot.rubbing_film_gap_m)
    assert model.rubbing_film_drag_n_m_s(c) == pytest.approx(expected, rel=1e-12)
    assert model.rubbing_film_drag_n_m_s(c, 2.0) == pytest.approx(0.5 * expected, rel=1e-12)
    off = c.replace_values({'clot.rubbing_film_gap_m': 0.0})
    assert model.rubbing_film_drag_n_m_s(off) == 0.0
    paper_model = c.replace_values({'clot.contact_model': 'paper'})
    assert model.rubbing_film_drag_n_m_s(paper_model) == 0.0


def test_rubbing_step_out_estimate_scales_with_field_over_viscosity(experiment_config):
    c = experiment_config
    free = 67.3
    rubbing = experiments.rubbing_step_out_estimate_hz(c, free)
    assert 36.0 < rubbing < 41.0  # calibrated: between the peak and 40 Hz
    off = c.replace_values({'clot.rubbing_film_gap_m': 0.0})
    assert experiments.rubbing_step_out_estimate_hz(off, free) == pytest.approx(free)
    # both drags are viscous: doubling mu halves the step-out (the free one too)
    thick = c.replace_values({'fluid.viscosity_pa_s': 2.0 * c.fluid.viscosity_pa_s})
    assert experiments.rubbing_step_out_estimate_hz(thick, 0.5 * free) == pytest.approx(
        0.5 * rubbing, rel=1e-9)
    # the torque is m |B|: magnets further apart, a lower step-out
    far = c.replace_values({'magnets.distance_m': 1.1 * c.magnets.distance_m})
    ratio = (experiments.mean_field_at_origin_t(far)
             / experiments.mean_field_at_origin_t(c))
    assert experiments.rubbing_step_out_estimate_hz(far, ratio * free) == pytest.approx(
        ratio * rubbing, rel=1e-9)


def test_adler_mean_rate_past_step_out():
    assert experiments.adler_mean_rate_hz(30.0, 44.0) == 30.0
    assert experiments.adler_mean_rate_hz(45.0, 44.0) == pytest.approx(35.57, abs=0.01)
    assert experiments.adler_mean_rate_hz(44.0, 44.0) == 44.0


def test_the_film_steps_the_rubbing_robot_out_and_slipping_removes_less(experiment_config):
    c = experiment_config
    locked, slipping = _rubbing(c, 35.0), _rubbing(c, 45.0)
    assert locked.in_contact and not locked.stepped_out
    assert slipping.stepped_out
    assert abs(slipping.removal_rate_mm3_per_min) < 0.1 * abs(locked.removal_rate_mm3_per_min)
    # the pure mechanisms prediction (closure off): locked at 45 Hz, and it removes there
    off = _rubbing(c, 45.0, **{'clot.rubbing_film_gap_m': 0.0})
    assert not off.stepped_out
    assert abs(off.removal_rate_mm3_per_min) > abs(slipping.removal_rate_mm3_per_min)


def test_input_changes_move_the_rubbing_step_out_the_way_the_closure_says(experiment_config):
    c = experiment_config
    # weaker field (magnets 10 % further apart): the 35 Hz robot steps out
    assert _rubbing(c, 35.0, **{'magnets.distance_m': 1.1 * c.magnets.distance_m}).stepped_out
    # twice the viscosity: both drags double, the 35 Hz robot steps out
    assert _rubbing(c, 35.0, **{'fluid.viscosity_pa_s': 2.0 * c.fluid.viscosity_pa_s}
                    ).stepped_out
    # half the viscosity: it follows the field at 45 Hz again
    assert not _rubbing(c, 45.0, **{'fluid.viscosity_pa_s': 0.5 * c.fluid.viscosity_pa_s}
                        ).stepped_out
    # the onset is the thrust's (∝ μ f): twice the viscosity removes at 17.5 Hz, where the
    # calibrated rig removes nothing
    assert abs(_rubbing(c, 17.5).removal_rate_mm3_per_min) < 0.005
    thick = _rubbing(c, 17.5, **{'fluid.viscosity_pa_s': 2.0 * c.fluid.viscosity_pa_s})
    assert not thick.stepped_out and thick.removal_rate_mm3_per_min < -0.1


def test_calibration_fits_the_film_gap_only_with_the_closure_on(experiment_config,
                                                                 mechanisms_config):
    assert calibration.FILM_GAP_KEY in calibration.fitted_keys(experiment_config)
    assert calibration.FILM_GAP_KEY not in calibration.fitted_keys(mechanisms_config)
    coords = calibration.fit_coordinates(experiment_config)
    low, high = experiment_config.calibration.rubbing_film_gap_bounds_m
    for z in (-30.0, 0.0, 30.0):
        gap = coords.values([z] * len(coords.keys))[calibration.FILM_GAP_KEY]
        assert low <= gap <= high


@pytest.mark.parametrize('frequency_hz', [35.0, 41.0])
def test_averaged_trial_agrees_with_full_integration_at_the_cliff(experiment_config,
                                                                  frequency_hz):
    # 35 Hz: locked; 41 Hz: phase-slipping, measured over averaging.slip_measure_turns
    # (docs/model.md, "Long trials near the cliff"; at the cliff's edge, 38 Hz, the robot
    # slips now and then and short trials disagree: 12 % over 3 min, 1.3 % over 10)
    c = experiment_config
    rates = [experiments.run_trial(c, frequency_hz, 90.0, 0, c.validation.flow_rate_ml_per_h,
                                   clot_sample=model.ClotSample(),
                                   integration=integration).removal_rate_mm3_per_min
             for integration in ('full', 'averaged')]
    assert rates[0] < 0.0
    assert rates[1] == pytest.approx(rates[0], rel=0.05, abs=0.005)
