"""The paper's experiments run on the model: removal-rate sweep, swimming, step-out, lysis.

These are the measurements behind ``clot-ros sweep``, ``clot-ros validate`` and
``clot-ros calibrate``. Each one is a plain simulation of the rig, measured the way the paper
measures it (volume change over the trial, speed in still fluid, loss of synchrony).
"""

from collections.abc import Callable, Sequence
from dataclasses import dataclass
import math

import numpy as np

from clot_ros.physics import averaging, magnets, model
from clot_ros.physics import kernels as kn
from clot_ros.physics.config import RigConfig
from clot_ros.physics.simulation import RigInputs, RigSimulation
from clot_ros.units import SECONDS_PER_MINUTE

Progress = Callable[[int, int], None]
# Time the robot gets to settle on the wall and lock to the field before a free-swimming
# measurement starts, as a number of turns of the magnets.
SETTLE_TURNS = 10
# Bisection resolution of the step-out search (Hz).
STEP_OUT_RESOLUTION_HZ = 0.05
# Mean rotation rate / field rate above which the robot counts as synchronous.
SYNCHRONY_RATIO = 0.98
STEP_OUT_SEARCH_HZ = (1.0, 400.0)


@dataclass(frozen=True)
class SweepPoint:
    frequency_hz: float
    removal_rate_mm3_per_min: float
    removal_rate_sd: float
    trial_rates_mm3_per_min: tuple[float, ...]

    def as_json(self) -> dict[str, float]:
        return {'frequency_hz': self.frequency_hz,
                'removal_rate_mm3_per_min': self.removal_rate_mm3_per_min,
                'removal_rate_sd': self.removal_rate_sd}


@dataclass(frozen=True)
class TrialResult:
    """What one trial measures: mean removal rate, final volume and final robot state."""

    removal_rate_mm3_per_min: float   # mean over the trial, negative = shrinking
    volume_ratio: float               # v(t_f) / v0
    stepped_out: bool                 # at t_f
    in_contact: bool                  # at t_f: the tail tip on the clot
    # the head centre at t_f (m, frame catheter): where the robot rubs (field check)
    position_m: tuple[float, float, float] = (math.nan, math.nan, math.nan)
    # mean removal rate over the first and the last validation.steady_window_s of the trial
    # (mm³/min; NaN for trials shorter than two windows): is the rate steady?
    first_window_rate_mm3_per_min: float = math.nan
    last_window_rate_mm3_per_min: float = math.nan


def run_trial(config: RigConfig, frequency_hz: float, duration_s: float, seed: int,
              flow_rate_ml_per_h: float, concentration_iu_per_ml: float = 0.0,
              clot_sample: model.ClotSample | None = None,
              integration: averaging.Integration = 'full') -> TrialResult:
    """One trial from t = 0 under constant inputs (clot of ``seed``, or ``clot_sample``)."""
    sim = RigSimulation(config, seed=seed, clot_sample=clot_sample)
    start = sim.state.clot_volume_mm3
    inputs = RigInputs.constant(frequency_hz, flow_rate_ml_per_h, concentration_iu_per_ml)
    window = config.validation.steady_window_s
    first = last = math.nan
    if duration_s >= 2.0 * window:  # the first and the last window measured on their own
        first_end = averaging.advance(sim, window, inputs, integration).clot_volume_mm3
        averaging.advance(sim, duration_s - 2.0 * window, inputs, integration)
        last_start = sim.state.clot_volume_mm3
        state = averaging.advance(sim, window, inputs, integration)
        first = (first_end - start) / window * SECONDS_PER_MINUTE
        last = (state.clot_volume_mm3 - last_start) / window * SECONDS_PER_MINUTE
    else:
        state = averaging.advance(sim, duration_s, inputs, integration)
    return TrialResult(
        removal_rate_mm3_per_min=(state.clot_volume_mm3 - start) / duration_s
        * SECONDS_PER_MINUTE,
        volume_ratio=state.clot_volume_mm3 / start, stepped_out=state.stepped_out,
        in_contact=state.in_contact,
        position_m=(float(state.position_m[0]), float(state.position_m[1]),
                    float(state.position_m[2])),
        first_window_rate_mm3_per_min=first, last_window_rate_mm3_per_min=last)


