"""Compile the numba kernels ahead of the first run, and say so when a run has to.

The physics (:mod:`clot_ros.physics.kernels`, ``magnets``, ``reaction``) and the camera's
raster (:mod:`clot_ros.camera.raster`) are numba ``@njit(cache=True)`` functions: compiled on
their first call (about 80 s on the 2-core development machine), then loaded from numba's cache
next to their modules (``__pycache__/*.nbi``, ``*.nbc``; or numba's user-wide cache where that
directory is not writable) in well under a second. ``make build`` runs this module
(``python -m clot_ros.compile_kernels``), so the first ``ros2 run`` starts in seconds. Where a
compile still happens at start-up (a full ROS install built with plain ``colcon build``, or
changed kernels), :func:`compile_notice` has the node say once, at INFO,
``compiling the physics kernels (first run only)``.
"""

from collections.abc import Callable, Iterator
from contextlib import contextmanager
import sys
import threading
import time

COMPILE_NOTICE = 'compiling the physics kernels (first run only)'
# Loading the cached kernels takes 0.4-0.6 s here (a compile ~80 s): longer than this compiles.
COMPILE_SUSPECTED_AFTER_S = 3.0


@contextmanager
def compile_notice(say: Callable[[str], None],
                   after_s: float = COMPILE_SUSPECTED_AFTER_S) -> Iterator[None]:
    """Call ``say(COMPILE_NOTICE)`` once if the block is still running after ``after_s``."""
    timer = threading.Timer(after_s, say, args=(COMPILE_NOTICE,))
    timer.daemon = True
    timer.start()
    try:
        yield
    finally:
        timer.cancel()


def compile_physics() -> None:
    """Run every physics kernel once: one tick of the rig, the motors' load torque."""
    import numpy as np

    from clot_ros.physics.config import load_rig_config
    from clot_ros.physics.model import magnet_pair, robot_properties
    from clot_ros.physics.reaction import (
        motor_load_torques_from_pose_nm,
        motor_load_torques_nm,
        robot_moment_a_m2,
    )
    from clot_ros.physics.simulation import RigInputs, RigSimulation

    rig = load_rig_config()
    RigSimulation(rig, seed=0).advance(0.02, RigInputs(0.0, 2.0 * np.pi * 35.0, 0.0, 10.0, 1.0))
    moment = robot_moment_a_m2(np.array([0.0, 0.0, 0.0, 1.0]),
                               robot_properties(rig).moment_a_m2)
    motor_load_torques_nm(0.0, magnet_pair(rig), np.zeros(3), moment)
    motor_load_torques_from_pose_nm(0.0, magnet_pair(rig), (0.0,) * 6 + (1.0,), 1.0)


def compile_camera() -> None:
    """Render and measure one frame of a static clot (the camera's raster kernels)."""
    import numpy as np

    from clot_ros.camera.config import default_camera_config, default_estimator_config
    from clot_ros.camera.pipeline import VirtualCamera
    from clot_ros.camera.render import RobotPose
    from clot_ros.physics.clot_geometry import ClotShape

    shape = ClotShape.cylinder(0.002, 0.006, 0.0075, 12, 24)
    pose = RobotPose(np.array([0.0015, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]))
    VirtualCamera(default_camera_config(), default_estimator_config()).frame(0.0, shape, pose)


def main() -> int:
    for name, step in (('physics', compile_physics), ('camera', compile_camera)):
        start = time.monotonic()
        print(f'clot_ros: numba kernels: {name} ...', file=sys.stderr, flush=True)
        step()
        print(f'clot_ros: numba kernels: {name} ready in {time.monotonic() - start:.1f} s '
              f'(cached)', file=sys.stderr, flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
