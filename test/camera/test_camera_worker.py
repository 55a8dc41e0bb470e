"""The camera's worker process: same frames as in the node's thread, and a clean way out."""

import os
import signal
import time

import numpy as np
import pytest

from clot_ros.camera.config import (
    default_camera_config,
    default_estimator_config,
)
from clot_ros.camera.worker import InlineFrames, WorkerExited, WorkerProcessFrames
from clot_ros.physics.clot_geometry import ClotShape

ESTIMATOR = default_estimator_config(calibration_frames=3, flat_field_frames=4, rate_min_samples=5,
                            rate_window_s=2.0, rate_period_s=0.5)
INTACT = ClotShape.cylinder(0.002, 0.006, 0.0075, 12, 24)
POSE = (0.0015, 0.3e-3, -0.2e-3, 0.0, 0.0, 0.0, 1.0)
STEP_NS = 100_000_000


def rubbed(depth_m: float) -> ClotShape:
    """Return the intact clot with a crater of ``depth_m`` in its inner rings."""
    front = INTACT.x_front_m.copy()
    front[:4] += depth_m
    return ClotShape(INTACT.ring_edges_m, front, INTACT.x_back_m)


def run(runner, frames: int = 40) -> list:
    """Frames of a rubbed clot, a mid-run reconfiguration and a bad pose; all outputs."""
    outputs = []
    shape = INTACT
    for k in range(frames):
        if k % 5 == 0:
            shape = rubbed(2e-6 * k)  # a new /clot/shape every 5 frames
        if k == 25:
            runner.reconfigure(default_camera_config(noise_scale=0.5), ESTIMATOR)
        pose = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0) if k == 30 else POSE
        outputs += runner.collect(block=True)
        runner.submit(k * STEP_NS, shape, pose)
    outputs += runner.collect(block=True)
    runner.close()
    return outputs


def test_worker_process_gives_the_same_frames_as_the_node_thread():
    worker = WorkerProcessFrames(default_camera_config(), ESTIMATOR)
    worker.wait_ready()
    in_worker = run(worker)
    in_thread = run(InlineFrames(default_camera_config(), ESTIMATOR))
    assert len(in_worker) == len(in_thread) == 40
    for a, b in zip(in_worker, in_thread):
        assert a.stamp_ns == b.stamp_ns
        assert a.images == b.images  # every pixel of every view
        assert (a.volume_mm3, a.rate_mm3_per_min, a.skipped, a.failure, a.warning) == \
            (b.volume_mm3, b.rate_mm3_per_min, b.skipped, b.failure, b.warning)
    volumes = [o.volume_mm3 for o in in_worker if o.volume_mm3 is not None]
    assert volumes and volumes[0] == pytest.approx(INTACT.volume_mm3(), rel=0.02)
    assert any(o.rate_mm3_per_min is not None for o in in_worker)
    assert 'bad robot pose ignored' in in_worker[30].warning
    # The frames after the reconfiguration say which camera settings they were taken with.
    assert in_worker[0].camera is not None and in_worker[0].views is not None
    assert in_worker[25].camera.noise_scale == 0.5
    assert all(o.camera is None for o in in_worker[26:])


def test_worker_that_dies_is_reported_in_one_line():
    worker = WorkerProcessFrames(default_camera_config(), ESTIMATOR)
    worker.wait_ready()
    worker.submit(0, INTACT, POSE)
    assert len(worker.collect(block=True)) == 1
    os.kill(worker.pid, signal.SIGKILL)
    with pytest.raises(WorkerExited, match=r'camera worker process \(pid \d+\) .*exit code -9'):
        worker.submit(STEP_NS, INTACT, POSE)
        worker.collect(block=True)
    worker.close()


def test_worker_ignores_ctrl_c_and_exits_when_its_channel_closes():
    worker = WorkerProcessFrames(default_camera_config(), ESTIMATOR)
    worker.wait_ready()
    os.kill(worker.pid, signal.SIGINT)  # Ctrl-C reaches the whole process group
    time.sleep(0.2)
    worker.submit(0, INTACT, POSE)
    (out,) = worker.collect(block=True)
    assert out.images and out.failure is None
    worker.close()
    assert worker.returncode == 0


def test_frame_outside_the_camera_is_a_failure_not_a_crash():
    worker = WorkerProcessFrames(default_camera_config(), ESTIMATOR)
    worker.wait_ready()
    far = ClotShape(INTACT.ring_edges_m, np.full_like(INTACT.x_front_m, 5.0), 5.0075)
    worker.submit(0, INTACT, POSE)
    worker.collect(block=True)
    worker.submit(STEP_NS, far, POSE)
    (out,) = worker.collect(block=True)
    assert out.volume_mm3 is None and (out.failure or out.skipped)
    worker.submit(2 * STEP_NS, INTACT, POSE)  # and the next frame is fine again
    (out,) = worker.collect(block=True)
    assert out.images and out.failure is None
    worker.close()
