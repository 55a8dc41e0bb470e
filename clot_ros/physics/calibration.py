"""Fit the model's free coefficients to measured data (``clot-ros calibrate``).

Two independent fits, both on the paper's mechanisms (docs/model.md, "Calibration"):

1. ζ_x of eq. (8), the head's rotational drag, so that the free robot's simulated step-out
   frequency equals the measured one (a 1-D root find, scipy ``brentq``).
2. The clot-contact coefficients, so that the simulated removal rates (of the nominal clot,
   or the mean of the validation trials) at the target frequencies match the targets
   (weighted least squares, scipy Nelder-Mead):
   the clot's axial placement (sets the magnetic restoring force the thrust must beat,
   eq. 3), the contact stiffness k_bc (eqs. 13, 16) and χ0, χ1 of χ(Ω) (eq. 16); the removal
   weight κ of ψ (eq. 18) enters the rates linearly and is solved in closed form at each step.
   Besides the weighted squares the objective has two penalties that state the paper's
   qualitative findings: removal "negligible" (|rate| above ``negligible_target`` at the
   zero targets, weighted by ``negligible_weight``) and "largest at the peak frequency"
   (any whole-Hz frequency next to the peak but outside the validation's peak tolerance
   removing faster than the model's fastest rate inside it, weighted by ``peak_weight``).
   An optional global stage (``search_points``) evaluates a scrambled Halton set of
   starting points in SEARCH_BOX before the simplex.

   Under ``clot.contact_model: mechanisms`` (physics v2, config/rig_mechanisms.yaml) the
   fitted coefficients are instead the clot's material coefficients of the contact and
   fretting-wear mechanisms, each inside its documented physical range
   (``calibration.*_bounds``; the simplex works in coordinates that map the real line onto
   the range, so no value can leave it): the clot's Young's modulus E, the friction
   coefficient μ and the surface roughness σ (mixed lubrication: the roll-off); the specific
   removal energy ε_r enters the worn volume as 1/ε_r (rates proportional to it) and is
   solved in closed form at each step, clipped to its range. The clot's position is
   configuration (paper Fig. 1a), not fitted. The objective is the same.

Nothing is laid over the output: the rates are always those of the full simulation.
"""

from collections.abc import Callable, Sequence
from dataclasses import dataclass
import math
import os
from pathlib import Path

import numpy as np
from scipy import optimize

from clot_ros.physics import experiments
from clot_ros.physics.averaging import Integration
from clot_ros.physics.config import EXTENDS_KEY, RigConfig

# Bracket of ζ_x searched for the step-out fit.
ZETA_BRACKET = (0.05, 20.0)
ZETA_TOLERANCE = 1e-4
# Nelder-Mead: initial simplex step (in units of each coordinate's scale) and tolerances.
SIMPLEX_STEP = 0.5
SIMPLEX_XATOL = 1e-3
SIMPLEX_FATOL = 1e-6
# Search scale of each fitted coordinate: front_x (m), log k_bc, χ0, χ1 (s).
SEARCH_SCALES = (1e-3, 1.0, 10.0, 2e-3)
# With χ0 < -1 the clot's damping switches on at Ω_on = ln(-χ0)/χ1; the fit then works in
# (front_x (m), log k_bc, log χ1, f_on = Ω_on/2π (Hz)), which decouples χ0 from χ1.
ONSET_SCALES = (1e-3, 1.0, 0.3, 2.0)
# Global stage: box of starting points in the onset coordinates (front_x relative to the
# start), sampled by a scrambled Halton sequence of seed SEARCH_SEED.
SEARCH_BOX = ((-1.5e-3, 1.5e-3), (math.log(4.0), None), (math.log(4e-3), math.log(4e-2)),
              (28.0, 42.0))
SEARCH_SEED = 0
KAPPA_ITERATIONS = 3      # fixed-point rescalings of the linear coefficient (κ or 1/ε_r)
SHAPE_STEP_HZ = 1.0
# Combined therapy: the synergy coefficient γ of lysis on rubbed front and its search range
# (the schema allows [-1, 100]; a γ of 20 already makes rubbed clot lyse 21x faster).
SYNERGY_KEY = 'lysis.rubbing_synergy'
SYNERGY_BOUNDS = (-1.0, 20.0)
SYNERGY_XATOL = 1e-3
KEYS = ('clot.front_x_m', 'clot.contact_stiffness_n_per_m', 'clot.damping_chi0',
        'clot.damping_chi1_s')