def trial_removal_rate(config: RigConfig, frequency_hz: float, duration_s: float, seed: int,
                       flow_rate_ml_per_h: float, concentration_iu_per_ml: float = 0.0,
                       clot_sample: model.ClotSample | None = None,
                       integration: averaging.Integration = 'full') -> float:
    """Mean removal rate (mm³/min, negative = shrinking) of one trial from t = 0."""
    return run_trial(config, frequency_hz, duration_s, seed, flow_rate_ml_per_h,
                     concentration_iu_per_ml, clot_sample,
                     integration).removal_rate_mm3_per_min


@dataclass(frozen=True)
class Trial:
    """One trial's inputs: a pure function of these and the config (its clot: ``seed``)."""

    frequency_hz: float
    duration_s: float
    seed: int
    flow_rate_ml_per_h: float
    concentration_iu_per_ml: float = 0.0
    nominal_clot: bool = False        # the clot without variability (seed unused)
    integration: averaging.Integration = 'full'


def run_trial_of(config: RigConfig, trial: Trial) -> TrialResult:
    """Run one :class:`Trial` (what a Dask worker calls)."""
    return run_trial(config, trial.frequency_hz, trial.duration_s, trial.seed,
                     trial.flow_rate_ml_per_h, trial.concentration_iu_per_ml,
                     model.ClotSample() if trial.nominal_clot else None, trial.integration)


# Runs trials and returns their results in order: serially here, on Dask in the commands.
TrialRunner = Callable[[RigConfig, Sequence[Trial]], list[TrialResult]]


def serial_runner(progress: Progress | None = None) -> TrialRunner:
    """Return a runner of trials one after another in this process."""
    def run(config: RigConfig, trials: Sequence[Trial]) -> list[TrialResult]:
        results = []
        for trial in trials:
            results.append(run_trial_of(config, trial))
            if progress is not None:
                progress(len(results), len(trials))
        return results
    return run


def _mean_sd(values: Sequence[float]) -> tuple[float, float]:
    arr = np.asarray(values, dtype=np.float64)
    sd = float(np.std(arr, ddof=1)) if arr.size > 1 else 0.0
    return float(np.mean(arr)), sd


def sweep_trials(frequencies_hz: Sequence[float], duration_s: float, trials: int, seed: int,
                 flow_rate_ml_per_h: float, concentration_iu_per_ml: float = 0.0,
                 integration: averaging.Integration = 'full') -> list[Trial]:
    """Return the trials of a sweep, frequency-major: trial k of each frequency uses seed + k."""
    return [Trial(float(f), duration_s, seed + k, flow_rate_ml_per_h, concentration_iu_per_ml,
                  integration=integration)
            for f in frequencies_hz for k in range(trials)]


def sweep_points(frequencies_hz: Sequence[float], trials: int,
                 results: Sequence[TrialResult]) -> list[SweepPoint]:
    """Group the results of :func:`sweep_trials` (same order) into one point per frequency."""
    points = []
    for i, frequency in enumerate(frequencies_hz):
        rates = [r.removal_rate_mm3_per_min for r in results[i * trials:(i + 1) * trials]]
        mean, sd = _mean_sd(rates)
        points.append(SweepPoint(float(frequency), mean, sd, tuple(rates)))
    return points


def sweep(config: RigConfig, frequencies_hz: Sequence[float], duration_s: float, trials: int,
          seed: int, flow_rate_ml_per_h: float, concentration_iu_per_ml: float = 0.0,
          progress: Progress | None = None, integration: averaging.Integration = 'full',
          runner: TrialRunner | None = None) -> list[SweepPoint]:
    """Sweep the removal rate over frequency; trial k of each frequency uses seed + k."""
    run = serial_runner(progress) if runner is None else runner
    results = run(config, sweep_trials(frequencies_hz, duration_s, trials, seed,
                                       flow_rate_ml_per_h, concentration_iu_per_ml,
                                       integration))
    return sweep_points(frequencies_hz, trials, results)


