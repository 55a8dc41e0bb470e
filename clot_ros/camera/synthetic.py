"""A clot eroded at a known rate with a non-axisymmetric front, and a robot rubbing it.

Ground truth for the camera's tests and benchmark that does not need the rig physics: the
front advances under a Gaussian footprint (σ ``footprint_m``) centred on a point that circles
the axis at ``orbit_radius_m`` (the robot drifts toward the wall and around, the paper's
Fig. 4), scaled each step so that exactly ``rate_mm3_per_min`` of clot is removed.
"""

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np
from scipy import optimize

from clot_ros.camera.config import RobotGeometry, default_camera_config
from clot_ros.camera.render import RobotPose
from clot_ros.physics.clot_geometry import ClotShape
from clot_ros.units import MM3_PER_M3


@dataclass(frozen=True)
class ErosionScenario:
    rate_mm3_per_min: float = -0.885  # the paper's 35 Hz trial (Fig. 7)
    footprint_m: float = 0.7e-3
    orbit_radius_m: float = 0.6e-3
    orbit_period_s: float = 90.0
    radius_m: float = 0.002
    front_x_m: float = 0.006
    length_m: float = 0.0075
    n_rings: int = 12
    n_sectors: int = 24
    robot: RobotGeometry | None = None  # None: the robot of config/rig.yaml


def _erode(shape: ClotShape, centre_yz: tuple[float, float], footprint_m: float,
           volume_mm3: float) -> ClotShape:
    """Remove ``volume_mm3`` under a Gaussian footprint at ``centre_yz``."""
    y, z = shape.cell_centres_yz_m()
    psi = np.exp(-((y - centre_yz[0]) ** 2 + (z - centre_yz[1]) ** 2) / (2 * footprint_m ** 2))
    room = shape.thickness_m()
    area = shape.cell_areas_m2()
    capacity = float(np.sum(room * area) * MM3_PER_M3)
    if volume_mm3 <= 0.0:
        return shape
    if volume_mm3 >= capacity:
        return ClotShape(shape.ring_edges_m, np.full_like(room, shape.x_back_m), shape.x_back_m)

    def removed(scale: float) -> float:
        return float(np.sum(np.minimum(scale * psi, room) * area) * MM3_PER_M3) - volume_mm3

    high = 1e-6
    while removed(high) < 0.0:
        high *= 4.0
    scale = optimize.brentq(removed, 0.0, high, xtol=1e-15, rtol=1e-12)
    front = np.minimum(shape.x_front_m + np.minimum(scale * psi, room), shape.x_back_m)
    return ClotShape(shape.ring_edges_m, front, shape.x_back_m)


def eroding_clot(scenario: ErosionScenario, dt_s: float,
                 duration_s: float) -> Iterator[tuple[float, ClotShape, RobotPose]]:
    """Yield (time, shape, robot pose) every ``dt_s`` of simulated time, t = 0 first."""
    sc = scenario
    robot = sc.robot if sc.robot is not None else default_camera_config().robot
    shape = ClotShape.cylinder(sc.radius_m, sc.front_x_m, sc.length_m, sc.n_rings,
                               sc.n_sectors)
    steps = int(round(duration_s / dt_s))
    for k in range(steps + 1):
        t = k * dt_s
        phase = 2.0 * np.pi * t / sc.orbit_period_s
        centre = (sc.orbit_radius_m * np.cos(phase), sc.orbit_radius_m * np.sin(phase))
        if k > 0:
            shape = _erode(shape, centre, sc.footprint_m, -sc.rate_mm3_per_min * dt_s / 60.0)
        # The tail tip rests on the front where it rubs; the robot wobbles around that point.
        y, z = shape.cell_centres_yz_m()
        nearest = np.argmin((y - centre[0]) ** 2 + (z - centre[1]) ** 2)
        tip_x = float(shape.x_front_m.ravel()[nearest])
        wobble = 0.1e-3 * np.sin(2.0 * np.pi * 0.7 * t)
        pose = RobotPose(np.array([tip_x - robot.tip_offset_m, centre[0] + wobble,
                                   centre[1] - wobble]),
                         np.array([1.0, 0.0, 0.0]))
        yield t, shape, pose


def rig_simulation_frames(frequency_hz: float, duration_s: float, frame_dt_s: float,
                          flow_rate_ml_per_h: float = 10.0,
                          seed: int = 0) -> Iterator[tuple[float, ClotShape, RobotPose]]:
    """Yield (time, shape, robot pose) every ``frame_dt_s`` from the rig physics.

    The physics (:class:`clot_ros.physics.simulation.RigSimulation`, default config) runs the
    magnets at ``frequency_hz`` against the pump's flow; the camera sees only its outputs,
    exactly what ``robot_sim`` publishes on ``/clot/shape`` and ``/robot/pose``.
    """
    from clot_ros.physics.config import load_rig_config
    from clot_ros.physics.simulation import RigInputs, RigSimulation

    sim = RigSimulation(load_rig_config(), seed=seed)
    inputs = RigInputs.constant(frequency_hz, flow_rate_ml_per_h)
    steps = int(round(duration_s / frame_dt_s))
    for k in range(steps + 1):
        if k > 0:
            sim.advance(frame_dt_s, inputs)
        state = sim.state
        yield (k * frame_dt_s, sim.clot_shape(),
               RobotPose.from_quaternion(state.position_m, state.orientation_xyzw))
