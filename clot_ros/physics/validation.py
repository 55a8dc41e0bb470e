"""The checks of the model against the paper, on calibration clots and on held-out clots.

Each check is a simulation measured as the paper measured it (docs/model.md, "Validation"):
a value of the model, the paper's value and a tolerance, ``ok`` when
``|model - paper| <= tolerance``. Where the paper gives a range rather than a value (the
ratios 30/35 and 40/35 Hz, the spreads, the steady rate) the "paper" value is the range's
centre and the tolerance its half-width. Checks marked ``prediction`` compare with numbers
the calibration never fits (the representative trials at 30 and 40 Hz, Fig. 8): they test the
model out of sample in frequency, as the held-out clots test it out of sample in clots.

The trials are ``validation.duration_s`` long (the experiment's 40 minutes), on the clots of
seeds ``validation.seed`` ... (the calibration clots) and ``validation.heldout_seed`` ...
(never fitted). The clot-independent checks (field at the rig centre, step-out, swimming,
zero input) are computed once and reported in both columns.
"""

from collections.abc import Callable, Sequence
from dataclasses import dataclass
import math
from typing import Any

import numpy as np

from clot_ros.physics import experiments, paper
from clot_ros.physics.averaging import Integration
from clot_ros.physics.config import RigConfig
from clot_ros.physics.experiments import Progress, SweepPoint, Trial, TrialResult, TrialRunner
from clot_ros.physics.simulation import RigInputs, RigSimulation
from clot_ros.units import SECONDS_PER_MINUTE

# The paper's 5.5 mT is "the field at the robot" while it rubs (Fig. 9 caption); the robot is
# located at the end of each clot's rubbing trial at the paper's peak frequency.
RUBBING_FIELD_FREQUENCY_HZ = paper.RUBBING_FREQUENCY_HZ
# Frequencies at which the paper reports negligible removal ("at and below 20 Hz", "at and
# above 45 Hz"); the model is checked at each and the largest |rate| is reported.
LOW_FREQUENCIES_HZ = (10.0, 15.0, paper.NEGLIGIBLE_AT_OR_BELOW_HZ)
HIGH_FREQUENCIES_HZ = (paper.NEGLIGIBLE_AT_OR_ABOVE_HZ, 50.0, 55.0)
# 25 Hz: "no significant difference from lysis"; checked on its own, with a wider tolerance
# than the negligible edges (validation.removal_25hz_tolerance_mm3_per_min)
SHOULDER_FREQUENCY_HZ = 25.0
# 30 and 40 Hz: the representative trials of Fig. 8 (predictions, never fitted)
PREDICTED_FREQUENCIES_HZ = (30.0, 40.0)
ZERO_INPUT_DURATION_S = 10.0
# Checks whose result does not depend on the clot: computed once, reported in both columns.
CLOT_INDEPENDENT = ('mean_field_at_origin_t', 'step_out_frequency_hz',
                    'swimming_speed_35hz_m_per_s', 'zero_input_volume_change_mm3')


@dataclass(frozen=True)
class Reference:
    """What a check compares with: the paper's value (or a range's centre) and a tolerance."""

    paper: float
    tolerance: float
    prediction: bool = False      # compared with numbers the calibration never fits
    source: str = ''              # where the paper's value comes from

    @classmethod
    def of_range(cls, low: float, high: float, prediction: bool = False,
                 source: str = '') -> 'Reference':
        return cls(0.5 * (low + high), 0.5 * (high - low), prediction, source)

    def passes(self, model: float) -> bool:
        return bool(abs(model - self.paper) <= self.tolerance)


@dataclass(frozen=True)
class ClotSet:
    """The clots of seeds ``seed`` ... ``seed + trials - 1``."""

    seed: int
    trials: int

    @property
    def last_seed(self) -> int:
        return self.seed + self.trials - 1

    def overlaps(self, other: 'ClotSet') -> bool:
        return self.seed <= other.last_seed and other.seed <= self.last_seed

    def text(self) -> str:
        seeds = f'seed {self.seed}' if self.trials == 1 else f'seeds {self.seed}-{self.last_seed}'
        return f'{seeds}, {self.trials} clot{"s" if self.trials > 1 else ""}'

    def as_json(self) -> dict[str, int]:
        return {'first_seed': self.seed, 'last_seed': self.last_seed, 'trials': self.trials}


