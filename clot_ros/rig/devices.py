"""Pure models of the rig's two actuators: the magnet motor controller and the syringe pump.

No rclpy here: the nodes call these on each tick of simulated time, and the tests check them
directly. Both advance exactly over any interval (no integration error), so their output does
not depend on how often they are ticked.
"""

from dataclasses import dataclass
import math

from clot_ros.units import SECONDS_PER_HOUR, TWO_PI

AGENT_SALINE = 'saline'
AGENT_STREPTOKINASE = 'streptokinase'
AGENTS = (AGENT_SALINE, AGENT_STREPTOKINASE)
# The paper's full dose: 1,500,000 IU of streptokinase in 10 ml (Section III).
FULL_DOSE_IU = 1.5e6
SYRINGE_VOLUME_ML = 10.0


class MagnetDrive:
    """Motor controller of the two synchronised magnets: frequency ramp and joint angle.

    The actual frequency moves toward the target at ``ramp_hz_per_s`` (0 = step change);
    disabled, the target is 0 Hz (the motors decelerate at the same ramp). The angle is the
    exact integral of the piecewise-linear frequency, kept as a fraction of a turn so that it
    does not lose precision over long runs.
    """

    def __init__(self) -> None:
        self.frequency_hz = 0.0
        self._turns = 0.0  # in [0, 1)

    @property
    def angle_rad(self) -> float:
        """Joint angle φ in [0, 2π)."""
        return TWO_PI * self._turns

    @property
    def angular_velocity_rad_per_s(self) -> float:
        return TWO_PI * self.frequency_hz

    def advance(self, dt_s: float, target_hz: float, ramp_hz_per_s: float,
                enabled: bool = True) -> None:
        """Advance by ``dt_s`` seconds toward ``target_hz`` (0 when not ``enabled``)."""
        if dt_s <= 0.0:
            return
        target = target_hz if enabled else 0.0
        start = self.frequency_hz
        gap = target - start
        if ramp_hz_per_s <= 0.0 or gap == 0.0:
            turns = target * dt_s  # a step change takes effect at once
            self.frequency_hz = target
        else:
            ramp_time = abs(gap) / ramp_hz_per_s
            if ramp_time >= dt_s:
                end = start + math.copysign(ramp_hz_per_s * dt_s, gap)
                turns = 0.5 * (start + end) * dt_s
                self.frequency_hz = end
            else:
                turns = 0.5 * (start + target) * ramp_time + target * (dt_s - ramp_time)
                self.frequency_hz = target
        self._turns = math.fmod(self._turns + turns, 1.0)
        if self._turns < 0.0:
            self._turns += 1.0


@dataclass
class PumpOutput:
    """What the pump delivers after a tick."""

    flow_rate_ml_per_h: float
    lytic_concentration_iu_per_ml: float
    remaining_ml: float
    empty: bool


class SyringePump:
    """The dual syringe pump (Genie Plus): one syringe, a set flow rate, an agent.

    The syringe holds ``volume_ml`` of ``agent``; streptokinase carries ``dose_iu`` in that
    volume (the paper: 1,500,000 IU in 10 ml). While running and not empty, it delivers the set
    flow; when the syringe runs empty the delivered flow drops to 0 and the concentration of the
    delivered fluid to 0. :meth:`refill` puts a full syringe in.
    """

    def __init__(self, volume_ml: float = SYRINGE_VOLUME_ML,
                 dose_iu: float = FULL_DOSE_IU) -> None:
        self.volume_ml = volume_ml
        self.dose_iu = dose_iu
        self.remaining_ml = volume_ml

    def refill(self, volume_ml: float | None = None) -> None:
        if volume_ml is not None:
            self.volume_ml = volume_ml
        self.remaining_ml = self.volume_ml

    @property
    def empty(self) -> bool:
        return self.remaining_ml <= 0.0

    def concentration_iu_per_ml(self, agent: str) -> float:
        if agent != AGENT_STREPTOKINASE or self.empty or self.volume_ml <= 0.0:
            return 0.0
        return self.dose_iu / self.volume_ml

    def advance(self, dt_s: float, flow_rate_ml_per_h: float, running: bool,
                agent: str) -> PumpOutput:
        """Deliver for ``dt_s`` seconds; return the flow and concentration now delivered."""
        if running and not self.empty and dt_s > 0.0:
            self.remaining_ml = max(
                0.0, self.remaining_ml - flow_rate_ml_per_h * dt_s / SECONDS_PER_HOUR)
        delivering = running and not self.empty
        return PumpOutput(
            flow_rate_ml_per_h=flow_rate_ml_per_h if delivering else 0.0,
            lytic_concentration_iu_per_ml=self.concentration_iu_per_ml(agent),
            remaining_ml=self.remaining_ml, empty=self.empty)
