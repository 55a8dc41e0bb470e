"""Configuration of the virtual camera: optics, sensor, scene and estimator (frozen dataclasses).

Every number of the imaging model is a named field here, declared in the settings schema
(:mod:`clot_ros.schema`: description, unit, range) with its source or rationale next to it and
in ``docs/camera.md`` ("Camera model"). The values are those of ``config/camera.yaml``, read on
demand by :func:`load_camera_config` (the robot's dimensions come from ``config/rig.yaml``);
the node declares each field as a ROS parameter of the same name and range
(:func:`clot_ros.ros.parameters.param_specs`). The pure modules take only these objects.

Lengths are metres, times seconds, signals electrons (e⁻) or digital numbers (DN).
"""

from dataclasses import dataclass, replace
import functools
from pathlib import Path
from typing import Any

from clot_ros.camera.worker import FRAME_PROCESSING, WORKER_PROCESS
from clot_ros.physics.config import RigConfig, load_rig_config
from clot_ros.schema import (
    ConfigError,
    as_mapping,
    build,
    check_value,
    find_config_file,
    read_yaml_mapping,
    setting,
    settings_of,
)

CONFIG_FILE_NAME = 'camera.yaml'
SECTIONS = ('camera', 'estimator')
ESTIMATOR_METHODS = ('optical_depth', 'silhouette')
MIN_IMAGE_SIZE_PX = 8


@dataclass(frozen=True)
class RobotGeometry:
    """Robot silhouette: head cylinder, then neck and helical tail of tail diameter (metres).

    As in the physics (``clot_ros.physics.model.helix``): the pose on ``/robot/pose`` is the
    head's centre, body +x points from the head to the tail (the tail leads into the clot),
    the tail starts ``head_length/2 + neck_length`` ahead of the head's centre.
    """

    tail_length_m: float = setting('Length of the helical tail.', unit='m', low=0.0)
    tail_diameter_m: float = setting('Outer diameter of the helical tail.', unit='m', low=0.0)
    head_length_m: float = setting('Length of the magnetic head.', unit='m', low=0.0)
    head_diameter_m: float = setting('Diameter of the magnetic head.', unit='m', low=0.0)
    neck_length_m: float = setting('Length of the neck between head and tail.', unit='m',
                                   low=0.0)

    @classmethod
    def from_rig(cls, rig: RigConfig) -> 'RobotGeometry':
        """Return the robot's dimensions in ``config/rig.yaml``."""
        robot = rig.robot
        return cls(tail_length_m=robot.tail_length_m,
                   tail_diameter_m=robot.tail_outer_diameter_m,
                   head_length_m=robot.head_length_m, head_diameter_m=robot.head_diameter_m,
                   neck_length_m=robot.neck_length_m)

    @property
    def total_length_m(self) -> float:
        return self.head_length_m + self.neck_length_m + self.tail_length_m

    @property
    def tip_offset_m(self) -> float:
        """Distance from the head's centre to the tail tip along body x."""
        return 0.5 * self.head_length_m + self.neck_length_m + self.tail_length_m