def nominal_removal_rates(config: RigConfig, frequencies_hz: Sequence[float],
                          duration_s: float, flow_rate_ml_per_h: float,
                          integration: averaging.Integration = 'full',
                          runner: TrialRunner | None = None) -> np.ndarray:
    """Return the removal rates (mm³/min) of the nominal clot (no variability)."""
    run = serial_runner() if runner is None else runner
    results = run(config, [Trial(float(f), duration_s, 0, flow_rate_ml_per_h,
                                 nominal_clot=True, integration=integration)
                           for f in frequencies_hz])
    return np.array([r.removal_rate_mm3_per_min for r in results])


def mean_field_at_origin_t(config: RigConfig) -> float:
    """Mean |B| over a turn of the magnets at the rig centre (T)."""
    return magnets.mean_field_magnitude_t(model.magnet_pair(config))


def mean_field_where_rubbing_t(config: RigConfig, results: Sequence[TrialResult]) -> float:
    """Mean |B| over a turn at the head centre where the robot rubs (T).

    ``results``: rubbing trials; the head's position at the end of each trial whose tip is on
    the clot (all of them if none is) is where the robot rubs that clot; the field there is
    averaged over a turn of the magnets, then over the trials.
    """
    rubbing = [r for r in results if r.in_contact] or list(results)
    if not rubbing:
        raise ValueError('no trials to locate the rubbing robot')
    pair = model.magnet_pair(config)
    return float(np.mean([magnets.mean_field_magnitude_t(pair, r.position_m)
                          for r in rubbing]))


def _free_swimmer(config: RigConfig, z_m: float = 0.0) -> RigSimulation:
    """Return a robot in still fluid, without clot, under the rig centre at height ``z_m``."""
    sim = RigSimulation(config, clot_enabled=False, clot_sample=model.ClotSample())
    sim.place_robot((0.0, 0.0, z_m))
    return sim


def wall_resting_height_m(config: RigConfig) -> float:
    """Return z of the head centre resting on the catheter's bottom (head touching the wall)."""
    return -(config.catheter.radius_m - 0.5 * config.robot.head_diameter_m)


def settle_on_wall(sim: RigSimulation, config: RigConfig, frequency_hz: float,
                   flow_rate_ml_per_h: float = 0.0) -> float:
    """Advance turn by turn until the robot has settled; return the settling time (s).

    Settled: at least SETTLE_TURNS turns (to lock to the field) and the head's mean vertical
    speed over the last turn below ``validation.swim_settle_speed_m_per_s``; at most
    ``validation.swim_settle_max_s`` (then the robot is taken as it is).
    """
    v = config.validation
    turn = 1.0 / frequency_hz
    inputs = RigInputs.constant(frequency_hz, flow_rate_ml_per_h)
    elapsed, turns = 0.0, 0
    while elapsed < v.swim_settle_max_s:
        z0 = sim.state.position_m[2]
        sim.advance(turn, inputs)
        elapsed += turn
        turns += 1
        vertical = abs(sim.state.position_m[2] - z0) / turn
        if turns >= SETTLE_TURNS and vertical < v.swim_settle_speed_m_per_s:
            break
    return elapsed


def swimming_speed_m_per_s(config: RigConfig, frequency_hz: float,
                           flow_rate_ml_per_h: float = 0.0) -> float:
    """Mean axial speed of the robot settled on the catheter's bottom (still fluid by default).

    The robot starts resting on the wall under the rig centre (where gravity puts it, and
    where the magnets' gradient force vanishes), settles (:func:`settle_on_wall`), then its
    axial displacement is timed over the whole turns that fit in ``validation.swim_duration_s``
    (at least one). With ``flow_rate_ml_per_h`` the syringe pump's flow runs against it (-x),
    as in every trial of the paper.
    """
    sim = _free_swimmer(config, wall_resting_height_m(config))
    settle_on_wall(sim, config, frequency_hz, flow_rate_ml_per_h)
    duration = max(1, round(config.validation.swim_duration_s * frequency_hz)) / frequency_hz
    start = sim.state.position_m[0]
    sim.advance(duration, RigInputs.constant(frequency_hz, flow_rate_ml_per_h))
    return float((sim.state.position_m[0] - start) / duration)