def removal_check_name(frequency_hz: float) -> str:
    return f'removal_rate_{frequency_hz:g}hz_mm3_per_min'


def ratio_check_name(frequency_hz: float) -> str:
    return f'removal_ratio_{frequency_hz:g}_to_{paper.RUBBING_FREQUENCY_HZ:g}hz'


def references(config: RigConfig) -> dict[str, Reference]:
    """Check name -> what it compares with, in the order of the report."""
    v = config.validation
    table_i = f'Table I (n = {paper.TABLE_I_TRIALS})'
    refs = {
        'mean_field_at_robot_t': Reference(paper.MEAN_FIELD_T, v.field_tolerance_t,
                                           source='Section III: the field at the robot'),
        'mean_field_at_origin_t': Reference(paper.MEAN_FIELD_T, v.field_tolerance_t,
                                            source='Section III'),
        'step_out_frequency_hz': Reference(paper.STEP_OUT_HZ, v.step_out_tolerance_hz,
                                           source='Section III, measured'),
        'swimming_speed_35hz_m_per_s': Reference(paper.SWIM_SPEED_M_PER_S,
                                                 v.swim_speed_tolerance_m_per_s,
                                                 source='Section III, measured'),
        removal_check_name(paper.RUBBING_FREQUENCY_HZ): Reference(
            paper.RUBBING_MEAN_MM3_PER_MIN, paper.RUBBING_SD_MM3_PER_MIN,
            source=f'{table_i}: mean +- SD'),
    }
    for frequency in PREDICTED_FREQUENCIES_HZ:
        refs[removal_check_name(frequency)] = Reference(
            paper.REPRESENTATIVE_TRIALS_MM3_PER_MIN[frequency],
            v.removal_tolerance_mm3_per_min, prediction=True,
            source='Fig. 8: one representative trial')
    low, high = v.removal_ratio_bounds
    for frequency in PREDICTED_FREQUENCIES_HZ:
        trials = paper.REPRESENTATIVE_TRIALS_MM3_PER_MIN
        refs[ratio_check_name(frequency)] = Reference.of_range(
            low, high, prediction=True,
            source=f'representative trials: {trials[frequency] / trials[35.0]:.2f} of the '
                   '35 Hz trial (Figs. 6, 8)')
    refs['peak_removal_frequency_hz'] = Reference(paper.PEAK_HZ, v.peak_tolerance_hz,
                                                  source='Section III')
    refs['removal_at_or_below_20hz_mm3_per_min'] = Reference(
        0.0, v.negligible_removal_mm3_per_min, source='Section III: negligible')
    refs[removal_check_name(SHOULDER_FREQUENCY_HZ)] = Reference(
        0.0, v.removal_25hz_tolerance_mm3_per_min,
        source='Section III: not significantly above lysis')
    refs['removal_at_or_above_45hz_mm3_per_min'] = Reference(
        0.0, v.negligible_removal_mm3_per_min, source='Section III: negligible')
    refs['removal_spread_35hz'] = Reference.of_range(
        *v.removal_spread_bounds,
        source=f'{table_i}: SD / |mean| = '
               f'{paper.RUBBING_SD_MM3_PER_MIN / -paper.RUBBING_MEAN_MM3_PER_MIN:.2f}')
    refs['lysis_rate_mm3_per_min'] = Reference(paper.LYSIS_MEAN_MM3_PER_MIN,
                                               v.lysis_tolerance_mm3_per_min,
                                               source=f'{table_i}: mean +- SD')
    refs['lysis_spread'] = Reference.of_range(
        *v.lysis_spread_bounds,
        source=f'{table_i}: SD / |mean| = '
               f'{paper.LYSIS_SD_MM3_PER_MIN / -paper.LYSIS_MEAN_MM3_PER_MIN:.2f}')
    refs['steady_rate_ratio_35hz'] = Reference(
        1.0, v.steady_rate_tolerance,
        source='Fig. 7: "constant rates of change"; last / first window')
    refs['zero_input_volume_change_mm3'] = Reference(0.0, 0.0, source='Fig. 7: zero input')
    return refs


def validation_frequencies(config: RigConfig) -> list[float]:
    """Return the sweep grid of config validation, the peak's neighbourhood, the checks' own."""
    v = config.validation
    grid = experiments.frequency_grid(v.sweep_start_hz, v.sweep_stop_hz, v.sweep_step_hz)
    return sorted({*grid, *v.peak_frequencies_hz, *LOW_FREQUENCIES_HZ, *HIGH_FREQUENCIES_HZ,
                   *PREDICTED_FREQUENCIES_HZ, SHOULDER_FREQUENCY_HZ,
                   paper.RUBBING_FREQUENCY_HZ})