@dataclass(frozen=True)
class CameraConfig:
    """One camera model shared by the side (xz) and the top (xy) view."""

    # --- timing -------------------------------------------------------------------------
    # Frames per second of simulated time. The paper's Basler runs at up to 120 fps; 10 fps is
    # the minimum and already gives 6000 volume samples over a 10-minute trial.
    frame_rate_hz: float = setting('Frames per second of simulated time (side camera).',
                                   unit='Hz', low=0.1, high=1000.0)
    # The top camera takes a frame every this many side-camera frames: the paper's second
    # camera (a Sony XCD-X710 FireWire camera, 30 fps at full resolution) is 4 times slower
    # than its 120 fps Basler avA1000-120kc, so 2.5 fps at the default 10 fps. Between top
    # frames the volume uses the latest top measurement (≤ 0.3 s old at the defaults; the
    # clot loses ~0.005 mm³ in that time at the paper's 35 Hz rate). It also keeps the
    # camera's cost in sim_node down: a top frame costs about as much as a side frame.
    top_view_every: int = setting('The top camera takes one frame every this many side frames.',
                                  low=1, high=1000)
    # --- optics: pinhole model, scaled orthographic (weak perspective) projection ---------
    # Sensor pixel pitch: 5.5 µm, the KAI-01050-class CCD of the paper's Basler aviator
    # avA1000-120k series (datasheet value, not re-measured here).
    pixel_pitch_m: float = setting('Sensor pixel pitch (m).', unit='m', low=1e-07, high=0.0001)
    # A 12 mm C-mount lens at 175 mm working distance: object pixel = pitch · D / f ≈ 80 µm,
    # so the 4 mm lumen spans 50 rows and the 346 µm tail 4.3 px (at 100 µm the blurred
    # tail's core is too faint to tell from a thick clot chord reliably). The catheter's
    # depth (4 mm) is small next to D, so the projection is orthographic with the scale at
    # the axis; the perspective scale change across the lumen is only ±R/D = ±1.1 % and
    # symmetric.
    focal_length_m: float = setting(
        'Lens focal length (m); object pixel = pitch * distance / focal length.',
        unit='m', low=0.001, high=1.0)
    working_distance_m: float = setting('Distance from the lens to the catheter axis (m).',
                                        unit='m', low=0.001, high=10.0)
    # Region of interest (AOI) read out of the sensor, pixels. 132 × 72 px cover 10.6 mm of
    # catheter (the clot plus 2.6 mm in front of it, where the robot works) by 5.8 mm (the
    # 5 mm catheter plus margin); sized for the per-frame budget (docs/camera.md).
    width_px: int = setting(
        'ROI width (pixels, along x). Below 8 the camera skips frames with a diagnostic.',
        unit='px', low=0, high=4096)
    height_px: int = setting(
        'ROI height (pixels, across the catheter). Below 8 the camera skips frames.',
        unit='px', low=0, high=4096)
    # The ROI is placed on the first clot seen: its rear face this far from the right edge.
    rear_margin_m: float = setting('Distance from the clot rear face to the ROI right edge (m).',
                                   unit='m', low=0.0, high=0.01)
    # Optical blur: Gaussian PSF, σ in pixels (a slightly defocused f/8 lens; the catheter
    # wall's curvature smears edges too). 0 disables it.
    blur_sigma_px: float = setting('Optical blur, Gaussian sigma (pixels).',
                                   unit='px', low=0.0, high=10.0)
    # --- illumination (back light) -------------------------------------------------------
    # Linear illumination gradient: relative change of the back light across the ROI width
    # (x) and height; ±10 % is a typical LED panel's non-uniformity.
    illumination_gradient_x: float = setting('Relative back-light change across the ROI width.',
                                             low=-1.0, high=1.0)
    illumination_gradient_v: float = setting('Relative back-light change across the ROI height.',
                                             low=-1.0, high=1.0)
    # Back light in the clear fluid, as a fraction of the full well (leaves headroom for
    # the gradient and the shot noise without saturating).
    exposure_fill: float = setting('Back light in clear fluid as a fraction of the full well.',
                                   low=0.01, high=1.0)
    # --- sensor --------------------------------------------------------------------------
    # Full-well capacity and read noise of a KAI-01050-class interline CCD (order of
    # magnitude: 20 ke⁻ and ~12 e⁻ rms). Shot noise follows from the signal (Poisson,
    # drawn as Gaussian since every lit pixel holds ≫ 100 e⁻).
    full_well_e: float = setting('Full-well capacity (electrons).',
                                 unit='e-', low=100.0, high=10000000.0)
    read_noise_e: float = setting('Read noise (electrons rms).', unit='e-', low=0.0, high=10000.0)
    # Global noise scale (1 = the sensor above; 0 = noise-free rendering).
    noise_scale: float = setting('Scale of all noise (1 = sensor model, 0 = noise-free).',
                                 low=0.0, high=100.0)
    # ADC depth; > 8 bits is published as mono16, MSB-aligned (Mono12 on the avA1000).
    bit_depth: int = setting('ADC bits; above 8 the image is mono16 (MSB-aligned).',
                             low=8, high=16)
    # --- scene ---------------------------------------------------------------------------
    catheter_inner_radius_m: float = setting('Catheter inner radius (m).',
                                             unit='m', low=0.0001, high=0.05)
    catheter_wall_thickness_m: float = setting('Catheter wall thickness (m).',
                                               unit='m', low=0.0, high=0.01)
    # Attenuation of the catheter wall (clear PVC/silicone): ~55 % transmission along the
    # longest chord (3 mm) near the lumen edge, so the walls show as darker bands.
    wall_attenuation_per_m: float = setting('Catheter wall attenuation coefficient (1/m).',
                                            unit='1/m', low=0.0, high=100000.0)
    # Clot attenuation, Beer–Lambert: the back-lit clot transmits e^(−1.2) = 30 % along its
    # 4 mm diameter. A real whole-blood clot is darker; the twin keeps it translucent so that
    # the image carries its thickness (see docs/camera.md). Calibrated away per clot.
    clot_attenuation_per_m: float = setting('Clot attenuation coefficient, Beer-Lambert (1/m).',
                                            unit='1/m', low=1.0, high=100000.0)
    # Frame-to-frame relative jitter of the clot's optical density: debris, bubbles and the
    # "continuous chemical reaction and interaction" noise of the paper's Fig. 7. 0.3 % keeps
    # the zero-input response flat within ~1 %, as in Fig. 7.
    clot_density_jitter: float = setting(
        'Relative frame-to-frame jitter of the clot optical density.',
        low=0.0, high=0.5)
    # The robot (NdFeB head, aluminium tail) is opaque.
    robot_transmittance: float = setting('Light transmitted by the robot (0 = opaque).',
                                         low=0.0, high=1.0)
    # Ray samples across the lumen when projecting the polar clot grid (1 per pixel).
    ray_samples: int = setting('Samples per ray across the lumen when projecting the clot grid.',
                               low=8, high=4096)
    seed: int = setting('Seed of the image noise.', low=0, high=2147483647)
    # The robot's silhouette (config/rig.yaml, not camera.yaml).
    robot: RobotGeometry = setting('Robot dimensions (from config/rig.yaml).')

    def __post_init__(self) -> None:
        problems = validate_camera_config(self)
        if problems:
            raise ValueError('; '.join(problems))

    @property
    def pixel_size_m(self) -> float:
        """Object-side pixel size at the catheter axis (pinhole, thin lens: pitch · D / f)."""
        return self.pixel_pitch_m * self.working_distance_m / self.focal_length_m

    @property
    def focal_length_px(self) -> float:
        return self.focal_length_m / self.pixel_pitch_m

    @property
    def max_dn(self) -> int:
        return (1 << self.bit_depth) - 1

    @property
    def electrons_per_dn(self) -> float:
        return self.full_well_e / self.max_dn


