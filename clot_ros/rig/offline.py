"""The rate controller against the model, without ROS: what ``clot-ros control`` runs.

No rclpy: the publication periods come from the rig table (:mod:`clot_ros.ros.topics`).

:func:`run_closed_loop` steps the rig exactly as sim_node does, tick by tick of 20 ms of
simulated time, with the same library objects the nodes wire together:

- magnet_driver: :class:`clot_ros.rig.devices.MagnetDrive` ramps toward the set point at each
  tick, its actual frequency goes to the controller at 10 Hz (``/magnets/frequency_hz``);
- robot_sim: :class:`clot_ros.physics.simulation.RigSimulation` integrates [t_k, t_k+1) from
  the joint state of tick k (φ + ω (t - t_k)), as the lock-step node does; the clot's shape is
  taken at 2 Hz (``/clot/shape``), the pose at every tick, step-out at 1 Hz
  (``/robot/stepped_out``);
- virtual_camera: :class:`clot_ros.camera.pipeline.VirtualCamera` (same config, same seed)
  renders and measures a frame every 0.1 s; each volume goes to the controller;
- rate_controller: :class:`clot_ros.control.RateController`, updated every
  ``update_period_s``; a new set point reaches the driver at the next tick.

The pump delivers a constant flow of saline (the rig's default, 10 ml/h).
"""

from collections.abc import Callable
from dataclasses import dataclass, field

from clot_ros.camera.config import CameraConfig, EstimatorConfig
from clot_ros.camera.pipeline import VirtualCamera
from clot_ros.camera.render import RobotPose
from clot_ros.control.controller import RateController
from clot_ros.physics.config import RigConfig
from clot_ros.physics.simulation import RigInputs, RigSimulation
from clot_ros.rig.devices import MagnetDrive
from clot_ros.rig.lockstep import TICK_HZ, TICK_PERIOD_S
from clot_ros.rig.parameters import RateControllerParameters
from clot_ros.ros import topics

# The nodes' publication periods, in ticks, from the rig table: magnet_driver's frequency,
# robot_sim's shape and its step-out signal.
FREQUENCY_EVERY_TICKS = topics.every_ticks(topics.MAGNETS_FREQUENCY)
SHAPE_EVERY_TICKS = topics.every_ticks(topics.CLOT_SHAPE)
STEP_OUT_EVERY_TICKS = topics.every_ticks(topics.ROBOT_STEPPED_OUT)
PROGRESS_EVERY_TICKS = 10 * TICK_HZ  # progress every 10 simulated seconds
Progress = Callable[[float, float], None]


@dataclass
class ClosedLoopRun:
    """One closed-loop run: the set-point changes and 1-s samples of the rig."""

    seed: int
    duration_s: float
    set_points: list[tuple[float, float]] = field(default_factory=list)  # (time s, Hz)
    times_s: list[float] = field(default_factory=list)  # every second
    frequency_hz: list[float] = field(default_factory=list)  # actual, at each time
    true_volume_mm3: list[float] = field(default_factory=list)
    camera_volume_mm3: list[float] = field(default_factory=list)  # nan before the first
    phases: list[str] = field(default_factory=list)
    converged_at_s: float | None = None  # first time the state said converged
    final_state: dict[str, str] = field(default_factory=dict)
    # The measured points: (time s, Hz, rate mm3/min, its standard error).
    points: list[tuple[float, float, float, float]] = field(default_factory=list)

    @property
    def initial_volume_mm3(self) -> float:
        return self.true_volume_mm3[0]

    @property
    def removed_mm3(self) -> float:
        return self.true_volume_mm3[0] - self.true_volume_mm3[-1]

    def as_json(self) -> dict[str, object]:
        return {'seed': self.seed, 'duration_s': self.duration_s,
                'set_points': [{'time_s': t, 'frequency_hz': f} for t, f in self.set_points],
                'converged_at_s': self.converged_at_s,
                'initial_volume_mm3': self.initial_volume_mm3,
                'final_volume_mm3': self.true_volume_mm3[-1],
                'removed_mm3': self.removed_mm3, 'final_state': self.final_state}


def run_closed_loop(rig: RigConfig, camera: CameraConfig, estimator: EstimatorConfig,
                    controller: RateControllerParameters, seed: int, duration_s: float,
                    start_frequency_hz: float, ramp_hz_per_s: float = 20.0,
                    flow_rate_ml_per_h: float = 10.0,
                    progress: Progress | None = None) -> ClosedLoopRun:
    """Run the controller on the model for ``duration_s``; see the module docstring."""
    sim = RigSimulation(rig, seed=seed)
    cam = VirtualCamera(camera, estimator)
    control = RateController(controller)
    drive = MagnetDrive()
    frame_every = max(1, round(TICK_HZ / camera.frame_rate_hz))
    update_every = max(1, round(controller.update_period_s / TICK_PERIOD_S))
    run = ClosedLoopRun(seed, duration_s)
    set_point = start_frequency_hz
    shape = sim.clot_shape()
    camera_volume = float('nan')
    ticks = round(duration_s / TICK_PERIOD_S)
    for k in range(ticks + 1):
        t = k * TICK_PERIOD_S
        if k > 0:
            drive.advance(TICK_PERIOD_S, set_point, ramp_hz_per_s)
        state = sim.state
        if k % FREQUENCY_EVERY_TICKS == 0:
            control.add_frequency(drive.frequency_hz)
        if k % SHAPE_EVERY_TICKS == 0:
            shape = sim.clot_shape()
        if k > 0 and k % frame_every == 0:
            pose = RobotPose.from_quaternion(state.position_m, state.orientation_xyzw)
            result = cam.frame(t, shape, pose)
            if result.volume_mm3 is not None:
                camera_volume = result.volume_mm3
                control.add_volume(t, result.volume_mm3)
        if k % STEP_OUT_EVERY_TICKS == 0:
            control.add_step_out(t, state.stepped_out)
            run.times_s.append(t)
            run.frequency_hz.append(drive.frequency_hz)
            run.true_volume_mm3.append(state.clot_volume_mm3)
            run.camera_volume_mm3.append(camera_volume)
            run.phases.append(control.phase)
            if progress is not None and k % PROGRESS_EVERY_TICKS == 0:
                progress(t, duration_s)
        if k > 0 and k % update_every == 0:
            command = control.update(t)
            if command is not None:
                set_point = command
                run.set_points.append((t, command))
            if run.converged_at_s is None and control.state().converged:
                run.converged_at_s = t
        if k == ticks:
            break
        sim.advance(TICK_PERIOD_S, RigInputs(drive.angle_rad, drive.angular_velocity_rad_per_s,
                                             t, flow_rate_ml_per_h, 0.0))
    run.final_state = control.state().key_values()
    run.points = [(p.time_s, p.frequency_hz, -p.speed_mm3_per_min, p.standard_error_mm3_per_min)
                  for p in control.points]
    return run
