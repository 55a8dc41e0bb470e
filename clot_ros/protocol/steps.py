"""The steps of a protocol and the keys each kind takes (no rclpy).

Two families:

- **set steps** (``set_magnets``, ``set_pump``, ``set_controller``) set parameters of one rig
  node through its parameter service; their keys are that node's runtime parameters, checked
  against the node's own declarations in :mod:`clot_ros.rig.parameters` (type, range,
  choices, read-only), so a protocol accepts exactly what the node accepts;
- **waits** (``wait``, ``wait_volume_ratio``, ``wait_converged``), whose keys are the settings
  dataclasses below (:func:`clot_ros.schema.setting`). Every conditional wait has a timeout.

A set value may also be ``{controller_state: KEY}``: the latest value of that key of
``/controller/state`` when the step runs (e.g. ``frequency_hz: {controller_state:
estimated_optimum_hz}`` holds the optimum a seek found), checked against the same range then.
"""

from dataclasses import dataclass
from typing import Any

from clot_ros.control.controller import STATE_KEYS
from clot_ros.rig.parameters import (
    MagnetDriverParameters,
    RateControllerParameters,
    SyringePumpParameters,
)
from clot_ros.schema import setting

MAX_WAIT_S = 1e7  # as robot_sim's duration_s: a protocol cannot outlast the longest run
ON_TIMEOUT_FAIL = 'fail'  # a wait that times out ends the protocol as failed (exit 1)
ON_TIMEOUT_CONTINUE = 'continue'  # ... or goes on with the next step
ON_TIMEOUT = (ON_TIMEOUT_FAIL, ON_TIMEOUT_CONTINUE)
# /controller/state (the rate_controller's DiagnosticArray): the status and its key-values.
CONTROLLER_STATUS = 'rate_controller: state'
CONTROLLER_CONVERGED_KEY = 'converged'
CONTROLLER_STATE_KEYS = STATE_KEYS  # the key-values of clot_ros.control.ControllerState
CONTROLLER_STATE_REF = 'controller_state'  # a set value {controller_state: KEY}


@dataclass(frozen=True)
class SetKind:
    """A set-step kind: the node it sets and the dataclass that declares its parameters."""

    node: str
    parameters: type


def set_kinds() -> dict[str, SetKind]:
    """Return kind -> :class:`SetKind` of every set step."""
    return {
        'set_magnets': SetKind('magnet_driver', MagnetDriverParameters),
        'set_pump': SetKind('syringe_pump', SyringePumpParameters),
        'set_controller': SetKind('rate_controller', RateControllerParameters),
    }


@dataclass(frozen=True, kw_only=True)
class Wait:
    """``wait``: let simulated time pass."""

    duration_s: float = setting('Simulated time to wait (s), counted from the end of the '
                                'previous wait.', unit='s', low=0.0, high=MAX_WAIT_S,
                                low_open=True)


@dataclass(frozen=True, kw_only=True)
class WaitVolumeRatio:
    """``wait_volume_ratio``: until the camera's estimate v/v0 is at or below a ratio."""

    volume_ratio: float = setting(
        'Wait until /camera/volume_mm3 over its first value is at or below this.',
        low=0.0, high=1.0, low_open=True)
    timeout_s: float = setting('Simulated seconds to wait at most.', unit='s', low=0.0,
                               high=MAX_WAIT_S, low_open=True)
    on_timeout: str = setting('fail: end the protocol as failed; continue: go on.',
                              default=ON_TIMEOUT_FAIL, choices=ON_TIMEOUT)


@dataclass(frozen=True, kw_only=True)
class WaitConverged:
    """``wait_converged``: until /controller/state says ``converged`` = ``true``."""

    timeout_s: float = setting('Simulated seconds to wait at most.', unit='s', low=0.0,
                               high=MAX_WAIT_S, low_open=True)
    on_timeout: str = setting('fail: end the protocol as failed; continue: go on.',
                              default=ON_TIMEOUT_FAIL, choices=ON_TIMEOUT)


WAIT_KINDS: dict[str, type] = {
    'wait': Wait,
    'wait_volume_ratio': WaitVolumeRatio,
    'wait_converged': WaitConverged,
}


@dataclass(frozen=True)
class ControllerStateRef:
    """A set value taken from the latest ``/controller/state`` when the step runs."""

    key: str


@dataclass(frozen=True)
class SetParameters:
    """A set step's action: parameter name -> value (or a reference) on ``node``."""

    node: str
    values: dict[str, Any]
    declarations: type  # the dataclass that declares them (checks resolved references)


Action = SetParameters | Wait | WaitVolumeRatio | WaitConverged


@dataclass(frozen=True)
class Step:
    """One step: its position (1-based), name (default: its kind), kind and action."""

    index: int
    name: str
    kind: str
    action: Action

    @property
    def label(self) -> str:
        """How messages name the step: ``step 3 (lysis)``."""
        return f'step {self.index} ({self.name})'


@dataclass(frozen=True)
class Protocol:
    """A parsed protocol file."""

    name: str
    description: str
    path: str
    steps: tuple[Step, ...]

    def nodes(self) -> dict[str, Step]:
        """Return node -> the first step that sets it (the nodes the protocol needs)."""
        needed: dict[str, Step] = {}
        for step in self.steps:
            if isinstance(step.action, SetParameters):
                needed.setdefault(step.action.node, step)
        return needed

    def uses(self, action_type: type) -> bool:
        return any(isinstance(step.action, action_type) for step in self.steps)
