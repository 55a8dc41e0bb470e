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
input on ``/diagnostics``.

Re-simulation: replaying a run's input topics (:data:`clot_ros.topics.INPUT_TOPICS`) into a
fresh robot_sim reproduces its outputs when the replayer follows robot_sim's ``/clock``
(``use_sim_time``: on each ``/clock`` t, publish the recorded inputs whose log time is ≤ t).
JointStates carry their stamps and may also arrive early (they are queued by stamp).
"""

from collections import deque
from dataclasses import dataclass

TICK_HZ = 50
TICK_NS = 1_000_000_000 // TICK_HZ
TICK_PERIOD_S = TICK_NS * 1e-9


def tick_time_ns(tick: int) -> int:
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
