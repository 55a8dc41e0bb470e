"""The rate controller: finds and holds the rubbing frequency from the camera's volumes alone.

:class:`RateController` sees what a lab sees — the camera's volume estimates (``add_volume``),
the driver's actual frequency (``add_frequency``) and step-out reports (``add_step_out``) —
and, on each ``update(time_s)`` of simulated time, returns a new frequency set point or None.
The node (:mod:`clot_ros.nodes.rate_controller_node`) and ``clot-ros control``
(:mod:`clot_ros.rig.offline`) run this same class.

**Measuring a point.** After each set-point change the controller discards ``settle_s`` of
camera volumes (the clot's response: the removal rate settles within ~10-20 s of a change,
and the robot's transient), then fits a robust slope (binned Theil–Sen,
:func:`clot_ros.camera.rate.robust_slope`, with its standard error) to the next ``dwell_s``
(or longer) of volumes. It does not use the camera's own ``/camera/removal_rate_mm3_per_min``
for decisions: that is a 600-s window (``rate_window_s``), 20-40 times longer than a dwell,
and would mix many set points. The camera's volume noise (~0.23 mm³ rms per frame at 10
frames/s, weakly correlated over 2-3 frames) sets the dwell: a 15-s slope has a standard error
of ~0.15 mm³/min, a 60-s one ~0.03 — against removal rates of 0.3-1.4 mm³/min.

**Seek** (model-free search, not a sinusoidal dither). The model's removal curve is flat at
zero below ~26 Hz (a dither there sees no gradient at all), rises smoothly to a sharp peak and
falls off a cliff just above it (-45 % within 1 Hz); a dither of useful amplitude straddles
the cliff, and demodulation through a camera this noisy needs many dither periods of 30 s or
more, beyond the 10-minute budget. So the seek is a noise-aware pattern search:

1. *climb*: from the start frequency, step by ``seek_step_hz`` upward (no removal below the
   optimum's foot tells no direction; the curve's rising side is below the optimum) while a
   point is not clearly worse than the best so far (worse by ``worse_z`` standard errors); if
   the second point is already clearly worse, climb downward instead; a bound with nothing
   removed reverses the climb;
2. *refine*: a local search on the ``seek_min_step_hz`` grid around the climb's best. All
   points measured at a frequency are pooled (inverse-variance-weighted mean); the leader is
   the frequency with the highest pooled mean; the next point is the least-measured of the
   leader and its two neighbours (ties: leader, upper, lower). It goes on while the next
   point ends within ``seek_budget_s`` of engaging, then converges on the *safe side* of the
   leader: one grid step below it unless that step's pooled mean is clearly lower
   (``seek_safe_side_z`` standard errors of the difference, the errors scaled by the
   over-dispersion of repeated points, their Birge ratio). The loss is asymmetric — the
   curve rises gently to its peak and falls off a cliff just above it, so a grid step above
   the optimum costs far more than one below — and the in-loop optimum drifts upward as the
   clot is used up during the seek, above the optimum of the whole trial;
3. *hold* (converged): stay and keep measuring; a removal clearly below
   ``1 - hold_drop_fraction`` of the better of the last two points (a collapse: the robot
   stepped out or lost contact) starts the same pooled local search from that point, for half
   of ``seek_budget_s``. The slow decline of the removal as the clot shrinks (a few % a
   point) is no reason to search again: searches on the shrinking clot walked upward, 2.5-3.5
   Hz above the clot's optimum by 30 minutes (docs/control.md).

**Track** holds ``target_rate_mm3_per_min`` on the rising side: each point (measured as long
as the finest seek step), the set point moves by ``track_gain_hz_per_mm3_per_min`` x the
removal shortfall, at most ``track_max_step_hz``. When more frequency gave clearly less
removal the controller is past the optimum: it goes back to the better frequency, uses it as a
ceiling and reports the target beyond reach instead of chasing it.

**Step-out** (a report from robot_sim's diagnostics): the frequency becomes an upper limit
(minus ``seek_min_step_hz``), the point counts as removing nothing, and the controller moves
below it. **Stale input**: no camera volume for ``stale_hold_s`` holds the set point (WARN);
for ``stale_stop_s`` stops rubbing (0 Hz, ERROR); volumes coming back restart the mode from
the last good frequency. **Volume ratio**: the median of the last volumes over the median of
the first ones the controller saw; at ``stop_at_volume_ratio`` (> 0) it commands 0 Hz and
stops. **Off** commands nothing.
"""

