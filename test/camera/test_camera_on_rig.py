"""The camera on the rig physics: a 10-minute rubbing run at 35 Hz against 10 ml/h.

The camera sees what robot_sim publishes (the clot's shape and the robot's pose from
:class:`clot_ros.physics.simulation.RigSimulation`); its removal rate must be within 10 % of
the true one. 2 frames/s keep it short (the benchmark runs the default 10 frames/s).
"""

import numpy as np
import pytest

from clot_ros.camera import synthetic
from clot_ros.camera.config import (
    default_camera_config,
    default_estimator_config,
)
from clot_ros.camera.pipeline import VirtualCamera

DURATION_S = 600.0
FRAME_DT_S = 0.5


@pytest.mark.slow
def test_rubbing_run_on_rig_physics_rate_within_ten_percent():
    camera = VirtualCamera(default_camera_config(frame_rate_hz=1.0 / FRAME_DT_S),
                           default_estimator_config(rate_window_s=DURATION_S,
                                                    rate_min_samples=100))
    times, truth, rates = [], [], []
    for t, shape, pose in synthetic.rig_simulation_frames(35.0, DURATION_S, FRAME_DT_S):
        result = camera.frame(t, shape, pose)
        assert result.skipped in (None, 'calibrating'), result.skipped
        times.append(t)
        truth.append(shape.volume_mm3())
        if result.rate_mm3_per_min is not None:
            rates.append(result.rate_mm3_per_min)
    true_rate = np.polyfit(times, truth, 1)[0] * 60.0
    assert true_rate < 0.0  # the robot does remove clot
    assert rates[-1] == pytest.approx(true_rate, rel=0.10)
