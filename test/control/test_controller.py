"""The rate controller's logic on a synthetic clot: seek, track, stop, step-out, stale input.

The plant is a removal curve shaped as the model's (nothing below 26 Hz, a smooth rise to a
sharp peak, a cliff above it) seen through a camera with the rig camera's volume noise
(0.23 mm³ rms per frame, 10 frames/s); the controller sees only those volumes and the
frequency it is driven at.
"""

from collections.abc import Callable
from dataclasses import replace
import math

import numpy as np
import pytest

from clot_ros.control import RateController
from clot_ros.control.controller import (
    BEYOND_REACH,
    HOLD,
    STALE_HOLD,
    STALE_STOP,
    STATE_KEYS,
    STOPPED,
)
from clot_ros.rig.parameters import RateControllerParameters

FRAME_S = 0.1
NOISE_MM3 = 0.23
PEAK_HZ = 36.5
PEAK_RATE = 1.0  # mm3/min removed at the peak


def removal_speed(frequency_hz: float) -> float:
    """mm³/min removed: 0 below 26 Hz, rising to PEAK_RATE at PEAK_HZ, a cliff above."""
    if frequency_hz <= 26.0:
        return 0.0
    if frequency_hz <= PEAK_HZ:
        return PEAK_RATE * ((frequency_hz - 26.0) / (PEAK_HZ - 26.0)) ** 1.5
    return PEAK_RATE * math.exp(-(frequency_hz - PEAK_HZ) / 0.8)


class Plant:
    """A clot removed at removal_speed(f), imaged with noise; the controller in the loop."""

    def __init__(self, config: RateControllerParameters, start_hz: float = 25.0,
                 seed: int = 1, stepped_out_above_hz: float | None = None,
                 curve: Callable[[float], float] = removal_speed) -> None:
        self.curve = curve
        self.controller = RateController(config)
        self.frequency_hz = start_hz
        self.volume_mm3 = 90.0
        self.rng = np.random.default_rng(seed)
        self.time_s = 0.0
        self.commands: list[tuple[float, float]] = []
        self.camera = True
        self.stepped_out_above_hz = stepped_out_above_hz
        self.rate_scale = 1.0  # the clot changing under the robot

    def stepped_out(self) -> bool:
        limit = self.stepped_out_above_hz
        return limit is not None and self.frequency_hz > limit

    def run(self, duration_s: float) -> None:
        for _ in range(round(duration_s / FRAME_S)):
            self.time_s = round(self.time_s + FRAME_S, 6)
            speed = 0.0 if self.stepped_out() else \
                self.rate_scale * self.curve(self.frequency_hz)
            self.volume_mm3 -= speed * FRAME_S / 60.0
            c = self.controller
            c.add_frequency(self.frequency_hz)
            if self.camera:
                c.add_volume(self.time_s, self.volume_mm3 + self.rng.normal(0.0, NOISE_MM3))
            if abs(self.time_s - round(self.time_s)) < 1e-6:
                c.add_step_out(self.time_s, self.stepped_out())
                command = c.update(self.time_s)
                if command is not None:
                    self.commands.append((self.time_s, command))
                    self.frequency_hz = command


SEEK = RateControllerParameters(control_mode='seek')


@pytest.mark.parametrize('seed', [1, 2, 3])
def test_seek_from_25_hz_converges_near_the_peak_within_ten_minutes(seed):
    plant = Plant(SEEK, seed=seed)
    plant.run(600.0)
    state = plant.controller.state()
    assert state.converged and state.phase == HOLD, state
    assert state.set_point_hz == pytest.approx(PEAK_HZ, abs=2.5)
    assert state.estimated_optimum_hz == state.set_point_hz
    assert state.key_values()['converged'] == 'true'


def _pooled_means(controller: RateController) -> dict[float, float]:
    by_frequency: dict[float, list[tuple[float, float]]] = {}
    for p in controller.points:
        weight = 1.0 / p.standard_error_mm3_per_min ** 2
        by_frequency.setdefault(round(p.frequency_hz, 6), []).append(
            (weight, p.speed_mm3_per_min))
    return {f: sum(w * v for w, v in ws) / sum(w for w, _ in ws)
            for f, ws in by_frequency.items()}