from collections import deque
from dataclasses import dataclass, fields, replace
import math

import numpy as np

from clot_ros.camera.rate import Slope, robust_slope
from clot_ros.rig.parameters import CONTROL_OFF, CONTROL_SEEK, CONTROL_TRACK
from clot_ros.rig.parameters import RateControllerParameters as Config

# Phases reported in /controller/state.
IDLE = 'idle'  # control_mode off
WAITING = 'waiting'  # engaged, no camera volume or driver frequency yet
CLIMB = 'climb'
REFINE = 'refine'
HOLD = 'hold'  # seek converged
TRACK = 'track'
BEYOND_REACH = 'beyond_reach'  # track: the target is more than the optimum gives
STALE_HOLD = 'stale_hold'
STALE_STOP = 'stale_stop'
STOPPED = 'stopped'  # stop_at_volume_ratio reached
OK, WARN, ERROR = 'ok', 'warn', 'error'
# Slope bins per measured point: the camera's frames are reduced to this many medians (an
# outlier frame never decides; 2-5 frames a bin, about the noise's correlation length, so
# that Theil-Sen's interval is not too narrow for correlated frames).
SLOPE_BINS = 100
RATIO_SAMPLES = 10  # volumes whose median is v0, and the current volume
MIN_POINT_SAMPLES = 10  # fewest volumes a point is measured from
HOLD_REFERENCE_POINTS = 2  # hold: a collapse is measured against the better of these last


@dataclass(frozen=True)
class Point:
    """A measured point: frequency and removal speed (mm³/min, positive = shrinking)."""

    frequency_hz: float
    speed_mm3_per_min: float
    standard_error_mm3_per_min: float
    time_s: float


@dataclass(frozen=True)
class ControllerState:
    """What ``/controller/state`` reports (one diagnostic status, these key-values)."""

    control_mode: str
    phase: str
    set_point_hz: float | None
    estimated_optimum_hz: float | None
    gradient_mm3_per_min_per_hz: float | None
    target_rate_mm3_per_min: float
    error_mm3_per_min: float | None
    converged: bool
    volume_ratio: float | None
    measured_rate_mm3_per_min: float | None
    level: str
    message: str

    def key_values(self) -> dict[str, str]:
        """Return the state as the diagnostic key-values (numbers as %.6g, unknown = nan)."""
        def number(value: float | None) -> str:
            return 'nan' if value is None else f'{value:.6g}'
        return {'control_mode': self.control_mode, 'phase': self.phase,
                'set_point_hz': number(self.set_point_hz),
                'estimated_optimum_hz': number(self.estimated_optimum_hz),
                'gradient_mm3_per_min_per_hz': number(self.gradient_mm3_per_min_per_hz),
                'target_rate_mm3_per_min': number(self.target_rate_mm3_per_min),
                'error_mm3_per_min': number(self.error_mm3_per_min),
                'converged': 'true' if self.converged else 'false',
                'volume_ratio': number(self.volume_ratio),
                'measured_rate_mm3_per_min': number(self.measured_rate_mm3_per_min)}


# The keys of /controller/state's status (ControllerState.key_values), e.g. for protocols.
STATE_KEYS = tuple(f.name for f in fields(ControllerState) if f.name not in ('level', 'message'))


def check_config(config: Config) -> str | None:
    """Return why ``config`` is unusable as a whole (one line), or None."""
    if config.min_frequency_hz > config.max_frequency_hz:
        return (f'min_frequency_hz {config.min_frequency_hz:g} is above max_frequency_hz '
                f'{config.max_frequency_hz:g}')
    if config.seek_min_step_hz > config.seek_step_hz:
        return (f'seek_min_step_hz {config.seek_min_step_hz:g} is above seek_step_hz '
                f'{config.seek_step_hz:g}')
    if config.stale_stop_s < config.stale_hold_s:
        return (f'stale_stop_s {config.stale_stop_s:g} is below stale_hold_s '
                f'{config.stale_hold_s:g}')
    return None


