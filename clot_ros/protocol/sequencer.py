"""Run a protocol's steps against time and the rig's observations (pure, no rclpy).

:class:`Sequencer` is a state machine fed with events in simulated time (integer
nanoseconds): :meth:`~Sequencer.begin`, :meth:`~Sequencer.on_time` (a deadline passed),
:meth:`~Sequencer.on_volume` (``/camera/volume_mm3``), :meth:`~Sequencer.on_controller_state`
(``/controller/state`` key-values), :meth:`~Sequencer.on_applied` (a set step's parameter
service answered). Each returns what to do, in order: :class:`Apply` (send a set step to its
node, then call ``on_applied``) and :class:`Record` (log and publish a step event).

Timing: a set step takes no protocol time. A ``wait`` ends ``duration_s`` after the previous
wait ended (or the protocol began), not after the parameter services answered, so a protocol's
schedule does not drift by their round trips; a conditional wait ends when its condition holds
(the schedule goes on from there) or, at the latest, ``timeout_s`` after the previous wait.
The volume ratio is ``/camera/volume_mm3`` over the first estimate received: the camera
calibrates its first estimate on the initial clot, so that is v0, what the camera (and the
rate_controller's ``stop_at_volume_ratio``) calls v/v0.
"""

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from clot_ros.protocol.parse import resolve
from clot_ros.protocol.steps import (
    CONTROLLER_CONVERGED_KEY,
    ON_TIMEOUT_CONTINUE,
    Protocol,
    SetParameters,
    Step,
    Wait,
    WaitConverged,
    WaitVolumeRatio,
)
from clot_ros.units import NS_PER_S

STARTED = 'started'
DONE = 'done'
TIMED_OUT = 'timed_out'
FAILED = 'failed'
FINISHED = 'finished'  # the protocol's last record (step None)


@dataclass(frozen=True)
class Record:
    """A step event at simulated time ``t_ns``; ``step`` None for the protocol's end."""

    t_ns: int
    step: Step | None
    event: str
    detail: str
    values: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class Apply:
    """Set ``values`` on ``node`` (the set step ``step``); answer with ``on_applied``."""

    step: Step
    node: str
    values: dict[str, Any]


Output = Record | Apply


def _seconds(t_ns: int) -> float:
    return t_ns / NS_PER_S


def _describe(values: Mapping[str, Any]) -> str:
    return ', '.join(f'{k} = {v}' for k, v in values.items())