@dataclass(frozen=True)
class EstimatorConfig:
    """Segmentation, calibration and removal-rate estimation."""

    # A pixel transmitting less than e^(−2.5) = 8 % of the flat field is the (opaque) robot:
    # the thickest clot chord transmits ≥ 30 %, and the blurred core of the 346 µm tail
    # imaged on 4.3 px transmits ≤ 2 %.
    robot_optical_depth: float = setting(
        'Optical depth above which a pixel is the (opaque) robot.',
        low=0.1, high=20.0)
    # Hysteresis: pixels connected to a robot core and above e^(−1.8) = 17 % transmission are
    # robot too (a blurred 4-px tail's core can miss the high threshold). Must stay above the
    # clot's thickest chord (1.2 at the default attenuation).
    robot_optical_depth_low: float = setting(
        'Hysteresis: connected pixels above this join the robot.',
        low=0.1, high=20.0)
    # A pixel whose optical depth exceeds this is a clot candidate: the thinnest chord in a
    # lumen-edge row (≈0.6 mm) gives ≈0.18, ten times the per-pixel noise (~0.015).
    clot_optical_depth: float = setting('Optical depth above which a pixel is a clot candidate.',
                                        low=0.0, high=10.0)
    # Square structuring elements of the opening (drops noise specks, thin bridges) and the
    # closing (fills pinholes), pixels; 0 or 1 skips the operation. The closing is off by
    # default: pinholes change neither the optical-depth integral (taken over the clot's
    # box) nor the silhouette extents (first to last pixel per column), and it costs
    # ~0.13 ms per view.
    opening_px: int = setting('Size of the square structuring element of the opening (pixels).',
                              unit='px', low=0, high=15)
    closing_px: int = setting('Size of the square structuring element of the closing (pixels).',
                              unit='px', low=0, high=15)
    # Extra pixels around the robot mask that its blurred edge contaminates (≈3 σ_blur).
    robot_margin_px: int = setting('Pixels around the robot hidden by its blurred edge.',
                                   unit='px', low=0, high=20)
    # Pixels added around the clot mask before integrating, so the blurred rim is counted.
    rim_px: int = setting('Pixels around other components excluded with them.',
                          unit='px', low=0, high=20)
    # Frames averaged to calibrate each clot against its known initial volume.
    calibration_frames: int = setting('Frames averaged to calibrate each clot.', low=1, high=10000)
    # Known initial volume of the clot (mm³): the paper weighs each clot (0.11 g). 0 = take
    # the volume of the first /clot/shape received, the twin's "weighing".
    calibration_volume_mm3: float = setting(
        'Known initial clot volume (mm3); 0 = the first shape received.',
        unit='mm3', low=0.0, high=100000.0)
    # Frames averaged into the flat field (back light + walls, no clot) at start-up.
    flat_field_frames: int = setting('Empty-catheter frames averaged into the flat field.',
                                     low=1, high=1000)
    # Removal rate: robust (Theil–Sen) slope over a sliding window of simulated time. The
    # paper reports whole-trial slopes (40 min); 10 minutes keep the statistical error well
    # under 1 % of the 35 Hz rate at the default noise and average out the slow drift of the
    # robot's occlusion as it bores into the clot (bench_camera.py: on the rig physics a
    # 300-s window at the end of a 10-min run was 18 % off, the 600-s one 0.1 %). Shorter
    # windows follow a change of frequency faster.
    rate_window_s: float = setting('Sliding window of the removal-rate fit (simulated s).',
                                   unit='s', low=1.0, high=100000.0)
    # Publish a rate only when the window holds this many volume samples ...
    rate_min_samples: int = setting('Fewest volume samples in the window to give a rate.',
                                    low=3, high=1000000)
    # ... spanning at least this long: the window grows from the first sample to rate_window_s,
    # so a rate comes within the first simulated minute. 30 s from the estimate's noise: the
    # volume estimate's frame-to-frame sd is 0.24 % (0.23 mm3; bench_camera.py static clot,
    # 300 frames), so a least-squares slope over n = 10 T frames spanning T s has an sd of
    # 0.23 * sqrt(12 / (n T^2)) * 60 = 0.09 mm3/min at T = 30 s (Theil-Sen on 60 bin medians:
    # ~0.1), a tenth of the 35 Hz rate (-1 mm3/min); 20 s would give ~0.2, 60 s ~0.035.
    rate_min_span_s: float = setting(
        'Fewest simulated seconds the samples must span to give a rate (the window grows from '
        'the first sample until rate_window_s).', unit='s', low=0.0, high=100000.0)
    # The samples in the window are reduced to medians of this many bins before the
    # Theil–Sen fit (robust as well, and keeps the fit O(bins²) at any frame rate).
    rate_bins: int = setting(
        'Time bins (medians) the window is reduced to before the Theil-Sen fit.',
        low=3, high=10000)
    # Fit and publish the rate this often (simulated seconds).
    rate_period_s: float = setting(
        'How often the removal rate is refitted and published (simulated s).',
        unit='s', low=0.01, high=10000.0)
    # Volume estimator: 'optical_depth' (Beer–Lambert integral over the segmented clot,
    # both views averaged) or 'silhouette' (two-view elliptic disk integration, blind to
    # concave fronts; kept for comparison with the paper's silhouette method).
    method: str = setting('Volume estimator: optical_depth or silhouette.',
                          choices=ESTIMATOR_METHODS)

    def __post_init__(self) -> None:
        problems = validate_estimator_config(self)
        if problems:
            raise ValueError('; '.join(problems))