KAPPA_KEY = 'clot.removal_kappa'
# contact_model mechanisms: the fitted keys, their bounds (calibration.<name>) and ε_r
MECHANISMS_KEYS = ('clot.young_modulus_pa', 'clot.friction_coefficient',
                   'clot.surface_roughness_m')
MECHANISMS_BOUND_NAMES = ('young_modulus_bounds_pa', 'friction_bounds',
                          'surface_roughness_bounds_m')
ENERGY_KEY = 'clot.removal_energy_j_per_m3'
# the rubbing-film closure's h_eff, fitted with them when the closure is on (gap > 0)
FILM_GAP_KEY = 'clot.rubbing_film_gap_m'
FILM_GAP_BOUND_NAME = 'rubbing_film_gap_bounds_m'


@dataclass(frozen=True)
class CalibrationTargets:
    frequencies_hz: tuple[float, ...]
    removal_rate_mm3_per_min: tuple[float, ...]
    weights: tuple[float, ...]
    step_out_hz: float
    negligible_target: float = 0.0
    negligible_weight: float = 0.0
    peak_weight: float = 1.0
    peak_window_hz: float = 0.0
    peak_margin: float = 0.0

    def __post_init__(self) -> None:
        n = len(self.frequencies_hz)
        if n == 0 or len(self.removal_rate_mm3_per_min) != n or len(self.weights) != n:
            raise ValueError('targets need equally many frequencies, rates and weights (> 0)')
        values = (*self.frequencies_hz, *self.removal_rate_mm3_per_min, *self.weights,
                  self.step_out_hz, self.negligible_target, self.negligible_weight,
                  self.peak_weight, self.peak_window_hz, self.peak_margin)
        if not all(math.isfinite(v) for v in values):
            raise ValueError('targets must be finite')

    @classmethod
    def from_config(cls, config: RigConfig) -> 'CalibrationTargets':
        c = config.calibration
        return cls(tuple(c.target_frequencies_hz), tuple(c.target_removal_mm3_per_min),
                   tuple(c.target_weights), c.target_step_out_hz,
                   c.negligible_target_mm3_per_min, c.negligible_weight, c.peak_weight,
                   config.validation.peak_tolerance_hz, c.peak_margin_fraction)


@dataclass(frozen=True)
class CombinedTarget:
    """A measured removal rate of rubbing combined with a lytic (combined therapy)."""

    frequency_hz: float
    lytic_concentration_iu_per_ml: float
    removal_rate_mm3_per_min: float
    weight: float = 1.0

    def __post_init__(self) -> None:
        values = (self.frequency_hz, self.lytic_concentration_iu_per_ml,
                  self.removal_rate_mm3_per_min, self.weight)
        if not all(math.isfinite(v) for v in values):
            raise ValueError('combined targets must be finite')
        if self.lytic_concentration_iu_per_ml < 0.0 or self.weight < 0.0:
            raise ValueError('combined targets need a concentration and weight >= 0')


@dataclass(frozen=True)
class CalibrationResult:
    values: dict[str, float]
    step_out_hz: float
    rates_mm3_per_min: tuple[float, ...]
    residual: float
    evaluations: int
    combined_rates_mm3_per_min: tuple[float, ...] = ()


def fit_zeta_x(config: RigConfig, step_out_hz: float) -> float:
    """ζ_x at which the free robot steps out at ``step_out_hz``."""
    def residual(log_zeta: float) -> float:
        trial = config.replace_values({'hydrodynamics.zeta_x': math.exp(log_zeta)})
        return experiments.step_out_frequency_hz(trial) - step_out_hz

    low, high = (math.log(v) for v in ZETA_BRACKET)
    return math.exp(optimize.brentq(residual, low, high, xtol=ZETA_TOLERANCE))