class Sequencer:
    """Runs ``protocol`` step by step; see the module docstring."""

    def __init__(self, protocol: Protocol) -> None:
        self.protocol = protocol
        self.outcome: str | None = None  # FINISHED or FAILED once over
        self.failure = ''
        self.first_volume_mm3: float | None = None
        self.volume_ratio: float | None = None
        self.controller_state: dict[str, str] = {}
        self._index = 0
        self._begun = False
        self._in_step = False
        self._awaiting: Apply | None = None
        self._schedule_ns = 0
        self._origin_ns = 0
        self._deadline_ns: int | None = None
        self._converged = False

    # -- state ----------------------------------------------------------------------------
    @property
    def begun(self) -> bool:
        return self._begun

    @property
    def over(self) -> bool:
        return self.outcome is not None

    @property
    def current(self) -> Step | None:
        """The step running now (None before the start and after the end)."""
        if not self._begun or self.over:
            return None
        return self.protocol.steps[self._index]

    @property
    def deadline_ns(self) -> int | None:
        """When :meth:`on_time` must be called next (None: no deadline pending)."""
        return self._deadline_ns if self._in_step and not self.over else None

    @property
    def waiting_for_time(self) -> bool:
        """Whether the protocol waits (the rig's clock must run), not applying a step."""
        return self.over or (self._begun and self._awaiting is None)

    def position(self) -> str:
        """Where the protocol is, for a log line: ``step 3 of 5 (lysis)``."""
        step = self.current
        if step is None:
            return self.outcome or 'not started'
        return f'step {step.index} of {len(self.protocol.steps)} ({step.name})'

    # -- events ---------------------------------------------------------------------------
    def begin(self, t_ns: int) -> list[Output]:
        """Start the protocol at ``t_ns`` (its schedule's origin)."""
        if self._begun:
            return []
        self._begun = True
        self._schedule_ns = self._origin_ns = t_ns
        return self._run(t_ns)

    def on_time(self, t_ns: int) -> list[Output]:
        return self._run(t_ns) if self._begun else []

    def on_volume(self, t_ns: int, volume_mm3: float) -> list[Output]:
        if self.first_volume_mm3 is None:
            if volume_mm3 <= 0.0:
                return []
            self.first_volume_mm3 = volume_mm3
        self.volume_ratio = volume_mm3 / self.first_volume_mm3
        step = self.current
        if step is not None and isinstance(step.action, WaitVolumeRatio):
            return self._run(t_ns)
        return []

    def on_controller_state(self, t_ns: int, values: Mapping[str, str]) -> list[Output]:
        # The latest known value of each key: an unknown one (``nan``, as the controller reports
        # after it is switched off or restarted) keeps the value it had, so that a protocol can
        # switch the controller off and then hold its estimated optimum.
        for key, value in values.items():
            if value.strip().lower() != 'nan' or key not in self.controller_state:
                self.controller_state[key] = value
        step = self.current
        if step is not None and isinstance(step.action, WaitConverged) and self._in_step:
            self._converged = values.get(CONTROLLER_CONVERGED_KEY) == 'true'
            return self._run(t_ns)
        return []

    def on_applied(self, t_ns: int, reason: str | None = None) -> list[Output]:
        """Take the answer to the pending :class:`Apply` (``reason``: why it was refused)."""
        pending = self._awaiting
        if pending is None:
            return []
        self._awaiting = None
        if reason is not None:
            return self._fail(t_ns, pending.step, f'{pending.node} refused: {reason}')
        out: list[Output] = [Record(t_ns, pending.step, DONE,
                                    f'{pending.node}: {_describe(pending.values)}',
                                    pending.values)]
        self._next()
        return out + self._run(t_ns)

    # -- stepping -------------------------------------------------------------------------
    def _next(self) -> None:
        self._index += 1
        self._in_step = False
        self._deadline_ns = None

    def _fail(self, t_ns: int, step: Step | None, reason: str) -> list[Output]:
        label = f'{step.label}: ' if step is not None else ''
        self.outcome = FAILED
        self.failure = f'{label}{reason}'
        return [Record(t_ns, step, FAILED, reason),
                Record(t_ns, None, FAILED, self.failure)]

    def _run(self, t_ns: int) -> list[Output]:
        out: list[Output] = []
        steps = self.protocol.steps
        while not self.over and self._awaiting is None:
            if self._index >= len(steps):
                self.outcome = FINISHED
                took_s = _seconds(t_ns - self._origin_ns)
                out.append(Record(t_ns, None, FINISHED, f'{len(steps)} steps in {took_s:.2f} s'))
                break
            step = steps[self._index]
            action = step.action
            if not self._in_step:
                self._in_step = True
                self._converged = False
                if isinstance(action, SetParameters):
                    values, reason = resolve(action, self.controller_state)
                    if reason is not None:
                        out.append(Record(t_ns, step, STARTED, step.kind))
                        return out + self._fail(t_ns, step, reason)
                    out.append(Record(t_ns, step, STARTED, f'{action.node}: {_describe(values)}',
                                      values))
                    self._awaiting = Apply(step, action.node, values)
                    out.append(self._awaiting)
                    break
                out.append(Record(t_ns, step, STARTED, self._wait_text(action)))
                if isinstance(action, Wait):
                    self._deadline_ns = self._schedule_ns + round(action.duration_s * NS_PER_S)
                else:
                    self._deadline_ns = self._schedule_ns + round(action.timeout_s * NS_PER_S)
            assert self._deadline_ns is not None  # set when a wait starts
            if isinstance(action, Wait):
                if t_ns < self._deadline_ns:
                    break
                self._schedule_ns = self._deadline_ns
                out.append(Record(t_ns, step, DONE, f'waited {action.duration_s:g} s'))
                self._next()
                continue
            assert isinstance(action, (WaitVolumeRatio, WaitConverged))
            if self._condition_met(action):
                self._schedule_ns = max(t_ns, self._schedule_ns)
                out.append(Record(t_ns, step, DONE, self._met_text(action)))
                self._next()
                continue
            if t_ns < self._deadline_ns:
                break
            if action.on_timeout != ON_TIMEOUT_CONTINUE:
                out.append(Record(t_ns, step, TIMED_OUT, f'after {action.timeout_s:g} s'))
                return out + self._fail(t_ns, step, f'{step.kind} timed out after '
                                                    f'{action.timeout_s:g} s')
            self._schedule_ns = self._deadline_ns
            out.append(Record(t_ns, step, TIMED_OUT,
                              f'after {action.timeout_s:g} s: going on'))
            self._next()
        return out

    def _condition_met(self, action: WaitVolumeRatio | WaitConverged) -> bool:
        if isinstance(action, WaitVolumeRatio):
            return self.volume_ratio is not None and self.volume_ratio <= action.volume_ratio
        return self._converged

    def _wait_text(self, action: Wait | WaitVolumeRatio | WaitConverged) -> str:
        if isinstance(action, Wait):
            return f'{action.duration_s:g} s'
        if isinstance(action, WaitVolumeRatio):
            return (f'until v/v0 <= {action.volume_ratio:g} (timeout {action.timeout_s:g} s, '
                    f'then {action.on_timeout})')
        return f'until the controller converges (timeout {action.timeout_s:g} s, then ' \
               f'{action.on_timeout})'

    def _met_text(self, action: WaitVolumeRatio | WaitConverged) -> str:
        if isinstance(action, WaitVolumeRatio):
            return f'v/v0 = {self.volume_ratio:.4f}'
        optimum = self.controller_state.get('estimated_optimum_hz')
        return 'converged' + (f' (estimated optimum {optimum} Hz)' if optimum else '')
