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
from scipy import ndimage, stats

from clot_ros.units import SECONDS_PER_MINUTE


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
        if n > self.bins:
            edges = np.linspace(t[0], t[-1], self.bins + 1)
            which = np.clip(np.searchsorted(edges, t, side='right') - 1, 0, self.bins - 1)
            index = np.flatnonzero(np.bincount(which, minlength=self.bins))
            t = np.asarray(ndimage.median(t, labels=which, index=index))
            v = np.asarray(ndimage.median(v, labels=which, index=index))
        slope = stats.theilslopes(v, t).slope
        return float(slope * SECONDS_PER_MINUTE)