def model_rates(config: RigConfig, frequencies_hz: Sequence[float], duration_s: float,
                trials: int, runner: experiments.TrialRunner | None = None,
                integration: Integration = 'full') -> np.ndarray:
    """Return removal rates (mm³/min): nominal clot (trials = 0) or mean of ``trials``.

    Trials use the clots of seeds ``validation.seed`` + k, as ``clot-ros validate`` does.
    """
    flow = config.validation.flow_rate_ml_per_h
    if trials <= 0:
        return experiments.nominal_removal_rates(config, frequencies_hz, duration_s, flow,
                                                 integration, runner)
    points = experiments.sweep(config, frequencies_hz, duration_s, trials,
                               config.validation.seed, flow, integration=integration,
                               runner=runner)
    return np.array([p.removal_rate_mm3_per_min for p in points])


def _scaled_rates(config: RigConfig, targets: CalibrationTargets, duration_s: float,
                  trials: int = 0, runner: experiments.TrialRunner | None = None,
                  integration: Integration = 'full') -> tuple[np.ndarray, float]:
    rates = model_rates(config, targets.frequencies_hz, duration_s, trials, runner,
                        integration)
    w = np.asarray(targets.weights)
    t = np.asarray(targets.removal_rate_mm3_per_min)
    denominator = float(np.sum(w * rates * rates))
    scale = float(np.sum(w * rates * t)) / denominator if denominator > 0.0 else 1.0
    return rates, max(scale, 0.0)


def shape_frequencies(targets: CalibrationTargets) -> list[float]:
    """Whole-Hz frequencies between the targets next to the peak target (not targets)."""
    freqs = np.asarray(targets.frequencies_hz)
    order = np.argsort(freqs)
    freqs = freqs[order]
    peak = int(np.argmin(np.asarray(targets.removal_rate_mm3_per_min)[order]))
    low = freqs[max(peak - 1, 0)]
    high = freqs[min(peak + 1, freqs.size - 1)]
    grid = np.arange(math.ceil(low), math.floor(high) + 1, SHAPE_STEP_HZ)
    return [float(f) for f in grid if not np.any(np.isclose(f, freqs))]


def shape_penalty(config: RigConfig, targets: CalibrationTargets, frequencies: Sequence[float],
                  scale: float, duration_s: float, trials: int = 0,
                  peak_rate: float | None = None,
                  runner: experiments.TrialRunner | None = None,
                  integration: Integration = 'full') -> float:
    """Penalty for removal faster than at the peak between the peak's neighbours.

    The paper states that removal is largest at the peak frequency (Fig. 9); this keeps the
    fit from meeting the targets with a curve that peaks between them. Frequencies within
    ``targets.peak_window_hz`` of the peak frequency count as the peak (the validation's
    peak tolerance); any frequency outside that window removing faster than the fastest
    rate inside it (the peak target's model rate ``peak_rate`` included, else the peak
    target), or slower than it by less than the fraction ``targets.peak_margin``, is
    penalised, weighted by ``targets.peak_weight``.
    """
    if not frequencies:
        return 0.0
    freqs = np.asarray(frequencies, dtype=np.float64)
    rates = scale * model_rates(config, frequencies, duration_s, trials, runner, integration)
    t = np.asarray(targets.removal_rate_mm3_per_min)
    peak_hz = targets.frequencies_hz[int(np.argmin(t))]
    inside = np.abs(freqs - peak_hz) <= targets.peak_window_hz + 1e-9
    reference = float(np.min(t)) if peak_rate is None else peak_rate
    if np.any(inside):
        reference = min(reference, float(np.min(rates[inside])))
    excess = np.maximum(reference * (1.0 - targets.peak_margin) - rates[~inside], 0.0)
    return targets.peak_weight * float(np.sum(excess ** 2))


def negligible_penalty(targets: CalibrationTargets, scaled_rates: np.ndarray) -> float:
    """Penalty for |rate| above ``negligible_target`` where the target is zero (negligible)."""
    t = np.asarray(targets.removal_rate_mm3_per_min)
    mask = t == 0.0
    if targets.negligible_weight <= 0.0 or not np.any(mask):
        return 0.0
    excess = np.maximum(np.abs(scaled_rates[mask]) - targets.negligible_target, 0.0)
    return targets.negligible_weight * float(np.sum(excess ** 2))


