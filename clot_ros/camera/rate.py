"""Removal rate: robust slope of the estimated volume over a sliding window of simulated time.

The paper reports a trial's removal rate as the slope of its measured volume over time
(Fig. 7, 8). Here the slope is fitted over the last ``window_s`` seconds:

1. the window's samples are reduced to the medians of ``bins`` equal time bins (robust to
   outlier frames, and it bounds the cost at any frame rate);
2. the Theil–Sen estimator (:func:`scipy.stats.theilslopes`, the median of pairwise slopes,
   breakdown point 29 %) fits the bin medians.

The window grows from the first sample until it reaches ``window_s``: a rate is given as soon as
it holds ``min_samples`` samples spanning at least ``min_span_s`` (or the whole window, if that
is shorter), so a run has a rate within its first minute.
"""

from collections import deque
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt
from scipy import ndimage, stats

from clot_ros.units import SECONDS_PER_MINUTE

CONFIDENCE = 0.95  # of Theil-Sen's slope interval, turned into a standard error
Z_CONFIDENCE = 1.959963984540054  # two-sided normal quantile of CONFIDENCE


@dataclass
class RemovalRateEstimator:
    """Sliding-window Theil–Sen slope of (time s, volume mm³) samples, in mm³/min."""

    window_s: float
    min_samples: int
    min_span_s: float
    bins: int
    _times: deque[float] = field(default_factory=deque)
    _volumes: deque[float] = field(default_factory=deque)

    def add(self, time_s: float, volume_mm3: float) -> None:
        """Add one sample; samples older than the window (or from the future) are dropped."""
        if self._times and time_s < self._times[-1]:
            self.reset()  # simulated time jumped back (a new run or a replay): start over
        self._times.append(float(time_s))
        self._volumes.append(float(volume_mm3))
        while self._times and self._times[0] < time_s - self.window_s:
            self._times.popleft()
            self._volumes.popleft()

    def reset(self) -> None:
        self._times.clear()
        self._volumes.clear()

    @property
    def n_samples(self) -> int:
        return len(self._times)

    def rate_mm3_per_min(self) -> float | None:
        """Return the window's robust slope, or None when the minimum-data rules fail."""
        n = len(self._times)
        if n < self.min_samples:
            return None
        t = np.fromiter(self._times, dtype=np.float64, count=n)
        v = np.fromiter(self._volumes, dtype=np.float64, count=n)
        span = t[-1] - t[0]
        if span <= 0.0 or span < min(self.min_span_s, self.window_s):
            return None
        return robust_slope(t, v, self.bins).rate_mm3_per_min


@dataclass(frozen=True)
class Slope:
    """A robust slope in mm³/min and its standard error (from Theil–Sen's 95 % interval)."""

    rate_mm3_per_min: float
    standard_error_mm3_per_min: float


def bin_medians(t: npt.NDArray[np.float64], v: npt.NDArray[np.float64], bins: int
                ) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Reduce samples to the medians of ``bins`` equal time bins (as they are if fewer)."""
    if t.size <= bins:
        return t, v
    edges = np.linspace(t[0], t[-1], bins + 1)
    which = np.clip(np.searchsorted(edges, t, side='right') - 1, 0, bins - 1)
    index = np.flatnonzero(np.bincount(which, minlength=bins))
    return (np.asarray(ndimage.median(t, labels=which, index=index)),
            np.asarray(ndimage.median(v, labels=which, index=index)))


def robust_slope(t: npt.NDArray[np.float64], v: npt.NDArray[np.float64], bins: int) -> Slope:
    """Theil–Sen slope of (time s, volume mm³) over ``bins`` bin medians, in mm³/min."""
    tb, vb = bin_medians(t, v, bins)
    fit = stats.theilslopes(vb, tb, alpha=CONFIDENCE)
    se = (fit.high_slope - fit.low_slope) / (2.0 * Z_CONFIDENCE)
    return Slope(float(fit.slope * SECONDS_PER_MINUTE), float(se * SECONDS_PER_MINUTE))
