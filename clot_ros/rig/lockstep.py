"""Simulated time of the rig: the tick, and robot_sim's lock-step with its input publishers.

robot_sim owns time. It publishes ``/clock`` in ticks of ``TICK_NS`` (50 Hz of simulated
time) and steps the physics from one tick to the next. The nodes that feed it —
magnet_driver (``/magnets/joint_states``) and syringe_pump (``/pump/flow_rate_ml_per_h``,
``/pump/lytic_concentration_iu_per_ml``) — run a timer of period ``TICK_PERIOD_S`` on
simulated time, so each publishes exactly one sample per tick, stamped (or logged) at that tick.

Lock-step, tick k (t_k = k · TICK_NS):

1. robot_sim publishes ``/clock`` = t_k and its outputs, stamped t_k (the state at t_k);
2. it waits until every *connected* input (a subscription with at least one matched
   publisher) has delivered its sample for tick k: a JointState stamped ≥ t_k, or the next
   Float64 on a pump topic. Tick 0 waits for nothing (timers first fire at t_1);
3. it integrates [t_k, t_k+1) with the latest inputs: φ(t) = φ + ω (t − t_stamp) from the
   latest JointState with stamp ≤ t_k, the latest pump values;
4. it waits for the wall clock when ``real_time_factor`` > 0, then goes on with tick k+1.

So robot_sim's outputs depend only on the content and order of its inputs, never on how
fast they arrive: the same seed and the same input messages give the same outputs, at any
``real_time_factor`` and machine load. A missing publisher cannot stall the rig: after
``input_timeout_s`` of wall time robot_sim goes on with the values it has, and counts a late
input on ``/diagnostics``. A timeout that fires while the inputs sit queued (a busy executor
ran the watchdog first) is not a timeout: the inputs already received are taken
(``drain_inputs``) before the tick is declared late, so determinism is lost only when an input
really did not come.

:class:`LockstepScheduler` is that loop, with the wall clock injected and the node's work
(integrate, publish, arm a pacing timer) as callbacks, so that it is tested without ROS.

Re-simulation: replaying a run's input topics (:data:`clot_ros.ros.topics.INPUT_TOPICS`) into a
fresh robot_sim reproduces its outputs when the replayer follows robot_sim's ``/clock``
(``use_sim_time``: on each ``/clock`` t, publish the recorded inputs whose log time is ≤ t).
JointStates carry their stamps and may also arrive early (they are queued by stamp).
"""

from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

TICK_HZ = 50
TICK_NS = 1_000_000_000 // TICK_HZ
TICK_PERIOD_S = TICK_NS * 1e-9


def tick_time_ns(tick: int) -> int:
    """Return the simulated time of ``tick`` (ns)."""
    return tick * TICK_NS


@dataclass(frozen=True)
class JointSample:
    """Magnet joint angle φ (rad) and velocity ω (rad/s) at ``stamp_ns`` of simulated time."""

    stamp_ns: int
    angle_rad: float
    velocity_rad_per_s: float


class InputGate:
    """Which inputs of the current tick have arrived (robot_sim's step 2)."""

    def __init__(self, stamped: tuple[str, ...], unstamped: tuple[str, ...]) -> None:
        self._stamped = stamped
        self._topics = stamped + unstamped
        self._tick_ns = 0
        self._waiting = False
        self._fresh = dict.fromkeys(self._topics, True)
        self._latest_stamp = dict.fromkeys(stamped, -1)

    def open(self, tick_ns: int, wait: bool = True) -> None:
        """Start waiting for the samples of the tick at ``tick_ns``."""
        self._tick_ns = tick_ns
        self._waiting = wait
        for topic in self._topics:
            if topic in self._latest_stamp:
                self._fresh[topic] = self._latest_stamp[topic] >= tick_ns
            else:
                self._fresh[topic] = False

    def offer(self, topic: str, stamp_ns: int | None = None) -> None:
        if stamp_ns is None:
            self._fresh[topic] = True
            return
        if stamp_ns > self._latest_stamp[topic]:
            self._latest_stamp[topic] = stamp_ns
        if stamp_ns >= self._tick_ns:
            self._fresh[topic] = True

    def missing(self, connected: set[str]) -> list[str]:
        """Return the connected inputs whose sample for this tick has not arrived yet."""
        if not self._waiting:
            return []
        return [t for t in self._topics if t in connected and not self._fresh[t]]