class _Coordinates:
    """Map between the simplex's scaled coordinates z and the fitted clot values (paper model).

    The removal weight κ (``linear_key``) multiplies the rates: :meth:`rescaled` applies a
    least-squares scale to it.
    """

    keys = KEYS
    linear_key = KAPPA_KEY

    def __init__(self, config: RigConfig) -> None:
        self.max_stiffness = config.calibration.max_contact_stiffness_n_per_m
        c = config.clot
        self.onset = c.damping_chi0 < -1.0 and c.damping_chi1_s > 0.0
        if self.onset:
            f_on = math.log(-c.damping_chi0) / c.damping_chi1_s / (2.0 * math.pi)
            self.x0 = np.array([c.front_x_m, math.log(c.contact_stiffness_n_per_m),
                                math.log(c.damping_chi1_s), f_on])
            self.scales = np.array(ONSET_SCALES)
        else:
            self.x0 = np.array([c.front_x_m, math.log(c.contact_stiffness_n_per_m),
                                c.damping_chi0, c.damping_chi1_s])
            self.scales = np.array(SEARCH_SCALES)

    def values(self, z: np.ndarray) -> dict[str, float]:
        x = self.x0 + z * self.scales
        if self.onset:
            chi1 = math.exp(x[2])
            exponent = min(chi1 * 2.0 * math.pi * x[3], 700.0)
            return {KEYS[0]: float(x[0]), KEYS[1]: float(math.exp(x[1])),
                    KEYS[2]: float(-math.exp(exponent)), KEYS[3]: float(chi1)}
        return {KEYS[0]: float(x[0]), KEYS[1]: float(math.exp(x[1])), KEYS[2]: float(x[2]),
                KEYS[3]: float(max(x[3], 0.0))}

    def from_onset(self, point: np.ndarray) -> np.ndarray:
        """Return z of an absolute onset-coordinate point (front_x offset, log k, log χ1, f_on)."""
        x = np.array([self.x0[0] + point[0], point[1], point[2], point[3]])
        if not self.onset:
            chi1 = math.exp(point[2])
            x[2] = -math.exp(min(chi1 * 2.0 * math.pi * point[3], 700.0))
            x[3] = chi1
        return (x - self.x0) / self.scales

    def admissible(self, values: dict[str, float]) -> bool:
        """Refuse an unresolved (too stiff) clot spring: numerics, not physics."""
        return values[KEYS[1]] <= self.max_stiffness

    def starts(self, count: int) -> list[np.ndarray]:
        """``count`` scrambled-Halton starting points (as z) in SEARCH_BOX."""
        from scipy.stats import qmc

        if count <= 0:
            return []
        low = np.array([b[0] for b in SEARCH_BOX])
        high = np.array([b[1] if b[1] is not None else math.log(self.max_stiffness)
                         for b in SEARCH_BOX])
        sample = qmc.Halton(d=len(SEARCH_BOX), scramble=True, seed=SEARCH_SEED).random(count)
        return [self.from_onset(low + u * (high - low)) for u in sample]

    def clip(self, scale: float, linear: float) -> float:
        """Return the rate scale allowed with the linear coefficient at ``linear``: any."""
        return scale

    def rescaled(self, linear: float, scale: float) -> float:
        """Return the linear coefficient that multiplies the rates by ``scale``: κ scale."""
        return linear * scale