def rotation_ratio(config: RigConfig, frequency_hz: float) -> float:
    """Mean |Ω_x| of the free robot divided by the field's rotation rate."""
    sim = _free_swimmer(config)
    inputs = RigInputs.constant(frequency_hz)
    sim.advance(SETTLE_TURNS / frequency_hz, inputs)
    q0 = sim.state.orientation_xyzw
    turns = 0.0
    duration = config.validation.swim_duration_s
    n_chunks = max(1, int(math.ceil(duration * frequency_hz * 4)))
    previous = _roll_angle(q0)
    for _ in range(n_chunks):
        sim.advance(duration / n_chunks, inputs)
        angle = _roll_angle(sim.state.orientation_xyzw)
        step = (angle - previous + math.pi) % (2.0 * math.pi) - math.pi
        turns += step
        previous = angle
    return abs(turns) / (2.0 * math.pi * frequency_hz * duration)


def _roll_angle(q: np.ndarray) -> float:
    """Angle of the body y axis (the head's moment) about lab x."""
    rot = np.empty((3, 3))
    kn.quat_to_matrix(np.asarray(q, dtype=np.float64), rot)
    return math.atan2(rot[2, 1], rot[1, 1])


def step_out_frequency_hz(config: RigConfig) -> float:
    """Lowest frequency at which the free robot no longer follows the field (bisection)."""
    low, high = STEP_OUT_SEARCH_HZ
    if rotation_ratio(config, high) >= SYNCHRONY_RATIO:
        return high
    while high - low > STEP_OUT_RESOLUTION_HZ:
        mid = 0.5 * (low + high)
        if rotation_ratio(config, mid) >= SYNCHRONY_RATIO:
            low = mid
        else:
            high = mid
    return 0.5 * (low + high)


def rubbing_step_out_estimate_hz(config: RigConfig,
                                 free_step_out_hz: float | None = None) -> float:
    """Step-out of the robot rubbing the clot, from the free one and the rubbing film (Hz).

    The free robot steps out where its rotational drag D_free takes the whole magnetic
    torque, m |B| = 2π f_s D_free; rubbing adds the film's drag D_film
    (:func:`model.rubbing_film_drag_n_m_s`), so f_s,rub = m |B| / (2π (D_free + D_film)),
    with |B| the mean over a turn at the rig centre (an estimate: the field over a turn is an
    ellipse, 3.6-7.1 mT, and the contact's own friction torque is left out, ~1 % of m |B|).
    ``free_step_out_hz`` defaults to :func:`step_out_frequency_hz` (the measured one).
    """
    free = step_out_frequency_hz(config) if free_step_out_hz is None else free_step_out_hz
    torque = model.robot_properties(config).moment_a_m2 * mean_field_at_origin_t(config)
    film = model.rubbing_film_drag_n_m_s(config)
    return 1.0 / (1.0 / free + 2.0 * math.pi * film / torque)


def adler_mean_rate_hz(drive_hz: float, step_out_hz: float) -> float:
    """Mean rotation rate of an overdamped rotor driven at ``drive_hz`` (Hz; Adler 1946).

    Locked below its step-out; above it, it phase-slips and turns on average at
    f - sqrt(f² - f_s²) (Helgesen et al., PRL 1990): 35.6 Hz driven at 45 Hz with f_s = 44.
    """
    f, fs = abs(drive_hz), abs(step_out_hz)
    if f <= fs:
        return f
    return f - math.sqrt(f * f - fs * fs)


def lysis_trials(config: RigConfig, trials: int, seed: int, duration_s: float,
                 integration: averaging.Integration = 'full') -> list[Trial]:
    """Group 1: full-dose streptokinase at the reference flow, magnets still; seeds seed + k."""
    lys = config.lysis
    return [Trial(0.0, duration_s, seed + k, lys.reference_flow_rate_ml_per_h,
                  lys.reference_concentration_iu_per_ml, integration=integration)
            for k in range(trials)]


def frequency_grid(start_hz: float, stop_hz: float, step_hz: float) -> list[float]:
    """start, start + step, ... up to stop inclusive (robust to rounding)."""
    count = int(math.floor((stop_hz - start_hz) / step_hz + 1e-9)) + 1
    return [round(start_hz + k * step_hz, 9) for k in range(max(count, 0))]
