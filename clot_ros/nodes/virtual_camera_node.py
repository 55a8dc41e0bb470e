"""``virtual_camera``: render the catheter segment, measure the clot, estimate the removal rate.

Subscribes
    ``/clot/shape`` (sensor_msgs/PointCloud2, latched; :mod:`clot_ros.clot_shape_msg`),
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
Parameters: the fields of :class:`~clot_ros.camera.config.CameraConfig` and
:class:`~clot_ros.camera.config.EstimatorConfig` (same names and units), each with a
descriptor and range; all can be changed at run time. ``frame_processing`` (read-only):
``worker_process`` (default) renders and measures the frames in a child process, so the
executor thread, which sim_node's other nodes share, only hands each frame over and publishes
what comes back (:mod:`clot_ros.camera.worker`); ``node_thread`` does it in the callback.
A frame is published as soon as it is done (seen at the next input message), and always
before the next frame is taken; nothing is dropped: if the worker is still busy when the next
frame is due, the executor waits for it.
"""

from dataclasses import fields, replace
import math
import struct
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import PoseStamped
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import CameraInfo, Image, PointCloud2
from std_msgs.msg import Float64, Header

from clot_ros import qos, topics
from clot_ros.camera import raster
from clot_ros.camera.config import (
    CAMERA_RANGES,
    ESTIMATOR_METHODS,
    ESTIMATOR_RANGES,
    CameraConfig,
    EstimatorConfig,
    robot_geometry_from_rig,
)
from clot_ros.camera.estimate import Calibration
from clot_ros.camera.image_encoding import EncodedImage
from clot_ros.camera.render import ViewGeometry
from clot_ros.camera.worker import (
    FRAME_PROCESSING,
    WORKER_PROCESS,
    FrameOutput,
    InlineFrames,
    PoseValues,
    WorkerExited,
    WorkerProcessFrames,
)
from clot_ros.clot_shape_msg import from_point_cloud
from clot_ros.nodes.parameters import ParameterError
from clot_ros.physics.clot_geometry import ClotShape

NODE_NAME = 'virtual_camera'
TOP_IMAGE = '/camera/top/image_raw'
TOP_INFO = '/camera/top/camera_info'
VIEW_TOPICS = {'side': (topics.CAMERA_IMAGE, topics.CAMERA_INFO), 'top': (TOP_IMAGE, TOP_INFO)}
OPTICAL_FRAMES = {'side': 'camera_side_optical', 'top': 'camera_top_optical'}
STATUS_PERIOD_S = 1.0  # simulated seconds between routine diagnostics