@dataclass(frozen=True)
class ClotChecks:
    """The clot-dependent checks of one set of clots, and its removal curve."""

    clots: ClotSet
    values: dict[str, float]          # check name -> model value
    points: list[SweepPoint]          # the trial-mean removal curve
    volume_ratios: dict[str, float]   # v(40 min) / v0: rubbing at 35 Hz, lysis


def clot_trials(config: RigConfig, clots: ClotSet, frequencies: Sequence[float],
                integration: Integration, duration_s: float | None = None) -> list[Trial]:
    """Return the removal sweep of ``clots`` over ``frequencies``, then their lysis trials."""
    v = config.validation
    duration = v.duration_s if duration_s is None else duration_s
    sweep = experiments.sweep_trials(frequencies, duration, clots.trials, clots.seed,
                                     v.flow_rate_ml_per_h, integration=integration)
    lysis = experiments.lysis_trials(config, clots.trials, clots.seed, v.lysis_duration_s,
                                     integration)
    return [*sweep, *lysis]


def _spread(values: Sequence[float]) -> float:
    """SD / |mean| of the trials (0 for one trial)."""
    arr = np.asarray(values, dtype=np.float64)
    if arr.size < 2 or float(np.mean(arr)) == 0.0:
        return 0.0
    return float(np.std(arr, ddof=1) / abs(np.mean(arr)))


def _steady_ratio(results: Sequence[TrialResult]) -> float:
    """Mean rate of the last window over that of the first (NaN for short trials)."""
    first = float(np.mean([r.first_window_rate_mm3_per_min for r in results]))
    last = float(np.mean([r.last_window_rate_mm3_per_min for r in results]))
    if not (math.isfinite(first) and math.isfinite(last)) or first == 0.0:
        return math.nan
    return last / first


def clot_checks_of(config: RigConfig, clots: ClotSet, frequencies: Sequence[float],
                   results: Sequence[TrialResult]) -> ClotChecks:
    """Measure the clot-dependent checks from the results of :func:`clot_trials`.

    ``frequencies`` must hold 30, 35 and 40 Hz and at least one of the low and of the high
    frequencies (25 Hz's check is NaN without it); the peak is the fastest removal among those
    within the validation sweep's range (validation.sweep_start_hz ... sweep_stop_hz).
    """
    v = config.validation
    n = clots.trials
    sweep_count = len(frequencies) * n
    points = experiments.sweep_points(frequencies, n, results[:sweep_count])
    lysis_results = results[sweep_count:sweep_count + n]
    lysis = [r.removal_rate_mm3_per_min for r in lysis_results]
    by_frequency = {p.frequency_hz: p for p in points}
    low = [abs(by_frequency[f].removal_rate_mm3_per_min) for f in LOW_FREQUENCIES_HZ
           if f in by_frequency]
    high = [abs(by_frequency[f].removal_rate_mm3_per_min) for f in HIGH_FREQUENCIES_HZ
            if f in by_frequency]
    needed = [*PREDICTED_FREQUENCIES_HZ, paper.RUBBING_FREQUENCY_HZ]
    if not low or not high or any(f not in by_frequency for f in needed):
        raise ValueError('the frequencies must hold 30, 35 and 40 Hz and at least one low '
                         f'{LOW_FREQUENCIES_HZ} and one high {HIGH_FREQUENCIES_HZ} frequency')
    index = list(frequencies).index(paper.RUBBING_FREQUENCY_HZ)
    rubbing = results[index * n:(index + 1) * n]
    in_range = [p for p in points
                if v.sweep_start_hz - 1e-9 <= p.frequency_hz <= v.sweep_stop_hz + 1e-9]
    peak = by_frequency[paper.RUBBING_FREQUENCY_HZ]
    values = {'mean_field_at_robot_t': experiments.mean_field_where_rubbing_t(config, rubbing),
              removal_check_name(paper.RUBBING_FREQUENCY_HZ): peak.removal_rate_mm3_per_min}
    for frequency in PREDICTED_FREQUENCIES_HZ:
        values[removal_check_name(frequency)] = by_frequency[frequency].removal_rate_mm3_per_min
    for frequency in PREDICTED_FREQUENCIES_HZ:
        rate = by_frequency[frequency].removal_rate_mm3_per_min
        values[ratio_check_name(frequency)] = (
            rate / peak.removal_rate_mm3_per_min if peak.removal_rate_mm3_per_min != 0.0
            else math.nan)
    values['peak_removal_frequency_hz'] = min(
        in_range, key=lambda p: p.removal_rate_mm3_per_min).frequency_hz
    values['removal_at_or_below_20hz_mm3_per_min'] = max(low)
    shoulder = by_frequency.get(SHOULDER_FREQUENCY_HZ)
    values[removal_check_name(SHOULDER_FREQUENCY_HZ)] = (
        math.nan if shoulder is None else shoulder.removal_rate_mm3_per_min)
    values['removal_at_or_above_45hz_mm3_per_min'] = max(high)
    values['removal_spread_35hz'] = _spread(peak.trial_rates_mm3_per_min)
    values['lysis_rate_mm3_per_min'] = float(np.mean(lysis))
    values['lysis_spread'] = _spread(lysis)
    values['steady_rate_ratio_35hz'] = _steady_ratio(rubbing)
    # lysis recedes uniformly: its 40-minute ratio from its rate and the clot's volume
    v0 = float(np.mean([r.removal_rate_mm3_per_min * v.lysis_duration_s / SECONDS_PER_MINUTE
                        / (r.volume_ratio - 1.0) for r in lysis_results
                        if r.volume_ratio != 1.0] or [paper.INITIAL_VOLUME_MM3]))
    volume_ratios = {
        'rubbing_35hz': float(np.mean([r.volume_ratio for r in rubbing])),
        'lysis': 1.0 + values['lysis_rate_mm3_per_min'] * paper.TRIAL_DURATION_S
        / SECONDS_PER_MINUTE / v0,
    }
    return ClotChecks(clots, values, points, volume_ratios)