class RateController:
    """The controller's state machine; see the module docstring."""

    def __init__(self, config: Config | None = None) -> None:
        self.config = config if config is not None else Config()
        reason = check_config(self.config)
        if reason is not None:
            raise ValueError(reason)
        self._first_volumes: list[float] = []
        self._last_volumes: deque[float] = deque(maxlen=RATIO_SAMPLES)
        self._last_volume_time: float | None = None
        self._actual_hz: float | None = None
        self._steady = False  # the driver's last two frequencies agree (not ramping)
        self._optimum: Point | None = None  # kept across modes: track's ceiling
        self._limit_hz: float | None = None
        self._reset(None)

    # --- inputs -------------------------------------------------------------------
    def add_volume(self, time_s: float, volume_mm3: float) -> None:
        """Take a camera volume estimate at ``time_s`` (simulated s)."""
        if not math.isfinite(volume_mm3):
            return
        if len(self._first_volumes) < RATIO_SAMPLES:
            self._first_volumes.append(volume_mm3)
        self._last_volumes.append(volume_mm3)
        self._last_volume_time = time_s
        if self._segment_start is not None and time_s >= self._segment_start + \
                self.config.settle_s:
            self._times.append(time_s)
            self._volumes.append(volume_mm3)

    def add_frequency(self, frequency_hz: float) -> None:
        """Take the driver's actual (ramped) frequency."""
        if math.isfinite(frequency_hz):
            self._steady = frequency_hz == self._actual_hz
            self._actual_hz = frequency_hz

    def add_step_out(self, time_s: float, stepped_out: bool) -> None:
        """Take a step-out report (robot_sim's diagnostics): the robot lost the field."""
        if not stepped_out or self._set_point is None or self._set_point <= 0.0 \
                or self._phase in (IDLE, WAITING, STALE_STOP, STOPPED):
            return
        if self._limit_hz is None or self._set_point - self.config.seek_min_step_hz \
                < self._limit_hz:
            self._limit_hz = max(self.config.min_frequency_hz,
                                 self._set_point - self.config.seek_min_step_hz)
            self._note = f'step-out at {self._set_point:.2f} Hz: limit {self._limit_hz:.2f} Hz'
        self._step_out_pending = True

    # --- configuration --------------------------------------------------------------
    def configure(self, config: Config, time_s: float) -> None:
        """Apply new settings; a new mode (or new bounds) starts over from the set point."""
        reason = check_config(config)
        if reason is not None:
            raise ValueError(reason)
        old, self.config = self.config, config
        restart = (old.control_mode != config.control_mode
                   or old.min_frequency_hz != config.min_frequency_hz
                   or old.max_frequency_hz != config.max_frequency_hz
                   or (config.control_mode == CONTROL_TRACK
                       and old.target_rate_mm3_per_min != config.target_rate_mm3_per_min)
                   or old.stop_at_volume_ratio != config.stop_at_volume_ratio)
        if restart:
            self._reset(time_s if config.control_mode != CONTROL_OFF else None)

    def _reset(self, engaged_s: float | None) -> None:
        self._phase = IDLE if self.config.control_mode == CONTROL_OFF else WAITING
        self._engaged_s = engaged_s
        self._set_point: float | None = None
        self._segment_start: float | None = None
        self._times: list[float] = []
        self._volumes: list[float] = []
        self._best: Point | None = None
        self._points: list[Point] = []
        self._step = self.config.seek_step_hz
        self._direction = 1.0
        self._reversed = False
        self._limit_hz = None
        self._ceiling: float | None = None
        self._step_out_pending = False
        self._resume_hz: float | None = None
        self._note = ''
        self._last: Point | None = None
        self._resume_phase = self._phase
        self._hold_reference: Point | None = None
        self._reseek = False  # the refinement is a search again from hold
        self._hold_recent: deque[Point] = deque(maxlen=HOLD_REFERENCE_POINTS)
        self._deadline = 0.0

    # --- the update -------------------------------------------------------------------
    def update(self, time_s: float) -> float | None:
        """Advance to ``time_s``; return the new set point (Hz) to command, or None."""
        mode = self.config.control_mode
        if mode == CONTROL_OFF:
            return None
        if self._engaged_s is None:
            self._engaged_s = time_s
        if self._phase == STOPPED:
            return None
        ratio = self.volume_ratio
        stop_ratio = self.config.stop_at_volume_ratio
        if stop_ratio > 0.0 and ratio is not None and ratio <= stop_ratio:
            self._phase = STOPPED
            self._note = f'volume ratio {ratio:.3f} reached {stop_ratio:g}: rubbing stopped'
            return self._command(0.0, time_s)
        since = self._last_volume_time if self._last_volume_time is not None \
            else self._engaged_s
        age = time_s - since
        if age >= self.config.stale_stop_s:
            if self._phase != STALE_STOP:
                self._resume_hz = self._good_frequency()
                self._phase = STALE_STOP
                self._note = f'no camera volume for {age:.1f} s: rubbing stopped'
                return self._command(0.0, time_s)
            return None
        if age >= self.config.stale_hold_s:
            if self._phase not in (STALE_HOLD, WAITING):
                self._resume_phase = self._phase
                self._phase = STALE_HOLD
                self._note = f'no camera volume for {age:.1f} s: holding the set point'
            return None
        if self._phase == STALE_HOLD:  # volumes again: measure this point afresh
            self._phase = self._resume_phase
            self._restart_segment(time_s)
            return None
        if self._phase in (WAITING, STALE_STOP):
            return self._engage(time_s)
        if self._step_out_pending:
            self._step_out_pending = False
            return self._measured(Point(float(self._set_point or 0.0), 0.0, 0.0, time_s),
                                  time_s)
        point = self._measure(time_s)
        if point is None:
            return None
        self._last = point
        return self._measured(point, time_s)

    def _engage(self, time_s: float) -> float | None:
        if self._last_volume_time is None:
            return None
        start = self._resume_hz
        if start is None:
            if self._actual_hz is None or not self._steady:
                return None  # start from where the driver settled, not mid-ramp
            start = self._actual_hz
        self._note = ''
        start = self._clip(start)
        if self.config.control_mode == CONTROL_SEEK:
            self._phase = CLIMB
            self._step = self.config.seek_step_hz
            self._direction = 1.0 if start < self._upper() else -1.0
            self._reversed = False
        else:
            self._phase = TRACK
            if self._optimum is not None:
                self._ceiling = self._optimum.frequency_hz
        return self._command(start, time_s, force=True)

    def _command(self, frequency_hz: float, time_s: float, force: bool = False) -> float | None:
        changed = force or self._set_point is None or frequency_hz != self._set_point
        self._set_point = frequency_hz
        self._restart_segment(time_s)
        return frequency_hz if changed else None

    def _restart_segment(self, time_s: float) -> None:
        self._segment_start = time_s
        self._times, self._volumes = [], []

    def _dwell_s(self) -> float:
        c = self.config
        step = self._step
        if self._phase in (TRACK, BEYOND_REACH, HOLD):
            step = c.seek_min_step_hz
        return c.dwell_s * math.sqrt(c.seek_step_hz / step)

    def _measure(self, time_s: float) -> Point | None:
        if self._segment_start is None or self._set_point is None:
            return None
        if time_s < self._segment_start + self.config.settle_s + self._dwell_s() \
                or len(self._times) < MIN_POINT_SAMPLES:
            return None
        slope: Slope = robust_slope(np.asarray(self._times), np.asarray(self._volumes),
                                    SLOPE_BINS)
        return Point(self._set_point, -slope.rate_mm3_per_min,
                     slope.standard_error_mm3_per_min, time_s)

    def _measured(self, point: Point, time_s: float) -> float | None:
        self._points.append(point)
        if self._phase == CLIMB:
            return self._climb(point, time_s)
        if self._phase == REFINE:
            return self._refine(point, time_s)
        if self._phase == HOLD:
            return self._hold(point, time_s)
        return self._track(point, time_s)

    # --- seek -------------------------------------------------------------------------
    def _worse(self, point: Point, than: Point, any_amount: bool = False,
               scale: float = 1.0) -> bool:
        margin = self.config.worse_z * scale * math.hypot(point.standard_error_mm3_per_min,
                                                          than.standard_error_mm3_per_min)
        gap = than.speed_mm3_per_min - point.speed_mm3_per_min
        return gap > 0.0 if any_amount else gap > margin

    def _significant(self, point: Point) -> bool:
        return point.speed_mm3_per_min > self.config.worse_z * \
            point.standard_error_mm3_per_min

    def _climb(self, point: Point, time_s: float) -> float | None:
        best = self._best
        # Below the curve's foot nothing is removed: a noisy point there tells no direction.
        if best is not None and self._significant(best) and self._worse(point, best):
            if not self._reversed and len(self._points) == 2:
                self._reversed = True  # started on the far side of the peak: climb down
                self._direction = -self._direction
                return self._next_climb(best.frequency_hz, time_s)
            return self._start_refine(time_s)
        if best is None or point.speed_mm3_per_min > best.speed_mm3_per_min:
            self._best = point
        return self._next_climb(point.frequency_hz, time_s)

    def _next_climb(self, from_hz: float, time_s: float) -> float | None:
        target = self._clip(from_hz + self._direction * self._step)
        if target == from_hz:  # at a bound
            best = self._best
            if best is not None and self._significant(best):
                return self._start_refine(time_s)
            if not self._reversed:  # nothing removed up to this bound: the other way
                self._reversed = True
                self._direction = -self._direction
                origin = self._points[0].frequency_hz if self._points else from_hz
                return self._command(self._clip(origin + self._direction * self._step),
                                     time_s)
            self._note = 'no removal measured between the frequency bounds'
            return self._start_refine(time_s)
        return self._command(target, time_s)

    def _start_refine(self, time_s: float, budget_s: float | None = None) -> float | None:
        """Refine around the best point until the budget's end (see the module docstring)."""
        assert self._best is not None
        c = self.config
        self._phase = REFINE
        self._step = c.seek_min_step_hz
        if budget_s is None:  # after the climb: what is left of the seek's budget
            engaged = self._engaged_s if self._engaged_s is not None else time_s
            self._deadline = engaged + c.seek_budget_s
        else:
            self._deadline = time_s + budget_s
        self._best = self._leader()
        return self._next_refine(time_s)

    def _pooled(self) -> dict[float, Point]:
        """Inverse-variance-weighted mean of every point at each frequency (on the grid)."""
        return {f: Point(f, a[1] / a[0], 1.0 / math.sqrt(a[0]), a[3])
                for f, a in self._sums().items()}

    def _sums(self, points: list[Point] | None = None) -> dict[float, list[float]]:
        """Per grid frequency: sums of weights, weighted speeds, count, time, squares.

        [sum w, sum w x, n, latest time, sum w x²]: the last for the scatter of repeats.
        """
        sums: dict[float, list[float]] = {}
        for p in self._points if points is None else points:
            if p.frequency_hz <= 0.0:
                continue
            key = round(p.frequency_hz, 6)
            w = 1.0 / max(p.standard_error_mm3_per_min, 1e-6) ** 2
            acc = sums.setdefault(key, [0.0, 0.0, 0.0, 0.0, 0.0])
            acc[0] += w
            acc[1] += w * p.speed_mm3_per_min
            acc[2] += 1.0
            acc[3] = max(acc[3], p.time_s)
            acc[4] += w * p.speed_mm3_per_min ** 2
        return sums

    def _overdispersion(self, points: list[Point] | None = None) -> float:
        """Return the Birge ratio of the repeated points (at least 1).

        How much more the points at one frequency scatter than their slopes' standard
        errors say, pooled over the frequencies measured more than once.
        """
        chi2 = dof = 0.0
        for w, ws, n, _, wss in self._sums(points).values():
            if n >= 2:
                chi2 += max(0.0, wss - ws * ws / w)
                dof += n - 1.0
        return max(1.0, math.sqrt(chi2 / dof)) if dof > 0.0 else 1.0

    def _leader(self) -> Point:
        pooled = self._pooled()
        if not pooled:
            assert self._best is not None
            return self._best
        return max(pooled.values(), key=lambda p: p.speed_mm3_per_min)

    def _safe_side(self, leader: Point) -> Point:
        """Return the point to converge at: the step below the leader unless clearly worse.

        Clearly: by ``seek_safe_side_z`` standard errors of the difference, scaled by the
        over-dispersion; see the module docstring.
        """
        z = self.config.seek_safe_side_z
        step = self.config.seek_min_step_hz
        below = self._pooled().get(round(leader.frequency_hz - step, 6))
        if z <= 0.0 or below is None:
            return leader
        margin = z * self._overdispersion() * math.hypot(
            leader.standard_error_mm3_per_min, below.standard_error_mm3_per_min)
        return below if leader.speed_mm3_per_min - below.speed_mm3_per_min <= margin \
            else leader

    def _next_refine(self, time_s: float) -> float | None:
        c = self.config
        point_s = c.settle_s + self._dwell_s()
        if time_s + point_s > self._deadline:
            return self._converge(time_s)
        best = self._best
        assert best is not None
        counts: dict[float, int] = {}
        for p in self._points:
            key = round(p.frequency_hz, 6)
            counts[key] = counts.get(key, 0) + 1
        b = best.frequency_hz
        # The leader, then its upper and lower neighbours: the least measured goes next.
        options = [f for f in (b, b + self._step, b - self._step) if self._clip(f) == f]
        if not options:
            options = [self._clip(b)]
        target = min(options, key=lambda f: counts.get(round(f, 6), 0))
        if target == self._set_point:  # the same frequency: nothing to settle, a fresh window
            self._restart_segment(time_s - c.settle_s)
            return None
        return self._command(target, time_s)

    def _refine(self, point: Point, time_s: float) -> float | None:
        self._best = self._leader()
        return self._next_refine(time_s)

    def _converge(self, time_s: float) -> float | None:
        assert self._best is not None
        self._phase = HOLD
        if not self._reseek:  # a search again from hold converges at its leader
            self._best = self._safe_side(self._best)
        self._optimum = self._best
        self._hold_reference = self._best
        self._hold_recent.clear()
        return self._command(self._best.frequency_hz, time_s)

    def _hold(self, point: Point, time_s: float) -> float | None:
        # The reference is the better of the previous two points, and "clearly" is scaled by
        # the scatter of the repeated points: the removal declines slowly as the clot is used
        # up (a few % a point), which is no reason to search again; a collapse is (over two
        # points: the window of the first may straddle it), and so is a step-out.
        recent = self._hold_recent
        ref = max(recent, key=lambda p: p.speed_mm3_per_min) if recent else \
            self._hold_reference
        assert ref is not None
        recent.append(point)
        floor = replace(ref, speed_mm3_per_min=ref.speed_mm3_per_min
                        * (1.0 - self.config.hold_drop_fraction))
        stepped_out = self._limit_hz is not None and point.frequency_hz > self._limit_hz
        scatter = self._overdispersion(self._points[:-1])  # of the points before this one
        if stepped_out or self._worse(point, floor, scale=scatter):
            self._note = (f'removal fell to {point.speed_mm3_per_min:.3f} mm3/min at '
                          f'{point.frequency_hz:.2f} Hz: seeking again')
            # A local search at the finest step: the optimum moves little as the clot changes,
            # and a full climb would cross the cliff above it.
            self._points = [point]
            self._best = point
            self._reseek = True
            return self._start_refine(time_s, self.config.seek_budget_s / 2.0)
        # The next point at the same frequency: nothing to settle, a fresh window.
        self._restart_segment(time_s - self.config.settle_s)
        return None

    # --- track ------------------------------------------------------------------------
    def _track(self, point: Point, time_s: float) -> float | None:
        c = self.config
        target = -c.target_rate_mm3_per_min
        previous = self._points[-2] if len(self._points) >= 2 else None
        if (previous is not None
                and point.frequency_hz >= previous.frequency_hz + c.seek_min_step_hz
                and self._significant(previous) and self._worse(point, previous)):
            # Clearly more frequency (not the small steps near the target, where noise would
            # decide), clearly less removal: past the optimum.
            self._ceiling = previous.frequency_hz
            self._optimum = previous
            self._phase = BEYOND_REACH if target > previous.speed_mm3_per_min else TRACK
            return self._command(previous.frequency_hz, time_s)
        if self._ceiling is not None and point.frequency_hz >= self._ceiling \
                and not self._significant(point):
            # Nothing removed at the ceiling: it was noise, not an optimum. Climb on.
            self._ceiling = None
            self._optimum = None
        shortfall = target - point.speed_mm3_per_min
        step = max(-c.track_max_step_hz, min(c.track_max_step_hz,
                                            c.track_gain_hz_per_mm3_per_min * shortfall))
        upper = self._upper() if self._ceiling is None else min(self._upper(), self._ceiling)
        new = max(c.min_frequency_hz, min(upper, point.frequency_hz + step))
        at_ceiling = step > 0.0 and new >= upper and upper == self._ceiling
        self._phase = BEYOND_REACH if at_ceiling and shortfall > self._tolerance() else TRACK
        return self._command(new, time_s)

    def _tolerance(self) -> float:
        return self.config.track_tolerance_fraction * abs(self.config.target_rate_mm3_per_min)

    # --- helpers ----------------------------------------------------------------------
    def _upper(self) -> float:
        top = self.config.max_frequency_hz
        return top if self._limit_hz is None else min(top, self._limit_hz)

    def _clip(self, frequency_hz: float) -> float:
        return max(self.config.min_frequency_hz, min(self._upper(), frequency_hz))

    def _good_frequency(self) -> float | None:
        if self._best is not None:
            return self._best.frequency_hz
        return self._set_point if self._set_point else None

    @property
    def volume_ratio(self) -> float | None:
        """Estimated v/v0 (medians of the last and the first camera volumes)."""
        if not self._first_volumes:
            return None
        v0 = float(np.median(self._first_volumes))
        return float(np.median(self._last_volumes)) / v0 if v0 > 0.0 else None

    @property
    def points(self) -> list[Point]:
        """The points measured since the mode started, in order."""
        return list(self._points)

    @property
    def phase(self) -> str:
        return self._phase

    @property
    def set_point_hz(self) -> float | None:
        return self._set_point

    def state(self) -> ControllerState:
        """Return the controller's state for ``/controller/state``."""
        c = self.config
        last = self._last
        rate = None if last is None else -last.speed_mm3_per_min
        error = None
        if c.control_mode == CONTROL_TRACK and rate is not None:
            error = rate - c.target_rate_mm3_per_min
        converged = False
        if c.control_mode == CONTROL_SEEK:
            converged = self._phase == HOLD
        elif c.control_mode == CONTROL_TRACK:
            converged = self._phase == TRACK and error is not None \
                and abs(error) <= self._tolerance()
        level, message = OK, self._note or self._phase
        if self._phase == STALE_HOLD or self._phase == BEYOND_REACH:
            level = WARN
            if self._phase == BEYOND_REACH and self._optimum is not None:
                message = (f'target {c.target_rate_mm3_per_min:g} mm3/min beyond reach: best '
                           f'{-self._optimum.speed_mm3_per_min:.3f} mm3/min at '
                           f'{self._optimum.frequency_hz:.2f} Hz')
        elif self._phase == STALE_STOP:
            level = ERROR
        elif self._limit_hz is not None:
            level = WARN
        optimum = self._optimum if c.control_mode == CONTROL_SEEK or self._ceiling else None
        if optimum is None and c.control_mode == CONTROL_SEEK and self._best is not None:
            optimum = self._best
        return ControllerState(
            control_mode=c.control_mode, phase=self._phase, set_point_hz=self._set_point,
            estimated_optimum_hz=None if optimum is None else optimum.frequency_hz,
            gradient_mm3_per_min_per_hz=self._gradient(),
            target_rate_mm3_per_min=c.target_rate_mm3_per_min, error_mm3_per_min=error,
            converged=converged, volume_ratio=self.volume_ratio,
            measured_rate_mm3_per_min=rate, level=level, message=message)

    def _gradient(self) -> float | None:
        """d(rate)/d(frequency) between the last two points at different frequencies."""
        if not self._points:
            return None
        last = self._points[-1]
        for other in reversed(self._points[:-1]):
            if other.frequency_hz != last.frequency_hz:
                return -(last.speed_mm3_per_min - other.speed_mm3_per_min) / \
                    (last.frequency_hz - other.frequency_hz)
        return None

