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

Nothing is laid over the output: the rates are always those of the full simulation.
"""

from collections.abc import Callable, Sequence
from dataclasses import dataclass
import math

import numpy as np
from scipy import optimize

from clot_ros.physics import experiments
from clot_ros.physics.config import RigConfig

# Bracket of ζ_x searched for the step-out fit.
ZETA_BRACKET = (0.05, 20.0)
ZETA_TOLERANCE = 1e-4
# Nelder-Mead: initial simplex step (in units of each coordinate's scale) and tolerances.
SIMPLEX_STEP = 0.5
SIMPLEX_XATOL = 1e-3
SIMPLEX_FATOL = 1e-6
# Search scale of each fitted coordinate: front_x (m), log k_bc, χ0, χ1 (s).
SEARCH_SCALES = (1e-3, 1.0, 10.0, 2e-3)
KAPPA_ITERATIONS = 3
SHAPE_STEP_HZ = 1.0
KEYS = ('clot.front_x_m', 'clot.contact_stiffness_n_per_m', 'clot.damping_chi0',
        'clot.damping_chi1_s')


@dataclass(frozen=True)
class CalibrationTargets:
    frequencies_hz: tuple[float, ...]
    removal_rate_mm3_per_min: tuple[float, ...]
    weights: tuple[float, ...]
    step_out_hz: float

    def __post_init__(self) -> None:
        n = len(self.frequencies_hz)
        if n == 0 or len(self.removal_rate_mm3_per_min) != n or len(self.weights) != n:
            raise ValueError('targets need equally many frequencies, rates and weights (> 0)')
        values = (*self.frequencies_hz, *self.removal_rate_mm3_per_min, *self.weights,
                  self.step_out_hz)
        if not all(math.isfinite(v) for v in values):
            raise ValueError('targets must be finite')

    @classmethod
    def from_config(cls, config: RigConfig) -> 'CalibrationTargets':
        c = config.calibration
        return cls(tuple(c.target_frequencies_hz), tuple(c.target_removal_mm3_per_min),
                   tuple(c.target_weights), c.target_step_out_hz)


@dataclass(frozen=True)
class CalibrationResult:
    values: dict[str, float]
    step_out_hz: float
    rates_mm3_per_min: tuple[float, ...]
    residual: float
    evaluations: int


def fit_zeta_x(config: RigConfig, step_out_hz: float) -> float:
    """ζ_x at which the free robot steps out at ``step_out_hz``."""
    def residual(log_zeta: float) -> float:
        trial = config.replace_values({'hydrodynamics.zeta_x': math.exp(log_zeta)})
        return experiments.step_out_frequency_hz(trial) - step_out_hz

    low, high = (math.log(v) for v in ZETA_BRACKET)
    return math.exp(optimize.brentq(residual, low, high, xtol=ZETA_TOLERANCE))


def model_rates(config: RigConfig, frequencies_hz: Sequence[float], duration_s: float,
                trials: int) -> np.ndarray:
    """Return removal rates (mm³/min): nominal clot (trials = 0) or mean of ``trials``.

    Trials use the clots of seeds ``validation.seed`` + k, as ``clot-ros validate`` does.
    """
    flow = config.validation.flow_rate_ml_per_h
    if trials <= 0:
        return experiments.nominal_removal_rates(config, frequencies_hz, duration_s, flow)
    points = experiments.sweep(config, frequencies_hz, duration_s, trials,
                               config.validation.seed, flow)
    return np.array([p.removal_rate_mm3_per_min for p in points])


def _scaled_rates(config: RigConfig, targets: CalibrationTargets, duration_s: float,
                  trials: int = 0) -> tuple[np.ndarray, float]:
    rates = model_rates(config, targets.frequencies_hz, duration_s, trials)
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
                  scale: float, duration_s: float, trials: int = 0) -> float:
    """Penalty for removal faster than the peak target between the peak's neighbours.

    The paper states that removal is largest at the peak frequency (Fig. 9); this keeps the
    fit from meeting the targets with a curve that peaks between them.
    """
    if not frequencies:
        return 0.0
    rates = scale * model_rates(config, frequencies, duration_s, trials)
    peak = min(targets.removal_rate_mm3_per_min)
    excess = np.maximum(peak - rates, 0.0)
    return float(np.sum(excess ** 2))


def fit_removal(config: RigConfig, targets: CalibrationTargets, duration_s: float,
                max_evaluations: int,
                progress: Callable[[int, float], None] | None = None, trials: int = 0
                ) -> tuple[dict[str, float], np.ndarray, float, int]:
    """Fit KEYS (and κ) to the target removal rates; returns values, rates, residual, nfev.

    ``trials`` = 0 fits the nominal clot; N > 0 fits the mean of the N validation trials.
    """
    x0 = np.array([config.clot.front_x_m, math.log(config.clot.contact_stiffness_n_per_m),
                   config.clot.damping_chi0, config.clot.damping_chi1_s])
    scales = np.array(SEARCH_SCALES)
    w = np.asarray(targets.weights)
    t = np.asarray(targets.removal_rate_mm3_per_min)
    count = [0]
    kappa0 = config.clot.removal_kappa

    def unpack(z: np.ndarray) -> dict[str, float]:
        x = x0 + z * scales
        return {KEYS[0]: float(x[0]), KEYS[1]: float(math.exp(x[1])), KEYS[2]: float(x[2]),
                KEYS[3]: float(max(x[3], 0.0))}

    shape = shape_frequencies(targets)

    def objective(z: np.ndarray) -> float:
        values = unpack(z)
        if values[KEYS[1]] > config.calibration.max_contact_stiffness_n_per_m:
            return math.inf  # an unresolved (too stiff) clot spring: numerics, not physics
        try:
            trial = config.replace_values(values)
        except ValueError:
            return math.inf
        rates, scale = _scaled_rates(trial, targets, duration_s, trials)
        value = float(np.sum(w * (scale * rates - t) ** 2))
        value += shape_penalty(trial, targets, shape, scale, duration_s, trials)
        count[0] += 1
        if progress is not None:
            progress(count[0], value)
        return value

    simplex = np.vstack([np.zeros(4), SIMPLEX_STEP * np.eye(4)])
    result = optimize.minimize(objective, np.zeros(4), method='Nelder-Mead',
                               options={'maxfev': max_evaluations, 'initial_simplex': simplex,
                                        'xatol': SIMPLEX_XATOL, 'fatol': SIMPLEX_FATOL})
    values = unpack(result.x)
    values['clot.removal_kappa'] = kappa0
    # κ enters the rates almost linearly (the eroded front feeds back weakly): a few
    # fixed-point rescalings make the final, unscaled rates the least-squares fit.
    for _ in range(KAPPA_ITERATIONS):
        rates, scale = _scaled_rates(config.replace_values(values), targets, duration_s,
                                     trials)
        values['clot.removal_kappa'] *= scale
    final = config.replace_values(values)
    final_rates = model_rates(final, targets.frequencies_hz, duration_s, trials)
    residual = float(np.sum(w * (final_rates - t) ** 2))
    return values, final_rates, residual, count[0]


def calibrate(config: RigConfig, targets: CalibrationTargets, duration_s: float,
              max_evaluations: int, fit_step_out: bool = True,
              progress: Callable[[int, float], None] | None = None,
              trials: int = 0) -> CalibrationResult:
    values: dict[str, float] = {}
    if fit_step_out:
        values['hydrodynamics.zeta_x'] = fit_zeta_x(config, targets.step_out_hz)
        config = config.replace_values(values)
    removal, rates, residual, nfev = fit_removal(config, targets, duration_s,
                                                 max_evaluations, progress, trials)
    values.update(removal)
    final = config.replace_values(values)
    return CalibrationResult(values=values,
                             step_out_hz=experiments.step_out_frequency_hz(final),
                             rates_mm3_per_min=tuple(float(r) for r in rates),
                             residual=residual, evaluations=nfev)


def write_values(text: str, values: dict[str, float]) -> str:
    """Replace ``section.key: value`` lines of a rig.yaml text, keeping comments and layout."""
    lines = text.splitlines(keepends=True)
    for dotted, value in values.items():
        section, key = dotted.split('.')
        in_section = False
        for i, line in enumerate(lines):
            stripped = line.strip()
            if line and not line[0].isspace() and stripped.endswith(':'):
                in_section = stripped[:-1] == section
                continue
            if in_section and stripped.startswith(f'{key}:'):
                indent = line[:len(line) - len(line.lstrip())]
                comment = ''
                if '#' in line:
                    comment = '  ' + line[line.index('#'):].rstrip('\n')
                lines[i] = f'{indent}{key}: {value:.6g}{comment}\n'
                break
        else:
            raise KeyError(f'{dotted} not found in the configuration text')
    return ''.join(lines)


def fitted_keys() -> Sequence[str]:
    return ('hydrodynamics.zeta_x', *KEYS, 'clot.removal_kappa')