class JointQueue:
    """JointStates by stamp; :meth:`at` gives the one in effect at a time (latest ≤ t)."""

    def __init__(self, initial: JointSample) -> None:
        self.current = initial
        self._pending: deque[JointSample] = deque()

    def push(self, sample: JointSample) -> None:
        if self._pending and sample.stamp_ns < self._pending[-1].stamp_ns:
            return  # out of order: a stale sample from a second publisher; ignore it
        self._pending.append(sample)

    def at(self, time_ns: int) -> JointSample:
        while self._pending and self._pending[0].stamp_ns <= time_ns:
            self.current = self._pending.popleft()
        return self.current


class LockstepScheduler:
    """robot_sim's loop: publish tick k, wait for the inputs of tick k, integrate, pace.

    :param stamped_inputs: topics whose samples carry a stamp (joint states);
    :param unstamped_inputs: topics whose every message is the next tick's sample (pump);
    :param wall_clock_s: a monotonic clock in seconds (``time.monotonic``);
    :param connected_inputs: the input topics that have a publisher now;
    :param advance: ``advance(k)`` integrates [t_k, t_k+1);
    :param publish: ``publish(k)`` publishes the state at t_k;
    :param set_pacing: arms (True) or stops (False) the node's pacing timer, whose every
        expiry calls :meth:`on_pacing_tick` (as fast as possible: a zero period);
    :param on_begin, on_late, on_finish: the run started; inputs ``missing`` for tick k
        after ``input_timeout_s`` (the rig goes on without them); ``duration_ns`` reached.
    :param drain_inputs: hands the input samples already received but not yet delivered to
        :meth:`offer` (called once the wall time is up, before a tick is declared late).

    ``real_time_factor`` and ``input_timeout_s`` may change at any time
    (:meth:`set_real_time_factor` after the node re-created its timer, armed).
    """

    def __init__(self, stamped_inputs: tuple[str, ...], unstamped_inputs: tuple[str, ...], *,
                 wall_clock_s: Callable[[], float],
                 connected_inputs: Callable[[], set[str]],
                 advance: Callable[[int], None], publish: Callable[[int], None],
                 set_pacing: Callable[[bool], None],
                 on_begin: Callable[[], None] = lambda: None,
                 on_late: Callable[[list[str], int], None] = lambda missing, tick: None,
                 on_finish: Callable[[int], None] = lambda tick: None,
                 drain_inputs: Callable[[], None] = lambda: None,
                 duration_ns: int = 0, real_time_factor: float = 1.0,
                 input_timeout_s: float = 2.0, startup_timeout_s: float = 3.0) -> None:
        self._gate = InputGate(stamped_inputs, unstamped_inputs)
        self._now = wall_clock_s
        self._connected_inputs = connected_inputs
        self._advance = advance
        self._publish = publish
        self._pace = set_pacing
        self._on_begin = on_begin
        self._on_late = on_late
        self._on_finish = on_finish
        self._drain_inputs = drain_inputs
        self._draining = False
        self.duration_ns = duration_ns
        self.real_time_factor = real_time_factor
        self.input_timeout_s = input_timeout_s
        self.startup_timeout_s = startup_timeout_s
        self.tick = 0
        self.started = False
        self.finished = False
        self.late_inputs = 0
        self.wall_start_s = 0.0
        self.wall_end_s: float | None = None
        self._ready: Callable[[], bool] = lambda: True
        self._start_requested_s: float | None = None
        self._connected: set[str] = set()
        self._gate_wall_s = 0.0
        self._due = False
        self._pacing_active = False  # the node's timer starts cancelled

    @property
    def sim_time_s(self) -> float:
        return self.tick * TICK_PERIOD_S

    @property
    def wall_time_s(self) -> float:
        """Wall seconds since the run began (to its end once finished)."""
        if not self.started:
            return 0.0
        end = self.wall_end_s if self.wall_end_s is not None else self._now()
        return end - self.wall_start_s

    def request_start(self, ready: Callable[[], bool] | None = None) -> None:
        """Begin once ``ready()`` (checked by :meth:`poll`) or after ``startup_timeout_s``."""
        if ready is not None:
            self._ready = ready
        self._start_requested_s = self._now()

    def poll(self) -> None:
        """Run the watchdog (a wall-clock timer): start, or look for inputs timing out."""
        if not self.started:
            if self._start_requested_s is not None and (
                    self._ready() or self._now() - self._start_requested_s
                    > self.startup_timeout_s):
                self._begin()
            return
        self.try_advance()

    def offer(self, topic: str, stamp_ns: int | None = None) -> None:
        """Count an input sample (``stamp_ns`` for stamped inputs); step if it was the last."""
        self._gate.offer(topic, stamp_ns)
        if not self._draining:
            self.try_advance()

    def on_pacing_tick(self) -> None:
        self._due = True
        self.try_advance()

    def set_real_time_factor(self, factor: float) -> None:
        """Apply a new ``real_time_factor`` (the node has re-created its pacing timer, armed)."""
        self.real_time_factor = factor
        self._pacing_active = True
        if self.started and not self.finished:
            self._rearm()
        else:
            self._set_pacing(False)

    def stop_after_next_tick(self) -> None:
        """End the run at the next tick, as if ``duration_ns`` ended there."""
        if not self.finished:
            self.duration_ns = tick_time_ns(self.tick + 1)

    def try_advance(self) -> None:
        """Integrate and publish the next tick if its inputs are in and it is due."""
        if not self.started or self.finished:
            return
        missing = self._gate.missing(self._connected)
        if missing:
            if self._now() - self._gate_wall_s < self.input_timeout_s:
                self._set_pacing(self.real_time_factor > 0.0)
                return
            self._draining = True  # queued behind the watchdog: not late
            try:
                self._drain_inputs()
            finally:
                self._draining = False
            missing = self._gate.missing(self._connected)
        if missing:
            self.late_inputs += 1
            self._on_late(missing, self.tick)
        if self.real_time_factor > 0.0 and not self._due:
            return
        self._due = False
        self._advance(self.tick)
        self.tick += 1
        self._publish(self.tick)
        if self.duration_ns > 0 and tick_time_ns(self.tick) >= self.duration_ns:
            self._finish()
            return
        self._gate.open(tick_time_ns(self.tick))
        self._rearm()

    def _begin(self) -> None:
        self.started = True
        self.wall_start_s = self._now()
        self._on_begin()
        self._publish(0)
        self._gate.open(0, wait=False)  # the input timers first fire at t_1
        self._rearm()

    def _rearm(self) -> None:
        self._gate_wall_s = self._now()
        self._connected = self._connected_inputs()
        if self.real_time_factor > 0.0:
            self._set_pacing(True)
        else:
            # As fast as possible: the inputs' callbacks step the rig; the pacing timer only
            # runs when there is nothing to wait for (it yields to the executor each tick).
            self._set_pacing(not self._gate.missing(self._connected))

    def _set_pacing(self, active: bool) -> None:
        if active != self._pacing_active:
            self._pace(active)
        self._pacing_active = active

    def _finish(self) -> None:
        self.finished = True
        self.wall_end_s = self._now()
        self._set_pacing(False)
        self._on_finish(self.tick)
