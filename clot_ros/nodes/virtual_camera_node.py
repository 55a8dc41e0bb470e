"""``virtual_camera``: render the catheter segment, measure the clot, estimate the removal rate.

Subscribes
    ``/clot/shape`` (sensor_msgs/PointCloud2, latched; :mod:`clot_ros.ros.messages`),
    ``/robot/pose`` (geometry_msgs/PoseStamped, frame ``catheter``).
Publishes, once per frame of simulated time (timer on the node's clock, ``use_sim_time``
defaults to true)
    ``/camera/image_raw`` + ``/camera/camera_info``: the side view (xz-plane),
    ``/camera/top/image_raw`` + ``/camera/top/camera_info``: the top view (xy-plane),
    ``/camera/volume_mm3`` (std_msgs/Float64), once calibrated,
    ``/camera/removal_rate_mm3_per_min`` (std_msgs/Float64), every ``rate_period_s``,
    ``/diagnostics``: one status per second of simulated time, and at once for bad input
    (empty or malformed shape, unusable image settings, no clot in view), which skips
    the frame.
    ``/tf_static`` (tf2_msgs/TFMessage, latched): catheter → ``camera_side_optical`` and
    ``camera_top_optical`` (:func:`clot_ros.rig.frames.camera_optical_transform`), sent with
    the first frame and again whenever the ROI or the settings change the CameraInfo.
Parameters: the fields of :class:`~clot_ros.camera.config.CameraConfig` and
:class:`~clot_ros.camera.config.EstimatorConfig` (same names, units and ranges; defaults from
``config/camera.yaml``; the robot's dimensions from the rig file, ``rig_config``), all can be
changed at run time; ``frame_processing`` (read-only,
:class:`clot_ros.camera.config.VirtualCameraParameters`):
``worker_process`` (default) renders and measures the frames in a child process, so the
executor thread, which sim_node's other nodes share, only hands each frame over and publishes
what comes back (:mod:`clot_ros.camera.worker`); ``node_thread`` does it in the callback.
A frame is published as soon as it is done (seen at the next input message), and always
before the next frame is taken; nothing is dropped: if the worker is still busy when the next
frame is due, the executor waits for it.
"""

from collections.abc import Sequence
from dataclasses import replace
import math
import sys
import time
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import CameraInfo, Image, PointCloud2
from std_msgs.msg import Float64, Header

from clot_ros.camera import raster
from clot_ros.camera.config import (
    CameraConfig,
    EstimatorConfig,
    VirtualCameraParameters,
    load_camera_config,
)
from clot_ros.camera.estimate import Calibration
from clot_ros.camera.frame_costs import FrameCosts
from clot_ros.camera.image_encoding import EncodedImage
from clot_ros.camera.render import ViewGeometry
from clot_ros.camera.worker import (
    WORKER_PROCESS,
    FrameOutput,
    InlineFrames,
    PoseValues,
    WorkerExited,
    WorkerProcessFrames,
)
from clot_ros.physics.clot_geometry import ClotShape
from clot_ros.rig.frames import camera_optical_transform
from clot_ros.ros import qos, stop_signals, topics
from clot_ros.ros.cdr import StampedCdr, pose_from_cdr
from clot_ros.ros.messages import (
    camera_info,
    diagnostic_array,
    diagnostic_status,
    encoded_image_message,
    from_point_cloud,
)
from clot_ros.ros.parameters import NodeParameters, param_specs, use_sim_time_by_default
from clot_ros.ros.rig_file import RunRig, run_rig
from clot_ros.ros.runner import run_single
from clot_ros.ros.tf import StaticFrames
from clot_ros.ros.topics import relative
from clot_ros.schema import as_mapping, from_values, settings_of

NODE_NAME = 'virtual_camera'
VIEW_TOPICS = {'side': (topics.CAMERA_IMAGE, topics.CAMERA_INFO),
               'top': (topics.CAMERA_TOP_IMAGE, topics.CAMERA_TOP_INFO)}
OPTICAL_FRAMES = {'side': topics.CAMERA_SIDE_OPTICAL_FRAME,
                  'top': topics.CAMERA_TOP_OPTICAL_FRAME}
STATUS_PERIOD_S = 1.0  # simulated seconds between routine diagnostics


