"""The virtual camera without ROS: render a frame, estimate the volume, update the rate.

:class:`VirtualCamera` is what ``virtual_camera`` runs on every frame of simulated time:

1. On the first clot it sees, it places the ROI on the clot, images the empty catheter into
   a flat field (the lab's background frames, taken before the clot goes in) and starts
   calibrating.
2. Each frame renders both views from the latest clot shape and robot pose, segments them and,
   once calibrated (the first ``calibration_frames`` frames, against the clot's known initial
   volume), returns a volume; every ``rate_period_s`` it refits the removal rate.

A camera reconfigured mid-run (new resolution, optics, noise) takes a new flat field and
recalibrates against its last volume estimate, so the estimate stays continuous.
"""

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from clot_ros.camera.config import CameraConfig, EstimatorConfig
from clot_ros.camera.estimate import Calibration, NoClotInView, VolumeEstimator
from clot_ros.camera.rate import RemovalRateEstimator
from clot_ros.camera.render import VIEWS, Renderer, RobotPose, ViewGeometry, roi_left_for_clot
from clot_ros.physics.clot_geometry import ClotShape


@dataclass(frozen=True)
class FrameResult:
    """One frame: the images, and what was estimated from them (None when nothing)."""

    time_s: float
    images: dict[str, npt.NDArray[np.uint16]]
    volume_mm3: float | None
    rate_mm3_per_min: float | None  # set on frames where the rate was refitted
    skipped: str | None  # why no volume came out of this frame (None when one did)
    calibrated: bool  # this frame completed the calibration


class VirtualCamera:
    """Renderer + volume estimator + removal-rate estimator for one clot."""

    def __init__(self, camera: CameraConfig, estimator: EstimatorConfig) -> None:
        self.camera = camera
        self.estimator_cfg = estimator
        self.renderer: Renderer | None = None
        self.estimator: VolumeEstimator | None = None
        self.rate = self._new_rate(estimator)
        self._calibration_volume: float | None = None
        self._last_volume: float | None = None
        self._last_rate_time: float | None = None
        self._x_left: float | None = None
        self._frame_index = 0

    @staticmethod
    def _new_rate(cfg: EstimatorConfig) -> RemovalRateEstimator:
        return RemovalRateEstimator(window_s=cfg.rate_window_s, min_samples=cfg.rate_min_samples,
                                    min_span_s=cfg.rate_min_span_s,
                                    bins=cfg.rate_bins)

    @property
    def calibration(self) -> Calibration | None:
        return None if self.estimator is None else self.estimator.calibration

    @property
    def views(self) -> dict[str, ViewGeometry]:
        return {} if self.renderer is None else self.renderer.views

    def reconfigure(self, camera: CameraConfig, estimator: EstimatorConfig) -> None:
        """Apply new settings; imaging changes re-take the flat field and recalibrate."""
        imaging_changed = camera != self.camera
        calibration_changed = (
            (estimator.robot_optical_depth, estimator.robot_optical_depth_low,
             estimator.clot_optical_depth, estimator.opening_px,
             estimator.closing_px, estimator.robot_margin_px, estimator.rim_px)
            != (self.estimator_cfg.robot_optical_depth,
                self.estimator_cfg.robot_optical_depth_low, self.estimator_cfg.clot_optical_depth,
                self.estimator_cfg.opening_px, self.estimator_cfg.closing_px,
                self.estimator_cfg.robot_margin_px, self.estimator_cfg.rim_px))
        rate_changed = ((estimator.rate_window_s, estimator.rate_min_samples,
                         estimator.rate_min_span_s, estimator.rate_bins)
                        != (self.estimator_cfg.rate_window_s, self.estimator_cfg.rate_min_samples,
                            self.estimator_cfg.rate_min_span_s,
                            self.estimator_cfg.rate_bins))
        self.camera, self.estimator_cfg = camera, estimator
        if rate_changed:
            old = self.rate
            self.rate = self._new_rate(estimator)
            for t, v in zip(old._times, old._volumes):
                self.rate.add(t, v)
        if self.renderer is None:
            return
        if imaging_changed or calibration_changed:
            if self._last_volume is not None:
                self._calibration_volume = self._last_volume
            self._start(self._x_left if self._x_left is not None else 0.0)
        elif self.estimator is not None:
            self.estimator.cfg = estimator

    def _start(self, x_left_m: float) -> None:
        self._x_left = x_left_m
        self.renderer = Renderer(self.camera, x_left_m)
        self._frame_index = 0
        blanks = [self.renderer.render(None, None)
                  for _ in range(self.estimator_cfg.flat_field_frames)]
        flat = VolumeEstimator.flat_field(blanks)
        self.estimator = VolumeEstimator(self.estimator_cfg, flat)

    def frame(self, time_s: float, shape: ClotShape, pose: RobotPose | None) -> FrameResult:
        """Render and measure one frame at simulated time ``time_s``."""
        if self.renderer is None:
            self._start(roi_left_for_clot(self.camera, shape.x_back_m))
            self._calibration_volume = (self.estimator_cfg.calibration_volume_mm3
                                        or shape.volume_mm3())
        assert self.renderer is not None and self.estimator is not None
        every = self.camera.top_view_every
        names = VIEWS if self._frame_index % every == 0 else VIEWS[:1]
        self._frame_index += 1
        images = self.renderer.render(shape, pose, names)
        was_calibrated = self.estimator.calibration is not None
        try:
            volume = self.estimator.update(images, float(self._calibration_volume or 0.0))
        except NoClotInView as exc:
            return FrameResult(time_s, images, None, None, f'no clot in view: {exc}', False)
        if volume is None:
            return FrameResult(time_s, images, None, None, 'calibrating', False)
        self._last_volume = volume
        self.rate.add(time_s, volume)
        rate = None
        period = self.estimator_cfg.rate_period_s
        if self._last_rate_time is None or time_s - self._last_rate_time >= period \
                or time_s < self._last_rate_time:
            self._last_rate_time = time_s
            rate = self.rate.rate_mm3_per_min()
        return FrameResult(time_s, images, volume, rate, None, not was_calibrated)