@dataclass(frozen=True, kw_only=True)
class VirtualCameraParameters:
    """``virtual_camera``'s own parameter; the others are the camera and estimator configs."""

    frame_processing: str = setting(
        'Where frames are rendered and measured: worker_process (a child process, off the '
        'executor thread) or node_thread (in the frame callback). Read-only.',
        default=WORKER_PROCESS, choices=FRAME_PROCESSING, read_only=True)


def _problems(cfg: Any) -> list[str]:
    """Return the reasons the fields of ``cfg`` are out of their declared type or range."""
    problems = []
    for name, (hint, _, meta) in settings_of(type(cfg)).items():
        if name == 'robot':
            continue
        reason = check_value(name, hint, getattr(cfg, name), meta)[1]
        if reason is not None:
            problems.append(reason)
    return problems


def validate_camera_config(cfg: CameraConfig) -> list[str]:
    """Return the reasons ``cfg`` is unusable (empty when it is fine)."""
    problems = _problems(cfg)
    if cfg.width_px < MIN_IMAGE_SIZE_PX or cfg.height_px < MIN_IMAGE_SIZE_PX:
        problems.append(f'image of {cfg.width_px}x{cfg.height_px} px is too small '
                        f'(min {MIN_IMAGE_SIZE_PX}x{MIN_IMAGE_SIZE_PX})')
    return problems