class VirtualCameraNode(Node):
    """The virtual camera volume estimator (module docstring: topics, parameters, QoS)."""

    @staticmethod
    def parameter_names() -> frozenset[str]:
        """Its parameters besides the rig file's: known to sim_node with the camera left out."""
        return frozenset(name for schema in (CameraConfig, EstimatorConfig,
                                             VirtualCameraParameters)
                         for name in settings_of(schema) if name != 'robot')

    def __init__(self, rig: RunRig | None = None, **kwargs: Any) -> None:
        super().__init__(NODE_NAME, **kwargs)
        use_sim_time_by_default(self)  # frames are triggered on simulated time
        # Set when the worker process died mid-run: frames went on in the node thread, one
        # skipped, so the run is incomplete (sim_node's summary and exit status say so).
        self.worker_failure: str | None = None
        # The robot's silhouette comes from the run's rig file (a ConfigError: one line, exit 2).
        self.rig = run_rig(self, rig)
        camera, estimator = load_camera_config(rig=self.rig.config)
        self._robot = camera.robot
        camera_defaults = as_mapping(camera)
        specs = (param_specs(CameraConfig, camera_defaults, exclude=('robot',))
                 + param_specs(EstimatorConfig, as_mapping(estimator))
                 + param_specs(VirtualCameraParameters) + self.rig.specs())
        self.params = NodeParameters(self, specs, on_change=self._on_params_changed,
                                     check=self._check_settings)
        processing = str(self.params['frame_processing'])
        self._config_error: str | None = None
        configs = self._configs()
        self._camera_cfg, self._estimator_cfg = configs or (camera, estimator)
        self._frames_runner: InlineFrames | WorkerProcessFrames = self._start_runner(processing)
        self._shape_msg: bytes | None = None  # latest /clot/shape, serialised, not decoded
        self._shape_bytes: bytes | None = None  # the one self._shape was decoded from
        self._shape: ClotShape | None = None
        self._shape_error: str | None = 'no clot shape received yet'
        self._pose_msg: bytes | None = None  # latest /robot/pose, serialised, not decoded
        self._pose: PoseValues | None = None
        self._last_volume: float | None = None
        # Of the frames published so far: the camera settings and ROI they were taken with.
        self._frame_cfg: CameraConfig = self._camera_cfg
        self._frame_views: dict[str, ViewGeometry] = {}
        self.calibration: Calibration | None = None
        self.costs = FrameCosts()
        self._infos: dict[str, tuple[tuple[ViewGeometry, CameraConfig], StampedCdr]] = {}
        # Per view: the serialised Image and CameraInfo, restamped every frame.
        self._images: dict[str, tuple[tuple, StampedCdr]] = {}
        self._last_status: float | None = None
        self._last_problem: tuple[str, float] | None = None
        self._pub_images = {n: self.create_publisher(Image, relative(t[0]), qos.of(t[0]))
                            for n, t in VIEW_TOPICS.items()}
        self._pub_infos = {n: self.create_publisher(CameraInfo, relative(t[1]), qos.of(t[1]))
                           for n, t in VIEW_TOPICS.items()}
        self._pub_volume = self.create_publisher(Float64, relative(topics.CAMERA_VOLUME),
                                                 qos.of(topics.CAMERA_VOLUME))
        self._pub_rate = self.create_publisher(Float64, relative(topics.CAMERA_REMOVAL_RATE),
                                               qos.of(topics.CAMERA_REMOVAL_RATE))
        self._pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS,
                                               qos.of(topics.DIAGNOSTICS))
        # catheter -> camera_<view>_optical on /tf_static, sent again when the ROI or the
        # camera settings (and so the CameraInfo) change.
        self.static_frames = StaticFrames(self)
        # Both inputs arrive serialised and are decoded only when a frame is taken: the pose
        # comes at 50 Hz, the shape at 2 Hz, frames at 10 Hz (raw=True skips rclpy's
        # per-message conversion to Python objects).
        self.create_subscription(PointCloud2, relative(topics.CLOT_SHAPE), self._on_shape,
                                 qos.of(topics.CLOT_SHAPE), raw=True)
        self.create_subscription(PoseStamped, relative(topics.ROBOT_POSE), self._on_pose,
                                 qos.of(topics.ROBOT_POSE), raw=True)
        self._timer = self.create_timer(1.0 / self._frame_rate(), self._on_frame)

    # --- where frames are processed ---------------------------------------------------
    def _start_runner(self, processing: str) -> InlineFrames | WorkerProcessFrames:
        if processing == WORKER_PROCESS:
            try:
                return WorkerProcessFrames(self._camera_cfg, self._estimator_cfg)
            except WorkerExited as exc:
                self.get_logger().error(f'{exc}; frames are processed in the node thread')
        raster.warm_up()  # compile before the clock runs, not in the first frame
        return InlineFrames(self._camera_cfg, self._estimator_cfg)

    @property
    def worker_pid(self) -> int | None:
        """The process id of the camera's worker process (None: frames in the node thread)."""
        runner = self._frames_runner
        return runner.pid if isinstance(runner, WorkerProcessFrames) else None

    @property
    def frame_processing(self) -> str:
        """Where frames are processed now: worker_process or node_thread."""
        return self._frames_runner.processing

    def wait_until_ready(self) -> None:
        """Block until frame processing has started (the worker's imports: ~2 s).

        sim_node calls it before its clock starts, so that the first frames do not wait.
        """
        try:
            self._frames_runner.wait_ready()
        except WorkerExited as exc:
            self._worker_failed(exc)

    def _worker_failed(self, exc: WorkerExited) -> None:
        """Go on in the node's thread, calibrated on the last estimated volume."""
        self._frames_runner.close()
        estimator = self._estimator_cfg
        if self._last_volume is not None:
            estimator = replace(estimator, calibration_volume_mm3=self._last_volume)
        raster.warm_up()
        self._frames_runner = InlineFrames(self._camera_cfg, estimator)
        self.costs.skipped += 1
        if self.worker_failure is None:
            self.worker_failure = (f'the camera worker process died at t = '
                                   f'{self.get_clock().now().nanoseconds / 1e9:.2f} s ({exc})')
        message = f'{exc}; frames go on in the node thread, recalibrating'
        self._report(DiagnosticStatus.ERROR, message)
        self.get_logger().error(message)

    def _collect(self, block: bool) -> None:
        """Publish the frames that have come back (``block``: all in flight)."""
        runner = self._frames_runner
        if not runner.in_flight:
            return
        try:
            outputs = runner.collect(block)
        except WorkerExited as exc:
            return self._worker_failed(exc)
        for out in outputs:
            self._publish_output(out)

    def flush(self) -> None:
        """Publish the frame in flight, if any (sim_node's end: before the log closes)."""
        self._collect_timed(block=True)

    def close(self) -> None:
        """Stop the worker process (publishing what it had finished).

        After Ctrl-C / SIGTERM the frame in flight is dropped instead of waited for: the first
        frames load the worker's kernels (seconds on a busy machine), longer than ``ros2
        launch`` waits before it escalates to SIGTERM.
        """
        if not stop_signals.requested():
            self.flush()
        self._frames_runner.close()

    def destroy_node(self) -> None:
        self._frames_runner.close()
        super().destroy_node()

    # --- parameters ------------------------------------------------------------------
    def _build(self, values: dict[str, Any]) -> tuple[CameraConfig, EstimatorConfig]:
        return (from_values(CameraConfig, values, robot=self._robot),
                from_values(EstimatorConfig, values))

    def _configs(self) -> tuple[CameraConfig, EstimatorConfig] | None:
        """Return the configs of the parameters; None (the reason kept) if unusable."""
        try:
            configs = self._build(self.params.values)
        except ValueError as exc:
            self._config_error = str(exc)
            return None
        self._config_error = None
        return configs

    def _frame_rate(self) -> float:
        return float(self.params['frame_rate_hz'])

    def _check_settings(self, values: dict[str, Any]) -> str | None:
        # Refuse values no config can be built from, except a too-small image, which is
        # accepted and reported frame by frame (see width_px).
        probe = dict(values, width_px=max(int(values['width_px']), 8),
                     height_px=max(int(values['height_px']), 8))
        try:
            self._build(probe)
        except (ValueError, TypeError) as exc:
            return str(exc)
        return None

    def _on_params_changed(self, names: set[str]) -> None:
        configs = self._configs()
        if configs is not None:
            # Frames already handed over keep the settings they were taken with.
            self._camera_cfg, self._estimator_cfg = configs
            try:
                self._frames_runner.reconfigure(*configs)
            except WorkerExited as exc:
                self._worker_failed(exc)
        if 'frame_rate_hz' in names:
            self._timer.cancel()
            self.destroy_timer(self._timer)
            self._timer = self.create_timer(1.0 / self._frame_rate(), self._on_frame)

    # --- inputs ----------------------------------------------------------------------
    def _on_shape(self, data: bytes) -> None:
        self._shape_msg = data  # decoded at the next frame (robot_sim may publish faster)
        if self._frames_runner.in_flight:
            self._collect_timed()

    def _on_pose(self, data: bytes) -> None:
        self._pose_msg = data  # decoded at the next frame: poses come 5 times per frame
        if self._frames_runner.in_flight:
            self._collect_timed()  # publish a frame the worker has finished

    def _collect_timed(self, block: bool = False) -> None:
        started, cpu = time.perf_counter(), time.thread_time()
        self._collect(block)
        self.costs.add_node_thread(time.perf_counter() - started, time.thread_time() - cpu)

    def _current_pose(self) -> PoseValues | None:
        """Return the latest robot pose (position, quaternion); the frame processor checks it."""
        if self._pose_msg is not None:
            data, self._pose_msg = self._pose_msg, None
            values = pose_from_cdr(data)
            if values is None:  # not the plain layout: let rclpy decode it
                try:
                    msg = deserialize_message(data, PoseStamped)
                    p, q = msg.pose.position, msg.pose.orientation
                    values = (p.x, p.y, p.z, q.x, q.y, q.z, q.w)
                except Exception:  # undecodable bytes: keep no pose, the frame says so
                    values = (math.nan,) * 7
            self._pose = values
        return self._pose

    def _current_shape(self) -> ClotShape | None:
        if self._shape_msg is not None:
            data, self._shape_msg = self._shape_msg, None
            if data == self._shape_bytes and self._shape is not None:
                return self._shape  # the clot has not changed: nothing to decode or send
            self._shape_bytes = data
            try:
                self._shape = from_point_cloud(deserialize_message(data, PointCloud2))
                self._shape_error = None
            except Exception as exc:  # malformed input: skip the frame, report
                self._shape = None
                self._shape_error = f'bad /clot/shape: {exc}'
        return self._shape

    # --- frames ----------------------------------------------------------------------
    def _on_frame(self) -> None:
        started, cpu = time.perf_counter(), time.thread_time()
        # The previous frame first: frames are published in order, each before the next.
        self._collect(block=True)
        now_ns = self.get_clock().now().nanoseconds
        time_s = now_ns * 1e-9
        shape = self._current_shape()
        pose = self._current_pose()
        if self._config_error is not None:
            self._skip(time_s, f'unusable camera settings: {self._config_error}')
        elif shape is None:
            self._skip(time_s, self._shape_error or 'no clot shape')
        else:
            try:
                self._frames_runner.submit(now_ns, shape, pose)
            except WorkerExited as exc:
                self._worker_failed(exc)
                self._frames_runner.submit(now_ns, shape, pose)
            self._collect(block=False)  # in the node thread it is done already
        self.costs.add_node_thread(time.perf_counter() - started, time.thread_time() - cpu)

    def _publish_output(self, out: FrameOutput) -> None:
        time_s = out.stamp_ns * 1e-9
        if out.camera is not None:
            self._frame_cfg = out.camera
        if out.views is not None:
            self._frame_views = out.views
        if out.warning is not None:
            self._problem(time_s, DiagnosticStatus.WARN, out.warning)
        if out.failure is not None:
            return self._skip(time_s, out.failure)
        sec, nanosec = divmod(out.stamp_ns, 1_000_000_000)
        for name, image in out.images.items():
            self._publish_view(name, image, sec, nanosec)
        if out.volume_mm3 is not None:
            self._last_volume = out.volume_mm3
            self._pub_volume.publish(Float64(data=out.volume_mm3))
        if out.rate_mm3_per_min is not None:
            self._pub_rate.publish(Float64(data=out.rate_mm3_per_min))
        self.costs.add_frame(out.cost_s, out.cpu_s)
        if out.calibration is not None:
            cal = self.calibration = out.calibration
            self._report(DiagnosticStatus.OK, 'calibrated on the initial clot', {
                'calibration_volume_mm3': f'{cal.volume_mm3:.3f}',
                'pixel_scale_x_um': f'{cal.pixel_scale_x_m * 1e6:.2f}',
                'model_pixel_scale_um': f'{self._frame_cfg.pixel_size_m * 1e6:.2f}'})
        if out.skipped is not None and out.skipped != 'calibrating':
            self.costs.skipped += 1
            self._problem(time_s, DiagnosticStatus.WARN, f'frame skipped: {out.skipped}')
        self._routine_status(time_s)

    def _publish_view(self, name: str, image: EncodedImage, sec: int, nanosec: int) -> None:
        """Publish one view's image and camera info, stamped (sec, nanosec), as bytes."""
        key = (image.height_px, image.width_px, image.encoding)
        cached = self._images.get(name)
        if cached is None or cached[0] != key:
            msg = encoded_image_message(image, Header(frame_id=OPTICAL_FRAMES[name]))
            cached = self._images[name] = (key, StampedCdr(msg, len(image.data)))
        info = self._camera_info(name, sec * 1_000_000_000 + nanosec)
        for publisher, template, data in ((self._pub_images[name], cached[1], image.data),
                                          (self._pub_infos[name], info, b'')):
            if template.ok:
                publisher.publish(template.pack(sec, nanosec, data))
            else:  # not the expected layout: let rclpy serialise the message
                msg = template.message
                msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
                if data:
                    msg.data = data
                publisher.publish(msg)

    def _camera_info(self, name: str, stamp_ns: int) -> StampedCdr:
        """Return the view's CameraInfo, rebuilt only when the camera or its ROI changes.

        Its optical frame is (re)sent on ``/tf_static`` at the same time.
        """
        view, cfg = self._frame_views[name], self._frame_cfg
        cached = self._infos.get(name)
        if cached is None or not (cached[0][0] is view and cached[0][1] is cfg
                                  or cached[0] == (view, cfg)):
            msg = camera_info(view, cfg, Header(frame_id=OPTICAL_FRAMES[name]))
            cached = ((view, cfg), StampedCdr(msg))
            self._infos[name] = cached
            self.static_frames.send([camera_optical_transform(
                name, view.centre_x_m, cfg.working_distance_m)], stamp_ns)
        return cached[1]

    @property
    def worker_wait_ms(self) -> float:
        """Total time the executor waited for the worker to finish a frame, ms."""
        return 1e3 * self._frames_runner.wait_s

    def _skip(self, time_s: float, reason: str) -> None:
        self.costs.skipped += 1
        self._problem(time_s, DiagnosticStatus.WARN if 'no clot shape received' in reason
                      else DiagnosticStatus.ERROR, f'frame skipped: {reason}')
        self._routine_status(time_s)

    def _problem(self, time_s: float, level: bytes, message: str) -> None:
        # At once when the problem is new, then at most once per status period.
        last = self._last_problem
        if last is None or last[0] != message or not 0.0 <= time_s - last[1] < STATUS_PERIOD_S:
            self._last_problem = (message, time_s)
            self._report(level, message)

    def _routine_status(self, time_s: float) -> None:
        if self._last_status is not None and \
                0.0 <= time_s - self._last_status < STATUS_PERIOD_S:
            return
        self._last_status = time_s
        costs = self.costs
        self._report(DiagnosticStatus.OK, 'running', {
            'frames': str(costs.frames), 'skipped_frames': str(costs.skipped),
            'frame_processing': self.frame_processing,
            'mean_frame_cost_ms': f'{costs.mean_frame_cost_ms:.3f}',
            'mean_frame_cpu_ms': f'{costs.mean_frame_cpu_ms:.3f}',
            'mean_node_thread_ms': f'{costs.mean_node_thread_ms:.3f}',
            'mean_node_thread_cpu_ms': f'{costs.mean_node_thread_cpu_ms:.3f}',
            'worker_wait_ms': f'{self.worker_wait_ms:.1f}',
            'first_frame_cost_ms': f'{1e3 * costs.first_frame_s:.1f}',
            'calibrated': self.calibration is not None})

    def _report(self, level: bytes, message: str,
                values: dict[str, object] | None = None) -> None:
        status = diagnostic_status(f'{NODE_NAME}: camera', NODE_NAME, level, message, values)
        self._pub_diag.publish(diagnostic_array(self.get_clock().now().nanoseconds, [status]))
        if level != DiagnosticStatus.OK:
            self.get_logger().warning(message, throttle_duration_sec=5.0)


def main(args: list[str] | None = None) -> int:
    """Run the camera alone (clean Ctrl-C/SIGTERM, one-line bad input, exit 2)."""
    return run_single(NODE_NAME, VirtualCameraNode, args, exit_code=_exit_code)


def _exit_code(nodes: Sequence[Node]) -> int:
    """1 where the worker process died during the run (frames went on, one was skipped)."""
    return 1 if any(isinstance(node, VirtualCameraNode) and node.worker_failure
                    for node in nodes) else 0


if __name__ == '__main__':
    sys.exit(main())