class _BoundedCoordinates:
    """The mechanisms model's: z and MECHANISMS_KEYS' values inside their physical bounds.

    value = low (high / low)^s(z), s the logistic function: every z is inside the range. The
    rates are proportional to 1 / ε_r (``linear_key``), kept in its bounds. With the
    rubbing-film closure on (``clot.rubbing_film_gap_m`` > 0) its h_eff is fitted too, inside
    ``calibration.rubbing_film_gap_bounds_m``.
    """

    linear_key = ENERGY_KEY

    def __init__(self, config: RigConfig) -> None:
        c = config.clot
        names: tuple[str, ...] = MECHANISMS_BOUND_NAMES
        self.keys: tuple[str, ...] = MECHANISMS_KEYS
        start: tuple[float, ...] = (c.young_modulus_pa, c.friction_coefficient,
                                    c.surface_roughness_m)
        if c.rubbing_film_gap_m > 0.0:
            names = (*names, FILM_GAP_BOUND_NAME)
            self.keys = (*self.keys, FILM_GAP_KEY)
            start = (*start, c.rubbing_film_gap_m)
        self.bounds = [_ordered(getattr(config.calibration, name)) for name in names]
        self.energy_bounds = _ordered(config.calibration.removal_energy_bounds_j_per_m3)
        self.x0 = np.array([self._to_z(v, b) for v, b in zip(start, self.bounds)])

    @staticmethod
    def _to_z(value: float, bound: tuple[float, float]) -> float:
        low, high = bound
        if high <= low:
            return 0.0
        u = math.log(min(max(value, low), high) / low) / math.log(high / low)
        u = min(max(u, 1e-6), 1.0 - 1e-6)
        return math.log(u / (1.0 - u))

    def values(self, z: np.ndarray) -> dict[str, float]:
        out = {}
        for key, zi, (low, high) in zip(self.keys, self.x0 + z, self.bounds):
            u = 1.0 / (1.0 + math.exp(-float(zi)))
            out[key] = float(low * (high / low) ** u)
        return out

    def admissible(self, values: dict[str, float]) -> bool:
        return True

    def starts(self, count: int) -> list[np.ndarray]:
        """``count`` scrambled-Halton starting points (as z), uniform in log over the bounds."""
        from scipy.stats import qmc

        if count <= 0:
            return []
        sample = qmc.Halton(d=len(self.keys), scramble=True, seed=SEARCH_SEED).random(count)
        u = np.clip(sample, 1e-6, 1.0 - 1e-6)
        return list(np.log(u / (1.0 - u)) - self.x0)

    def clip(self, scale: float, linear: float) -> float:
        """Return the rate scale (1/ε_r multiplier) keeping ε_r = linear / scale in bounds."""
        low, high = self.energy_bounds
        if scale <= 0.0:
            return linear / high
        return min(max(scale, linear / high), linear / low)

    def rescaled(self, linear: float, scale: float) -> float:
        """Return the ε_r that multiplies the rates by ``scale``: ε_r / scale."""
        return linear / scale


def _ordered(bound: Sequence[float]) -> tuple[float, float]:
    low, high = bound
    return float(min(low, high)), float(max(low, high))


def fit_coordinates(config: RigConfig) -> '_Coordinates | _BoundedCoordinates':
    """Return the fitted coefficients of the configured model (``clot.contact_model``)."""
    if config.clot.contact_model == 'mechanisms':
        return _BoundedCoordinates(config)
    return _Coordinates(config)


def fit_removal(config: RigConfig, targets: CalibrationTargets, duration_s: float,
                max_evaluations: int,
                progress: Callable[[int, float], None] | None = None, trials: int = 0,
                search_points: int = 0, runner: experiments.TrialRunner | None = None,
                integration: Integration = 'full'
                ) -> tuple[dict[str, float], np.ndarray, float, int]:
    """Fit the clot-contact coefficients to the target removal rates.

    Paper model: KEYS and κ; mechanisms model: MECHANISMS_KEYS and ε_r, in their bounds.
    Returns values, rates, residual, nfev.

    ``trials`` = 0 fits the nominal clot; N > 0 fits the mean of the N validation trials.
    ``search_points`` > 0 first evaluates that many starting points (global stage) and starts
    the simplex from the best of them and the configured values.
    """
    coords = fit_coordinates(config)
    w = np.asarray(targets.weights)
    t = np.asarray(targets.removal_rate_mm3_per_min)
    count = [0]
    linear0 = float(getattr(config.clot, coords.linear_key.split('.', 1)[1]))
    peak_index = int(np.argmin(t))

    shape = shape_frequencies(targets)

    def objective(z: np.ndarray) -> float:
        values = coords.values(z)
        if not coords.admissible(values):
            return math.inf
        try:
            trial = config.replace_values(values)
        except ValueError:
            return math.inf
        rates, scale = _scaled_rates(trial, targets, duration_s, trials, runner, integration)
        scale = coords.clip(scale, linear0)
        scaled = scale * rates
        value = float(np.sum(w * (scaled - t) ** 2))
        value += negligible_penalty(targets, scaled)
        value += shape_penalty(trial, targets, shape, scale, duration_s, trials,
                               peak_rate=float(scaled[peak_index]), runner=runner,
                               integration=integration)
        count[0] += 1
        if progress is not None:
            progress(count[0], value)
        return value

    n = len(coords.keys)
    start = np.zeros(n)
    best = objective(start)
    for z in coords.starts(search_points):
        value = objective(z)
        if value < best:
            start, best = z, value
    simplex = np.vstack([start, start + SIMPLEX_STEP * np.eye(n)])
    result = optimize.minimize(objective, start, method='Nelder-Mead',
                               options={'maxfev': max_evaluations, 'initial_simplex': simplex,
                                        'xatol': SIMPLEX_XATOL, 'fatol': SIMPLEX_FATOL})
    values = coords.values(result.x if result.fun <= best else start)
    values[coords.linear_key] = linear0
    # κ (1/ε_r) enters the rates almost linearly (the eroded front feeds back weakly): a few
    # fixed-point rescalings make the final, unscaled rates the least-squares fit.
    for _ in range(KAPPA_ITERATIONS):
        rates, scale = _scaled_rates(config.replace_values(values), targets, duration_s,
                                     trials, runner, integration)
        scale = coords.clip(scale, values[coords.linear_key])
        values[coords.linear_key] = coords.rescaled(values[coords.linear_key], scale)
    final = config.replace_values(values)
    final_rates = model_rates(final, targets.frequencies_hz, duration_s, trials, runner,
                              integration)
    residual = float(np.sum(w * (final_rates - t) ** 2))
    return values, final_rates, residual, count[0]