def run_clot_checks(config: RigConfig, sets: Sequence[ClotSet],
                    frequencies: Sequence[float] | None = None,
                    runner: TrialRunner | None = None, progress: Progress | None = None,
                    integration: Integration = 'averaged',
                    duration_s: float | None = None) -> list[ClotChecks]:
    """Measure the clot-dependent checks of each set of clots (one batch of ``runner``)."""
    freqs = validation_frequencies(config) if frequencies is None else sorted(frequencies)
    batches = [clot_trials(config, clots, freqs, integration, duration_s) for clots in sets]
    run = experiments.serial_runner(progress) if runner is None else runner
    results = run(config, [t for batch in batches for t in batch])
    out, offset = [], 0
    for clots, batch in zip(sets, batches):
        out.append(clot_checks_of(config, clots, freqs, results[offset:offset + len(batch)]))
        offset += len(batch)
    return out


# The pinned held-out curve (test/physics/test_heldout_curve.py): the paper's simulation
# length (the model's fast regression), the checks' 30/35/40 Hz, the peak's neighbourhood,
# and the nearest "negligible" frequencies.
PINNED_CURVE_FREQUENCIES_HZ = (20.0, 30.0, 33.0, 34.0, 35.0, 36.0, 37.0, 38.0, 40.0, 45.0)
PINNED_CURVE_INTEGRATION: Integration = 'averaged'
PINNED_CURVE_DURATION_S = paper.SIMULATION_TRIAL_S


def heldout_curve_record(config: RigConfig,
                         frequencies: Sequence[float] = PINNED_CURVE_FREQUENCIES_HZ,
                         runner: TrialRunner | None = None,
                         progress: Progress | None = None,
                         duration_s: float = PINNED_CURVE_DURATION_S) -> dict[str, Any]:
    """Return the held-out clots' trial-mean curve and clot-dependent checks (JSON-ready).

    What ``bench/heldout_curve.py --write`` stores in test/physics/data/ and the regression
    test recomputes: the held-out set of config validation, the frequencies given (the
    checks' low/high values from those frequencies only), trials of ``duration_s`` (the
    paper's 8-s simulation, or the experiment's 40 minutes for the model calibrated on them).
    """
    v = config.validation
    clots = ClotSet(v.heldout_seed, v.heldout_trials)
    (checks,) = run_clot_checks(config, [clots], frequencies, runner, progress,
                                PINNED_CURVE_INTEGRATION, duration_s)
    refs = references(config)
    return {
        'heldout_clots': clots.as_json(),
        'duration_s': duration_s,
        'lysis_duration_s': v.lysis_duration_s,
        'integration': PINNED_CURVE_INTEGRATION,
        'curve': [{'frequency_hz': p.frequency_hz,
                   'removal_rate_mm3_per_min': p.removal_rate_mm3_per_min,
                   'removal_rate_sd': p.removal_rate_sd} for p in checks.points],
        'checks': {name: {'model': value, 'ok': refs[name].passes(value)}
                   for name, value in checks.values.items() if math.isfinite(value)},
    }


