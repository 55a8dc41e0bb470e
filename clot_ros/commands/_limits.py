"""Bounds on the work an offline command may start (checked before any computing).

A typo (``--freqs 20:45:1e-9``, ``--duration-s 1e9``) must not start hours of simulation or
grow memory until the machine swaps. Each limit is far above what the paper's studies need
and is checked before the first simulation; an input beyond it is one line naming the option,
its value and the limit. Timings: a 2-core laptop, numba kernels cached.
"""

import math
import sys

from clot_ros.cli import UserError

# Frequencies of one sweep (or targets of one calibration). The paper's Fig. 9 sweep is 26
# points (20:45:1); 1000 is 0.05-Hz resolution over 0-50 Hz. Every point is at least one
# simulation, and a grid is built in memory before the first one runs.
MAX_FREQUENCY_POINTS = 1000
# |actuation frequency| in Hz. The robot steps out of the field at 67.3 Hz (removal stops);
# the integration step shrinks as 1/f above 31 Hz (64 steps per turn), so the work per
# simulated second grows with f: one 30-s compiled call at this frequency is about one
# second of computing.
MAX_FREQUENCY_HZ = 100.0
# Simulated seconds per trial (per point): 4 hours, six times the paper's 40-minute Table I
# trials. Ctrl-C takes effect between compiled calls, which last at most 30 simulated seconds
# (physics.averaging.FULL_CHUNK_S: about a second of computing at 100 Hz); the averaged
# integrator (the commands' default) runs a 40-minute trial in about a second, full
# integration in about 25 s (bench/bench_physics.py). The paper's removal trials are 8 s
# (config validation).
MAX_DURATION_S = 4 * 3600.0
# Trials (clots) per frequency. The paper uses 6; the sample mean's error falls as 1/sqrt(N),
# so 100 is already 4x tighter than 6 and more is not worth the time.
MAX_TRIALS = 100
# Simulations of one sweep (frequencies x trials): 10000 trials of 8 s are about 15 min.
MAX_SIMULATIONS = 10_000
# Objective evaluations of one calibration (--max-evaluations) and Halton starting points
# (--search). The shipped calibration used 100 and 32; every evaluation simulates each target
# frequency (times the trials), so 5000 is already a night of computing.
MAX_EVALUATIONS = 5000
MAX_SEARCH_POINTS = 5000
# Seeds: numpy's SeedSequence takes any integer >= 0, the ROS nodes' seed parameter is a
# 32-bit unsigned integer; trial k of a study uses seed + k, which must stay below 2**32 too.
SEED_LIMIT = 2 ** 32


def check_at_most(option: str, value: float, limit: float, unit: str = '',
                  what: str = '') -> None:
    """Refuse ``value`` above ``limit`` (one line naming the option, its value, the limit)."""
    if value > limit:
        raise UserError(f'{option} {_number(value)}{unit} is above the limit of '
                        f'{_number(limit)}{unit}' + (f' ({what})' if what else ''))


def _number(value: float) -> str:
    return f'{value:g}' if isinstance(value, float) else str(value)


def check_duration(option: str, duration_s: float) -> None:
    """Check simulated seconds per trial: finite, > 0 and at most MAX_DURATION_S."""
    if not (math.isfinite(duration_s) and duration_s > 0):
        raise UserError(f'{option} must be > 0')
    check_at_most(option, duration_s, MAX_DURATION_S, ' s', 'simulated seconds per trial')


def check_trials(option: str, trials: int, minimum: int = 1) -> None:
    """Check trials per frequency: at least ``minimum`` and at most MAX_TRIALS."""
    if trials < minimum:
        raise UserError(f'{option} must be >= {minimum}')
    check_at_most(option, trials, MAX_TRIALS)


def check_seed(option: str, seed: int, trials: int = 1) -> None:
    """Check that the seeds ``seed`` .. ``seed + trials - 1`` lie in [0, 2**32)."""
    if seed < 0:
        raise UserError(f'{option} {seed} must be >= 0')
    if seed + max(trials, 1) - 1 >= SEED_LIMIT:
        raise UserError(f'{option} {seed}: the seeds of {trials} trial(s) must stay below '
                        f'2**32 = {SEED_LIMIT}')


def check_frequencies(option: str, text: str, frequencies: list[float]) -> None:
    """Check the count and magnitudes of a frequency list (``text``: what the user typed)."""
    text = text if len(text) <= 40 else text[:37] + '...'
    if len(frequencies) > MAX_FREQUENCY_POINTS:
        raise UserError(f'{option} {text!r}: {count_text(len(frequencies))} frequencies, above '
                        f'the limit of {MAX_FREQUENCY_POINTS}')
    for f in frequencies:
        if abs(f) > MAX_FREQUENCY_HZ:
            raise UserError(f'{option} {text!r}: {f:g} Hz is above the limit of '
                            f'{MAX_FREQUENCY_HZ:g} Hz')


def grid_size(start: float, stop: float, step: float) -> int:
    """Count the points of ``frequency_grid(start, stop, step)`` without building it."""
    ratio = (stop - start) / step
    if not math.isfinite(ratio):  # a step of 1e-320: more points than can be counted
        return sys.maxsize
    return max(math.floor(ratio + 1e-9) + 1, 0)


def count_text(count: int) -> str:
    """Write a count, or 'more than 10**18' for grid_size's "too many to count"."""
    return f'{count}' if count < sys.maxsize else 'more than 10**18'