def calibrate(config: RigConfig, targets: CalibrationTargets | None, duration_s: float,
              max_evaluations: int, fit_step_out: bool = True,
              progress: Callable[[int, float], None] | None = None,
              trials: int = 0, search_points: int = 0,
              runner: experiments.TrialRunner | None = None,
              integration: Integration = 'full',
              combined: Sequence[CombinedTarget] = ()) -> CalibrationResult:
    """Fit ζ_x, the removal coefficients and the combined-therapy synergy γ.

    ζ_x with ``fit_step_out``, the removal coefficients unless ``targets`` is None (then they
    are kept), and γ after the others when ``combined`` targets are given.
    """
    values: dict[str, float] = {}
    if fit_step_out and targets is not None:
        values['hydrodynamics.zeta_x'] = fit_zeta_x(config, targets.step_out_hz)
        config = config.replace_values(values)
    rates: np.ndarray = np.zeros(0)
    residual, nfev = 0.0, 0
    if targets is not None:
        removal, rates, residual, nfev = fit_removal(config, targets, duration_s,
                                                     max_evaluations, progress, trials,
                                                     search_points, runner, integration)
        values.update(removal)
    final = config.replace_values(values)
    combined_rates: tuple[float, ...] = ()
    if combined:
        gamma, fitted, combined_residual = fit_synergy(final, combined, duration_s, trials,
                                                       runner, integration)
        values[SYNERGY_KEY] = gamma
        combined_rates = tuple(float(r) for r in fitted)
        residual += combined_residual
        final = config.replace_values(values)
    return CalibrationResult(values=values,
                             step_out_hz=experiments.step_out_frequency_hz(final),
                             rates_mm3_per_min=tuple(float(r) for r in rates),
                             residual=residual, evaluations=nfev,
                             combined_rates_mm3_per_min=combined_rates)


def combined_rates(config: RigConfig, combined: Sequence[CombinedTarget], duration_s: float,
                   trials: int = 0, runner: experiments.TrialRunner | None = None,
                   integration: Integration = 'full') -> np.ndarray:
    """Return removal rates (mm³/min) at the combined targets' frequency and concentration.

    Nominal clot (trials = 0) or the mean of the validation trials, at the validation flow.
    """
    flow = config.validation.flow_rate_ml_per_h
    n = max(trials, 1)
    run = experiments.serial_runner() if runner is None else runner
    results = run(config, [experiments.Trial(
        t.frequency_hz, duration_s, config.validation.seed + k, flow,
        t.lytic_concentration_iu_per_ml, nominal_clot=trials <= 0, integration=integration)
        for t in combined for k in range(n)])
    rates = np.array([r.removal_rate_mm3_per_min for r in results])
    return rates.reshape(len(combined), n).mean(axis=1)


