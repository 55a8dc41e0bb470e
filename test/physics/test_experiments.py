"""The validation's measurements: the field where the robot rubs, swimming once settled."""

import math

import pytest

from clot_ros.physics import experiments, model
from clot_ros.physics.simulation import RigInputs, RigSimulation


def _rubbing(config, front_x_m):
    """Results of short 35 Hz trials of two clots whose front sits at ``front_x_m``."""
    placed = config.replace_values({'clot.front_x_m': front_x_m})
    return placed, [experiments.run_trial(placed, 35.0, 2.0, seed, 10.0) for seed in (0, 1)]


def test_field_check_is_taken_where_the_robot_rubs_not_at_the_origin(config):
    origin = experiments.mean_field_at_origin_t(config)
    near_config, near = _rubbing(config, 2.0e-3)
    far_config, far = _rubbing(config, 26.0e-3)
    assert all(r.in_contact for r in near + far)
    # the head rubs a few mm before the clot front: by the centre line the field is the
    # origin's, 26 mm downstream it is weaker
    assert experiments.mean_field_where_rubbing_t(near_config, near) == pytest.approx(
        origin, rel=0.05)
    assert experiments.mean_field_where_rubbing_t(far_config, far) < 0.9 * origin
    assert all(r.position_m[0] < 26.0e-3 for r in far)


def test_swimming_robot_is_settled_on_the_wall_before_it_is_timed(config):
    sim = RigSimulation(config, clot_enabled=False, clot_sample=model.ClotSample())
    sim.place_robot((0.0, 0.0, 0.0))  # released on the axis: it sinks first
    settled_after_s = experiments.settle_on_wall(sim, config, 35.0)
    assert settled_after_s < config.validation.swim_settle_max_s
    assert sim.state.position_m[2] == pytest.approx(experiments.wall_resting_height_m(config),
                                                    abs=30e-6)
    z, duration = sim.state.position_m[2], 10 / 35.0
    sim.advance(duration, RigInputs.constant(35.0))  # and stays there
    vertical_m_per_s = abs(sim.state.position_m[2] - z) / duration
    assert vertical_m_per_s < config.validation.swim_settle_speed_m_per_s


def test_swimming_speed_does_not_depend_on_a_tighter_settle_criterion(config):
    speed = experiments.swimming_speed_m_per_s(config, 35.0)
    stricter = config.replace_values({'validation.swim_settle_speed_m_per_s': 1e-6})
    assert experiments.swimming_speed_m_per_s(stricter, 35.0) == pytest.approx(speed, rel=0.02)
    assert speed > 0.0


def test_pump_flow_slows_the_settled_robot_linearly_and_stops_it_only_at_low_frequency(config):
    # Stokes flow: the settled robot's speed is a f - b Q. The paper's explanation of its
    # 20 Hz cut-off (flow against the robot) needs b Q / a near 20 Hz at 10 ml/h; here the
    # 10 ml/h flow takes off a few percent of the speed at 35 Hz (docs/model.md).
    still = experiments.swimming_speed_m_per_s(config, 35.0)
    speeds = [experiments.swimming_speed_m_per_s(config, 35.0, q) for q in (10.0, 20.0)]
    loss_10, loss_20 = still - speeds[0], still - speeds[1]
    assert loss_10 > 0.0
    assert loss_20 == pytest.approx(2.0 * loss_10, rel=0.05)
    stops_below_hz = 35.0 * loss_10 / still
    assert 0.5 < stops_below_hz < 10.0


def test_a_trial_of_two_windows_measures_each_window_on_its_own(config):
    # validation.steady_window_s (10 min of the 40-min trial) shortened to 1 s: a 2-s trial is
    # exactly its first and last window, so its mean rate is theirs
    short = config.replace_values({'validation.steady_window_s': 1.0})
    result = experiments.run_trial(short, 35.0, 2.0, 0, config.validation.flow_rate_ml_per_h)
    first, last = result.first_window_rate_mm3_per_min, result.last_window_rate_mm3_per_min
    assert math.isfinite(first) and math.isfinite(last)
    assert result.removal_rate_mm3_per_min == pytest.approx(0.5 * (first + last), rel=1e-9)
    shorter = experiments.run_trial(short, 35.0, 1.5, 0, config.validation.flow_rate_ml_per_h)
    assert math.isnan(shorter.first_window_rate_mm3_per_min)