_DESCRIPTIONS = {
    'frame_rate_hz': 'Frames per second of simulated time (side camera).',
    'top_view_every': 'The top camera takes one frame every this many side frames.',
    'pixel_pitch_m': 'Sensor pixel pitch (m).',
    'focal_length_m': 'Lens focal length (m); object pixel = pitch * distance / focal length.',
    'working_distance_m': 'Distance from the lens to the catheter axis (m).',
    'width_px': 'ROI width (pixels, along x). Below 8 the camera skips frames with a '
                'diagnostic.',
    'height_px': 'ROI height (pixels, across the catheter). Below 8 the camera skips frames.',
    'rear_margin_m': 'Distance from the clot rear face to the ROI right edge (m).',
    'blur_sigma_px': 'Optical blur, Gaussian sigma (pixels).',
    'illumination_gradient_x': 'Relative back-light change across the ROI width.',
    'illumination_gradient_v': 'Relative back-light change across the ROI height.',
    'exposure_fill': 'Back light in clear fluid as a fraction of the full well.',
    'full_well_e': 'Full-well capacity (electrons).',
    'read_noise_e': 'Read noise (electrons rms).',
    'noise_scale': 'Scale of all noise (1 = sensor model, 0 = noise-free).',
    'bit_depth': 'ADC bits; above 8 the image is mono16 (MSB-aligned).',
    'catheter_inner_radius_m': 'Catheter inner radius (m).',
    'catheter_wall_thickness_m': 'Catheter wall thickness (m).',
    'wall_attenuation_per_m': 'Catheter wall attenuation coefficient (1/m).',
    'clot_attenuation_per_m': 'Clot attenuation coefficient, Beer-Lambert (1/m).',
    'clot_density_jitter': 'Relative frame-to-frame jitter of the clot optical density.',
    'robot_transmittance': 'Light transmitted by the robot (0 = opaque).',
    'ray_samples': 'Samples per ray across the lumen when projecting the clot grid.',
    'seed': 'Seed of the image noise.',
    'robot_optical_depth': 'Optical depth above which a pixel is the (opaque) robot.',
    'robot_optical_depth_low': 'Hysteresis: connected pixels above this join the robot.',
    'clot_optical_depth': 'Optical depth above which a pixel is a clot candidate.',
    'opening_px': 'Size of the square structuring element of the opening (pixels).',
    'closing_px': 'Size of the square structuring element of the closing (pixels).',
    'robot_margin_px': 'Pixels around the robot hidden by its blurred edge.',
    'rim_px': 'Pixels around other components excluded with them.',
    'calibration_frames': 'Frames averaged to calibrate each clot.',
    'calibration_volume_mm3': 'Known initial clot volume (mm3); 0 = the first shape received.',
    'flat_field_frames': 'Empty-catheter frames averaged into the flat field.',
    'rate_window_s': 'Sliding window of the removal-rate fit (simulated s).',
    'rate_min_samples': 'Fewest volume samples in the window to give a rate.',
    'rate_min_span_fraction': 'Fewest fraction of the window the samples must span.',
    'rate_bins': 'Time bins (medians) the window is reduced to before the Theil-Sen fit.',
    'rate_period_s': 'How often the removal rate is refitted and published (simulated s).',
    'method': 'Volume estimator: optical_depth or silhouette.',
}
FRAME_PROCESSING_DESCRIPTION = (
    'Where frames are rendered and measured: worker_process (a child process, off the '
    'executor thread) or node_thread (in the frame callback). Read-only.')


def _parameter_specs() -> list[tuple[str, object, ParameterDescriptor]]:
    specs = []
    for cls, ranges in ((CameraConfig, CAMERA_RANGES), (EstimatorConfig, ESTIMATOR_RANGES)):
        defaults = cls()
        for f in fields(cls):
            if f.name == 'robot':
                continue
            value = getattr(defaults, f.name)
            descriptor = ParameterDescriptor(name=f.name, description=_DESCRIPTIONS[f.name])
            low_high = ranges.get(f.name)
            if f.name in ('width_px', 'height_px'):
                low_high = (0, ranges[f.name][1])  # 0 is accepted and reported, not refused
            if isinstance(value, int) and low_high is not None:
                descriptor.integer_range = [IntegerRange(
                    from_value=int(low_high[0]), to_value=int(low_high[1]), step=0)]
            elif isinstance(value, float) and low_high is not None:
                descriptor.floating_point_range = [FloatingPointRange(
                    from_value=float(low_high[0]), to_value=float(low_high[1]), step=0.0)]
            elif f.name == 'method':
                descriptor.additional_constraints = 'one of: ' + ', '.join(ESTIMATOR_METHODS)
            specs.append((f.name, value, descriptor))
    return specs


def camera_info(view: ViewGeometry, cfg: CameraConfig, header: Header) -> CameraInfo:
    """CameraInfo of one view's ROI: pinhole intrinsics, principal point at the ROI centre."""
    info = CameraInfo()
    info.header = header
    info.width, info.height = view.width_px, view.height_px
    f = cfg.focal_length_px
    cx, cy = 0.5 * (view.width_px - 1), 0.5 * (view.height_px - 1)
    info.distortion_model = 'plumb_bob'
    info.d = [0.0] * 5
    info.k = [f, 0.0, cx, 0.0, f, cy, 0.0, 0.0, 1.0]
    info.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    info.p = [f, 0.0, cx, 0.0, 0.0, f, cy, 0.0, 0.0, 0.0, 1.0, 0.0]
    return info


def encoded_image_message(image: EncodedImage, header: Header) -> Image:
    """sensor_msgs/Image of an :class:`~clot_ros.camera.image_encoding.EncodedImage`."""
    msg = Image()
    msg.header = header
    msg.height, msg.width = image.height_px, image.width_px
    msg.is_bigendian = 0
    msg.encoding = image.encoding
    msg.step = image.step
    msg.data = image.data
    return msg