def validate_estimator_config(cfg: EstimatorConfig) -> list[str]:
    """Return the reasons ``cfg`` is unusable (empty when it is fine)."""
    problems = _problems(cfg)
    if not problems and cfg.robot_optical_depth_low > cfg.robot_optical_depth:
        problems.append('robot_optical_depth_low must not exceed robot_optical_depth')
    return problems


def default_camera_config_path() -> Path:
    """Locate ``camera.yaml``: next to the package source, else the installed share dir."""
    return find_config_file(CONFIG_FILE_NAME)


def load_camera_config(path: str | Path | None = None, rig: RigConfig | None = None
                       ) -> tuple[CameraConfig, EstimatorConfig]:
    """Read ``camera.yaml`` (default: the package's) into the camera and estimator configs.

    The robot's dimensions come from ``rig`` (default: ``config/rig.yaml``). A missing,
    mistyped, out-of-range or unknown key is a one-line :class:`ConfigError` naming it.
    """
    config_path = Path(path) if path is not None else default_camera_config_path()
    raw = read_yaml_mapping(config_path)
    where = str(config_path)
    for section in raw:
        if section not in SECTIONS:
            raise ConfigError(f'{where}: {section}: unknown section')
    for section in SECTIONS:
        if not isinstance(raw.get(section), dict):
            raise ConfigError(f'{where}: {section}: expected a mapping')
    if 'robot' in raw['camera']:
        raise ConfigError(f'{where}: camera.robot: the robot is set in rig.yaml')
    robot = RobotGeometry.from_rig(rig if rig is not None else load_rig_config())
    try:
        camera = build(CameraConfig, dict(raw['camera'], robot=as_mapping(robot)), 'camera.',
                       where)
        estimator = build(EstimatorConfig, raw['estimator'], 'estimator.', where)
    except ConfigError:
        raise
    except ValueError as exc:  # a cross-field rule (__post_init__)
        raise ConfigError(f'{where}: {exc}') from exc
    return camera, estimator


@functools.lru_cache(maxsize=1)
def _shipped() -> tuple[CameraConfig, EstimatorConfig]:
    return load_camera_config()


def default_camera_config(**changes: Any) -> CameraConfig:
    """Return the shipped camera configuration (config/camera.yaml), with ``changes``."""
    return replace(_shipped()[0], **changes)


def default_estimator_config(**changes: Any) -> EstimatorConfig:
    """Return the shipped estimator configuration (config/camera.yaml), with ``changes``."""
    return replace(_shipped()[1], **changes)