def _run_to_convergence(config: RateControllerParameters, seed: int) -> RateController:
    plant = Plant(config, seed=seed)
    c = plant.controller
    while not c.state().converged and plant.time_s < 600.0:
        plant.run(1.0)
    assert c.state().converged
    return c


@pytest.mark.parametrize('seed', [6, 7])
def test_seek_at_the_leader_converges_at_the_best_mean_with_both_neighbours_probed(seed):
    c = _run_to_convergence(replace(SEEK, seek_safe_side_z=0.0), seed)
    means = _pooled_means(c)
    chosen = c.state().set_point_hz
    assert chosen == max(means, key=lambda f: means[f])
    step = SEEK.seek_min_step_hz
    assert round(chosen - step, 6) in means and round(chosen + step, 6) in means


@pytest.mark.parametrize('seed', [6, 7, 8, 9])
def test_seek_converges_on_the_safe_side_of_the_best_mean_never_above_it(seed):
    """The cliff above the peak: the step below the best mean unless it is clearly worse."""
    c = _run_to_convergence(SEEK, seed)
    means = _pooled_means(c)
    leader = max(means, key=lambda f: means[f])
    step = SEEK.seek_min_step_hz
    assert c.state().set_point_hz in (leader, round(leader - step, 6))
    assert c.state().set_point_hz <= PEAK_HZ + step
    assert c.state().estimated_optimum_hz == c.state().set_point_hz


def test_seek_converges_below_the_leader_when_the_step_below_is_as_good():
    """A flat top: the leader and the step below it remove the same.

    The hold takes the lower one (off the cliff); with seek_safe_side_z = 0, the leader.
    """
    def flat_top(frequency_hz: float) -> float:
        return min(removal_speed(frequency_hz), 0.7 * PEAK_RATE)  # flat 34.3-36.8 Hz
    step = SEEK.seek_min_step_hz
    for z in (0.0, SEEK.seek_safe_side_z):
        plant = Plant(replace(SEEK, seek_safe_side_z=z), seed=22, curve=flat_top)
        plant.run(600.0)
        assert plant.controller.state().converged
        means = _pooled_means(plant.controller)
        leader = max(means, key=lambda f: means[f])
        assert 34.3 <= leader - step and leader <= 36.8  # both on the flat top
        expected = leader if z == 0.0 else round(leader - step, 6)
        assert plant.controller.state().set_point_hz == expected


def test_seek_started_above_the_peak_climbs_down_to_it():
    plant = Plant(SEEK, start_hz=40.0, seed=4)
    plant.run(600.0)
    state = plant.controller.state()
    assert state.converged
    assert state.set_point_hz == pytest.approx(PEAK_HZ, abs=2.5)


def test_seek_stays_within_the_frequency_bounds():
    config = replace(SEEK, min_frequency_hz=27.0, max_frequency_hz=33.0)
    plant = Plant(config, seed=5)
    plant.run(600.0)
    assert plant.commands
    assert all(27.0 <= f <= 33.0 for _, f in plant.commands)
    assert plant.controller.state().set_point_hz == pytest.approx(33.0, abs=1.0)


def test_track_holds_half_the_best_rate_on_the_rising_side():
    target = -0.5 * PEAK_RATE
    plant = Plant(replace(SEEK, control_mode='track', target_rate_mm3_per_min=target), seed=6)
    plant.run(600.0)
    start = plant.volume_mm3
    plant.run(600.0)
    achieved = (plant.volume_mm3 - start) / 10.0
    assert achieved == pytest.approx(target, rel=0.2)
    assert plant.frequency_hz < PEAK_HZ


def test_track_reports_a_target_beyond_the_optimum_instead_of_chasing_it():
    config = replace(SEEK, control_mode='track', target_rate_mm3_per_min=-3.0 * PEAK_RATE)
    plant = Plant(config, seed=7)
    plant.run(900.0)
    state = plant.controller.state()
    assert state.phase == BEYOND_REACH and state.level == 'warn', state
    assert 'beyond reach' in state.message
    assert not state.converged
    assert plant.frequency_hz <= PEAK_HZ + 1.5  # it came back from the cliff