_PROBE_STAMP = (0x12345678, 0x0ABCDEF0)
_STAMP = struct.Struct('<iI')


class StampedCdr:
    """A message serialised once; each frame only its header stamp (and trailing data) change.

    Publishing bytes skips rclpy's Python-to-C conversion and serialisation of the whole
    message. The template is checked when built: little-endian CDR, header stamp right after
    the 4-byte encapsulation, and (``data_len`` > 0) the message ending in a ``uint8[]`` of
    that length. ``ok`` is False otherwise, and the caller publishes the message object.
    """

    def __init__(self, msg, data_len: int = 0) -> None:
        self.message = msg
        msg.header.stamp.sec, msg.header.stamp.nanosec = _PROBE_STAMP
        data = serialize_message(msg)
        end = len(data) - data_len
        self.ok = (data[:2] == b'\x00\x01' and data[4:12] == _STAMP.pack(*_PROBE_STAMP)
                   and end >= 16
                   and (data_len == 0 or struct.unpack_from('<I', data, end - 4)[0] == data_len))
        self._prefix = bytearray(data[:end])
        self._data_len = data_len

    def pack(self, sec: int, nanosec: int, payload: bytes = b'') -> bytes:
        """Return the message serialised, stamped (sec, nanosec), ending in ``payload``."""
        assert len(payload) == self._data_len
        _STAMP.pack_into(self._prefix, 4, sec, nanosec)
        return bytes(self._prefix) + payload


def pose_from_cdr(data: bytes) -> tuple[float, ...] | None:
    """Position (x, y, z) and quaternion (x, y, z, w) of a serialised PoseStamped.

    Reads the little-endian CDR layout (header stamp, frame id, then 7 doubles 8-aligned);
    None when the bytes are not laid out that way (then deserialise them with rclpy).
    """
    if len(data) < 16 or data[:2] != b'\x00\x01':
        return None
    (length,) = struct.unpack_from('<I', data, 12)
    start = 4 + ((12 + length + 7) & ~7)  # alignment counts from the end of the encapsulation
    if len(data) != start + 56:
        return None
    return struct.unpack_from('<7d', data, start)