def fit_synergy(config: RigConfig, combined: Sequence[CombinedTarget], duration_s: float,
                trials: int = 0, runner: experiments.TrialRunner | None = None,
                integration: Integration = 'full') -> tuple[float, np.ndarray, float]:
    """γ (``lysis.rubbing_synergy``) that fits the combined targets; (γ, rates, residual).

    A bounded 1-D least-squares search (scipy ``minimize_scalar``) over SYNERGY_BOUNDS; the
    other coefficients stay as ``config`` has them (fit them first, on rubbing alone and
    lysis alone: γ only acts where both act).
    """
    t = np.array([c.removal_rate_mm3_per_min for c in combined])
    w = np.array([c.weight for c in combined])

    def rates(gamma: float) -> np.ndarray:
        return combined_rates(config.replace_values({SYNERGY_KEY: gamma}), combined,
                              duration_s, trials, runner, integration)

    def objective(gamma: float) -> float:
        return float(np.sum(w * (rates(gamma) - t) ** 2))

    result = optimize.minimize_scalar(objective, bounds=SYNERGY_BOUNDS, method='bounded',
                                      options={'xatol': SYNERGY_XATOL})
    gamma = float(result.x)
    fitted = rates(gamma)
    return gamma, fitted, float(np.sum(w * (fitted - t) ** 2))


def write_values(text: str, values: dict[str, float], add_missing: bool = False) -> str:
    """Replace ``section.key: value`` lines of a rig.yaml text, keeping comments and layout.

    A key the text lacks is a KeyError, unless ``add_missing`` (an overlay, which holds only
    the keys that differ from its base): then it is added at the end of its section (the
    section at the end of the text if it has none), marked calibrated.
    """
    lines = text.splitlines(keepends=True)
    for dotted, value in values.items():
        section, key = dotted.split('.')
        in_section = False
        section_end = -1
        for i, line in enumerate(lines):
            stripped = line.strip()
            if line and not line[0].isspace() and stripped.endswith(':'):
                in_section = stripped[:-1] == section
                if in_section:
                    section_end = i + 1
                continue
            if in_section and stripped and line[0].isspace():
                section_end = i + 1
            if in_section and stripped.startswith(f'{key}:'):
                indent = line[:len(line) - len(line.lstrip())]
                comment = ''
                if '#' in line:
                    comment = '  ' + line[line.index('#'):].rstrip('\n')
                lines[i] = f'{indent}{key}: {value:.6g}{comment}\n'
                break
        else:
            if not add_missing:
                raise KeyError(f'{dotted} not found in the configuration text')
            entry = f'  {key}: {value:.6g}  # calibrated\n'
            if section_end < 0:
                if lines and not lines[-1].endswith('\n'):
                    lines[-1] += '\n'
                lines.extend(['\n', f'{section}:\n', entry])
            else:
                lines.insert(section_end, entry)
    return ''.join(lines)


def rebase_overlay(text: str, source: Path, output: Path | None) -> str:
    """Return an overlay's text with its ``extends`` path valid from ``output``'s folder.

    ``extends`` is resolved relative to the file that holds it: a copy written elsewhere
    names the same base, relative to the copy's folder (absolute for ``output`` None).
    """
    lines = text.splitlines(keepends=True)
    for i, line in enumerate(lines):
        if line.startswith(f'{EXTENDS_KEY}:'):
            base = line.split(':', 1)[1].split('#', 1)[0].strip().strip('\'"')
            target = (source.parent / base).resolve()
            new = str(target)
            if output is not None:
                try:
                    new = os.path.relpath(target, output.resolve().parent)
                except ValueError:  # another drive (Windows)
                    pass
            lines[i] = f'{EXTENDS_KEY}: {new}\n'
    return ''.join(lines)


def fitted_keys(config: RigConfig) -> Sequence[str]:
    """Every key ``calibrate`` may fit under the configured clot-contact model."""
    coords = fit_coordinates(config)
    return ('hydrodynamics.zeta_x', *coords.keys, coords.linear_key, SYNERGY_KEY)