def test_stop_at_volume_ratio_stops_rubbing():
    plant = Plant(replace(SEEK, stop_at_volume_ratio=0.99), seed=8)
    plant.run(900.0)
    state = plant.controller.state()
    assert state.phase == STOPPED and state.set_point_hz == 0.0
    assert plant.commands[-1][1] == 0.0
    assert plant.volume_mm3 / 90.0 > 0.98  # it stopped close to the ratio


def test_stale_camera_holds_then_stops_then_resumes():
    config = replace(SEEK, stale_hold_s=5.0, stale_stop_s=30.0)
    plant = Plant(config, seed=9)
    plant.run(120.0)
    before = plant.frequency_hz
    plant.camera = False
    plant.run(10.0)
    assert plant.controller.phase == STALE_HOLD
    assert plant.frequency_hz == before and plant.controller.state().level == 'warn'
    plant.run(25.0)
    assert plant.controller.phase == STALE_STOP
    assert plant.frequency_hz == 0.0 and plant.controller.state().level == 'error'
    plant.camera = True
    plant.run(5.0)
    assert plant.frequency_hz > 0.0 and plant.controller.phase not in (STALE_STOP, STALE_HOLD)


def test_step_out_sets_a_limit_below_the_step_out_frequency():
    plant = Plant(SEEK, seed=10, stepped_out_above_hz=32.0)
    plant.run(600.0)
    state = plant.controller.state()
    assert all(f <= 32.0 for t, f in plant.commands if t > 300.0)
    assert state.set_point_hz is not None and state.set_point_hz <= 32.0
    assert 'step-out' in state.message and state.level == 'warn'


def test_off_commands_nothing():
    plant = Plant(RateControllerParameters(), seed=11)
    plant.run(120.0)
    assert plant.commands == []
    assert plant.controller.state().phase == 'idle'


def test_inconsistent_settings_are_refused_in_one_line():
    with pytest.raises(ValueError, match='min_frequency_hz 40 is above max_frequency_hz 30'):
        RateController(replace(SEEK, min_frequency_hz=40.0, max_frequency_hz=30.0))


def test_converged_seek_notices_a_collapse_of_the_removal_and_seeks_again():
    plant = Plant(SEEK, seed=12)
    plant.run(600.0)
    assert plant.controller.state().converged
    plant.run(900.0)  # a long hold: each held point is measured on its own window
    held = len(plant.commands)
    plant.rate_scale = 1.0 / 3.0  # the clot changed: rubbing removes a third of what it did
    plant.run(200.0)
    assert len(plant.commands) > held  # it left the old optimum
    assert 'seeking again' in plant.controller.state().message or \
        plant.controller.phase != HOLD


def test_converged_seek_holds_while_the_clot_is_slowly_used_up():
    """The removal declines a few % a minute as the clot shrinks: no reason to seek again."""
    plant = Plant(SEEK, seed=12)
    plant.run(600.0)
    assert plant.controller.state().converged
    held = len(plant.commands)
    for _ in range(20):  # 20 minutes, down to 36 % of the removal
        plant.rate_scale *= 0.95
        plant.run(60.0)
    assert len(plant.commands) == held
    assert plant.controller.phase == HOLD


def test_track_does_not_take_noise_at_the_curves_foot_for_an_optimum():
    """At 25 Hz nothing is removed: a noisy 'drop' there must not become a ceiling."""
    config = replace(SEEK, control_mode='track', target_rate_mm3_per_min=-0.5 * PEAK_RATE)
    for seed in (13, 14, 15):
        plant = Plant(config, seed=seed)
        plant.run(900.0)
        assert plant.frequency_hz > 30.0, (seed, plant.commands)


def test_the_state_keys_are_those_the_state_reports():
    """STATE_KEYS (what protocols may read from /controller/state) is key_values()'s keys."""
    state = RateController(RateControllerParameters(control_mode='seek')).state()
    assert tuple(state.key_values()) == STATE_KEYS