class VirtualCameraNode(Node):
    """The virtual camera volume estimator (module docstring: topics, parameters, QoS)."""

    def __init__(self, **kwargs) -> None:
        super().__init__(NODE_NAME, **kwargs)
        if 'use_sim_time' not in self._parameter_overrides:
            # Frames are triggered on simulated time: robot_sim owns /clock.
            self.set_parameters([Parameter('use_sim_time', Parameter.Type.BOOL, True)])
        self._names = []
        for name, value, descriptor in _parameter_specs():
            self.declare_parameter(name, value, descriptor)
            self._names.append(name)
        processing = self.declare_parameter(
            'frame_processing', WORKER_PROCESS, ParameterDescriptor(
                name='frame_processing', description=FRAME_PROCESSING_DESCRIPTION,
                read_only=True, additional_constraints='one of: ' + ', '.join(
                    FRAME_PROCESSING))).value
        if processing not in FRAME_PROCESSING:
            raise ParameterError(f'frame_processing must be one of {FRAME_PROCESSING}, '
                                 f'got {processing!r}')
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._on_parameters_set)
        self._robot = robot_geometry_from_rig()
        self._config_error: str | None = None
        camera, estimator = self._configs()
        self._camera_cfg = camera or CameraConfig(robot=self._robot)
        self._estimator_cfg = estimator or EstimatorConfig()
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
        self._frames = 0
        self._skipped = 0
        self._cost_s = 0.0  # processing wall time of the frames after the first
        self._cpu_s = 0.0  # processing CPU time (its thread) of those frames
        self._startup_s = 0.0  # processing wall time of the first frame (flat field)
        self._node_s = 0.0  # executor-thread wall time of all frames: hand-over + publishing
        self._node_cpu_s = 0.0  # executor-thread CPU time of the same
        self._infos: dict[str, tuple[tuple[ViewGeometry, CameraConfig], StampedCdr]] = {}
        # Per view: the serialised Image and CameraInfo, restamped every frame.
        self._images: dict[str, tuple[tuple, StampedCdr]] = {}
        self._last_status: float | None = None
        self._last_problem: tuple[str, float] | None = None
        self._pub_images = {n: self.create_publisher(Image, t[0], qos.IMAGE_QOS)
                            for n, t in VIEW_TOPICS.items()}
        self._pub_infos = {n: self.create_publisher(CameraInfo, t[1], qos.LATCHED_QOS)
                           for n, t in VIEW_TOPICS.items()}
        self._pub_volume = self.create_publisher(Float64, topics.CAMERA_VOLUME, qos.STATE_QOS)
        self._pub_rate = self.create_publisher(Float64, topics.CAMERA_REMOVAL_RATE,
                                               qos.STATE_QOS)
        self._pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS,
                                               qos.DIAGNOSTICS_QOS)
        # Both inputs arrive serialised and are decoded only when a frame is taken: the pose
        # comes at 50 Hz, the shape at 2 Hz, frames at 10 Hz (raw=True skips rclpy's
        # per-message conversion to Python objects).
        self.create_subscription(PointCloud2, topics.CLOT_SHAPE, self._on_shape,
                                 qos.LATCHED_QOS, raw=True)
        self.create_subscription(PoseStamped, topics.ROBOT_POSE, self._on_pose, qos.STATE_QOS,
                                 raw=True)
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
        self._skipped += 1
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
        """Stop the worker process (publishing what it had finished)."""
        self.flush()
        self._frames_runner.close()

    def destroy_node(self) -> None:
        self._frames_runner.close()
        super().destroy_node()

    # --- parameters ------------------------------------------------------------------
    def _values(self, overrides: dict[str, object] | None = None) -> dict[str, object]:
        values = {n: self.get_parameter(n).value for n in self._names}
        values.update(overrides or {})
        return values

    def _build(self, values: dict[str, object]) -> tuple[CameraConfig, EstimatorConfig]:
        cam = {f.name: values[f.name] for f in fields(CameraConfig) if f.name != 'robot'}
        est = {f.name: values[f.name] for f in fields(EstimatorConfig)}
        return CameraConfig(robot=self._robot, **cam), EstimatorConfig(**est)

    def _configs(self) -> tuple[CameraConfig | None, EstimatorConfig | None]:
        try:
            camera, estimator = self._build(self._values())
        except ValueError as exc:
            self._config_error = str(exc)
            return None, None
        self._config_error = None
        return camera, estimator

    def _frame_rate(self) -> float:
        return float(self.get_parameter('frame_rate_hz').value)

    def _on_set_parameters(self, parameters: list[Parameter]) -> SetParametersResult:
        # rclpy checks types and ranges; refuse what it lets through: NaN, bad method,
        # and values no config can be built from (image size excepted: see width_px).
        result = SetParametersResult(successful=True)
        mine = {p.name: p.value for p in parameters if p.name in self._names}
        if not mine:
            return result
        for name, value in mine.items():
            if isinstance(value, float) and not math.isfinite(value):
                return SetParametersResult(successful=False,
                                           reason=f'{name} must be finite, got {value}')
        if 'method' in mine and mine['method'] not in ESTIMATOR_METHODS:
            return SetParametersResult(
                successful=False,
                reason=f'method must be one of {ESTIMATOR_METHODS}, got {mine["method"]!r}')
        values = self._values(mine)
        probe = dict(values, width_px=max(int(values['width_px']), 8),
                     height_px=max(int(values['height_px']), 8))
        try:
            self._build(probe)
        except (ValueError, TypeError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return result

    def _on_parameters_set(self, parameters: list[Parameter]) -> None:
        names = {p.name for p in parameters}
        if not names & set(self._names):
            return
        camera, estimator = self._configs()
        if camera is not None and estimator is not None:
            # Frames already handed over keep the settings they were taken with.
            self._camera_cfg, self._estimator_cfg = camera, estimator
            try:
                self._frames_runner.reconfigure(camera, estimator)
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
        self._node_s += time.perf_counter() - started
        self._node_cpu_s += time.thread_time() - cpu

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
        self._node_s += time.perf_counter() - started
        self._node_cpu_s += time.thread_time() - cpu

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
        if self._frames == 0:
            self._startup_s = out.cost_s  # flat field, compiled-kernel load: once
        else:
            self._cost_s += out.cost_s
            self._cpu_s += out.cpu_s
        self._frames += 1
        if out.calibration is not None:
            cal = self.calibration = out.calibration
            self._report(DiagnosticStatus.OK, 'calibrated on the initial clot', {
                'calibration_volume_mm3': f'{cal.volume_mm3:.3f}',
                'pixel_scale_x_um': f'{cal.pixel_scale_x_m * 1e6:.2f}',
                'model_pixel_scale_um': f'{self._frame_cfg.pixel_size_m * 1e6:.2f}'})
        if out.skipped is not None and out.skipped != 'calibrating':
            self._skipped += 1
            self._problem(time_s, DiagnosticStatus.WARN, f'frame skipped: {out.skipped}')
        self._routine_status(time_s)

    def _publish_view(self, name: str, image: EncodedImage, sec: int, nanosec: int) -> None:
        """Publish one view's image and camera info, stamped (sec, nanosec), as bytes."""
        key = (image.height_px, image.width_px, image.encoding)
        cached = self._images.get(name)
        if cached is None or cached[0] != key:
            msg = encoded_image_message(image, Header(frame_id=OPTICAL_FRAMES[name]))
            cached = self._images[name] = (key, StampedCdr(msg, len(image.data)))
        info = self._camera_info(name)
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

    def _camera_info(self, name: str) -> StampedCdr:
        """Return the view's CameraInfo, rebuilt only when the camera or its ROI changes."""
        view, cfg = self._frame_views[name], self._frame_cfg
        cached = self._infos.get(name)
        if cached is None or not (cached[0][0] is view and cached[0][1] is cfg
                                  or cached[0] == (view, cfg)):
            msg = camera_info(view, cfg, Header(frame_id=OPTICAL_FRAMES[name]))
            cached = ((view, cfg), StampedCdr(msg))
            self._infos[name] = cached
        return cached[1]

    @property
    def mean_frame_cost_ms(self) -> float:
        """Mean wall time of processing a frame (render + estimate), after the first, ms."""
        return 1e3 * self._cost_s / (self._frames - 1) if self._frames > 1 else float('nan')

    @property
    def mean_frame_cpu_ms(self) -> float:
        """Mean CPU time of processing a frame (its thread or process), after the first, ms."""
        return 1e3 * self._cpu_s / (self._frames - 1) if self._frames > 1 else float('nan')

    @property
    def mean_node_thread_ms(self) -> float:
        """Mean executor-thread wall time per frame: hand-over, waiting, publishing, ms."""
        return 1e3 * self._node_s / self._frames if self._frames else float('nan')

    @property
    def mean_node_thread_cpu_ms(self) -> float:
        """Mean executor-thread CPU time per frame (the wall time less preemption), ms."""
        return 1e3 * self._node_cpu_s / self._frames if self._frames else float('nan')

    @property
    def worker_wait_ms(self) -> float:
        """Total time the executor waited for the worker to finish a frame, ms."""
        return 1e3 * self._frames_runner.wait_s

    def _skip(self, time_s: float, reason: str) -> None:
        self._skipped += 1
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
        self._report(DiagnosticStatus.OK, 'running', {
            'frames': str(self._frames), 'skipped_frames': str(self._skipped),
            'frame_processing': self.frame_processing,
            'mean_frame_cost_ms': f'{self.mean_frame_cost_ms:.3f}',
            'mean_frame_cpu_ms': f'{self.mean_frame_cpu_ms:.3f}',
            'mean_node_thread_ms': f'{self.mean_node_thread_ms:.3f}',
            'mean_node_thread_cpu_ms': f'{self.mean_node_thread_cpu_ms:.3f}',
            'worker_wait_ms': f'{self.worker_wait_ms:.1f}',
            'first_frame_cost_ms': f'{1e3 * self._startup_s:.1f}',
            'calibrated': str(self.calibration is not None)})

    def _report(self, level: bytes, message: str,
                values: dict[str, str] | None = None) -> None:
        status = DiagnosticStatus(level=level, name=f'{NODE_NAME}: camera', message=message,
                                  hardware_id=NODE_NAME)
        status.values = [KeyValue(key=k, value=v) for k, v in (values or {}).items()]
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.get_clock().now().to_msg()
        self._pub_diag.publish(array)
        if level != DiagnosticStatus.OK:
            self.get_logger().warning(message, throttle_duration_sec=5.0)