def clot_independent_values(config: RigConfig) -> dict[str, float]:
    """Return the model values of the checks that do not depend on the clot."""
    sim = RigSimulation(config, seed=config.validation.seed)
    start = sim.state.clot_volume_mm3
    sim.advance(ZERO_INPUT_DURATION_S, RigInputs.constant(0.0))
    return {
        'mean_field_at_origin_t': experiments.mean_field_at_origin_t(config),
        'step_out_frequency_hz': experiments.step_out_frequency_hz(config),
        'swimming_speed_35hz_m_per_s': experiments.swimming_speed_m_per_s(
            config, paper.SWIM_FREQUENCY_HZ),
        'zero_input_volume_change_mm3': sim.state.clot_volume_mm3 - start,
    }


def _json_number(value: float) -> float | None:
    """Return a finite float, or None (JSON null) for a value the trials could not measure."""
    return value if math.isfinite(value) else None


@dataclass(frozen=True)
class Validation:
    """Every check in both columns, and the 40-minute volume ratios (JSON-ready dicts)."""

    checks: list[dict[str, Any]]
    volume_ratios: dict[str, dict[str, Any]]


def run_checks(config: RigConfig, trials: int, progress: Progress | None = None,
               runner: TrialRunner | None = None, integration: Integration = 'averaged',
               heldout: ClotSet | None = None,
               notify: Callable[[str], None] | None = None) -> Validation:
    """Run all checks of the model, on the calibration clots and on the held-out clots.

    ``model``/``ok`` on the calibration clots, ``heldout`` on the held-out clots (default:
    validation.heldout_seed/heldout_trials). The removal and lysis trials of both sets go
    through ``runner`` in one batch (default: in process, reporting to ``progress``); the
    clot-independent checks run here, once (announced to ``notify``). A value the trials
    cannot measure (the steady rate of trials shorter than two windows) is None and fails.
    """
    v = config.validation
    calibration = ClotSet(v.seed, trials)
    heldout = ClotSet(v.heldout_seed, v.heldout_trials) if heldout is None else heldout
    fitted, unseen = run_clot_checks(config, [calibration, heldout], runner=runner,
                                     progress=progress, integration=integration)
    if notify is not None:
        notify('validate: clot-independent checks (step-out search, swimming, zero input)')
    independent = clot_independent_values(config)
    checks = []
    for name, ref in references(config).items():
        shared = name in independent
        model = independent[name] if shared else fitted.values[name]
        other = independent[name] if shared else unseen.values[name]
        checks.append({'name': name, 'paper': ref.paper, 'model': _json_number(model),
                       'tolerance': ref.tolerance, 'ok': ref.passes(model),
                       'heldout': {'model': _json_number(other), 'ok': ref.passes(other)},
                       'clot_independent': shared, 'prediction': ref.prediction,
                       'source': ref.source})
    ratios = {
        'rubbing_35hz': {'paper': paper.RUBBING_VOLUME_RATIO,
                         'paper_sd': paper.RUBBING_VOLUME_RATIO_SD,
                         'from_paper_rate': 1.0 + paper.RUBBING_MEAN_MM3_PER_MIN
                         * paper.TRIAL_DURATION_S / SECONDS_PER_MINUTE
                         / paper.INITIAL_VOLUME_MM3},
        'lysis': {'paper': paper.LYSIS_VOLUME_RATIO, 'paper_sd': paper.LYSIS_VOLUME_RATIO_SD,
                  'from_paper_rate': 1.0 + paper.LYSIS_MEAN_MM3_PER_MIN
                  * paper.TRIAL_DURATION_S / SECONDS_PER_MINUTE / paper.INITIAL_VOLUME_MM3},
    }
    for key, entry in ratios.items():
        entry['model'] = fitted.volume_ratios[key]
        entry['heldout'] = unseen.volume_ratios[key]
    return Validation(checks, ratios)
