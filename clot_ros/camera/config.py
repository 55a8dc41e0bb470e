"""Configuration of the virtual camera: optics, sensor, scene and estimator (frozen dataclasses).

Every number of the imaging model is a named field here, with its source or rationale next to
it and in ``docs/camera.md`` ("Camera model"). The node builds these objects from its ROS
parameters (:func:`camera_config_from_mapping`); the pure modules take only these objects.

Lengths are metres, times seconds, signals electrons (e⁻) or digital numbers (DN).
"""

from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
import math
from typing import Any

# Rig geometry (../shared/INTERFACE.md, "The rig"; issue 4): catheter inner diameter 4 mm.
CATHETER_INNER_RADIUS_M = 0.002
# Not in the paper: a catheter segment with 0.5 mm walls (outer diameter 5 mm). Only its look
# depends on it; the estimator removes the walls with the flat field.
CATHETER_WALL_THICKNESS_M = 0.0005
# Robot (INTERFACE.md; paper Section III): tail 2.2 mm long, 346 µm outer diameter, pitch
# 580 µm, total length 4 mm; head: a 1 mm × 1 mm NdFeB cylinder (../shared/research/rft.md,
# after Khalil et al. 2019); a 0.8 mm neck makes up the 4 mm. Used when config/rig.yaml
# cannot be loaded.
ROBOT_TAIL_LENGTH_M = 2.2e-3
ROBOT_TAIL_DIAMETER_M = 346e-6
ROBOT_HEAD_LENGTH_M = 1.0e-3
ROBOT_HEAD_DIAMETER_M = 1.0e-3
ROBOT_NECK_LENGTH_M = 0.8e-3
# The paper's clot: 4 mm × 7.5 mm, v0 = 94.25 mm³ (Section III).
CLOT_LENGTH_M = 7.5e-3


@dataclass(frozen=True)
class RobotGeometry:
    """Robot silhouette: head cylinder, then neck and helical tail of tail diameter (metres).

    As in the physics (``clot_ros.physics.model.helix``): the pose on ``/robot/pose`` is the
    head's centre, body +x points from the head to the tail (the tail leads into the clot),
    the tail starts ``head_length/2 + neck_length`` ahead of the head's centre.
    """

    tail_length_m: float = ROBOT_TAIL_LENGTH_M
    tail_diameter_m: float = ROBOT_TAIL_DIAMETER_M
    head_length_m: float = ROBOT_HEAD_LENGTH_M
    head_diameter_m: float = ROBOT_HEAD_DIAMETER_M
    neck_length_m: float = ROBOT_NECK_LENGTH_M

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
    frame_rate_hz: float = 10.0
    # The top camera takes a frame every this many side-camera frames: the paper's second
    # camera (a Sony XCD-X710 FireWire camera, 30 fps at full resolution) is 4 times slower
    # than its 120 fps Basler avA1000-120kc, so 2.5 fps at the default 10 fps. Between top
    # frames the volume uses the latest top measurement (≤ 0.3 s old at the defaults; the
    # clot loses ~0.005 mm³ in that time at the paper's 35 Hz rate). It also keeps the
    # camera's cost in sim_node down: a top frame costs about as much as a side frame.
    top_view_every: int = 4
    # --- optics: pinhole model, scaled orthographic (weak perspective) projection ---------
    # Sensor pixel pitch: 5.5 µm, the KAI-01050-class CCD of the paper's Basler aviator
    # avA1000-120k series (datasheet value, not re-measured here).
    pixel_pitch_m: float = 5.5e-6
    # A 12 mm C-mount lens at 175 mm working distance: object pixel = pitch · D / f ≈ 80 µm,
    # so the 4 mm lumen spans 50 rows and the 346 µm tail 4.3 px (at 100 µm the blurred
    # tail's core is too faint to tell from a thick clot chord reliably). The catheter's
    # depth (4 mm) is small next to D, so the projection is orthographic with the scale at
    # the axis; the perspective scale change across the lumen is only ±R/D = ±1.1 % and
    # symmetric.
    focal_length_m: float = 0.012
    working_distance_m: float = 0.175
    # Region of interest (AOI) read out of the sensor, pixels. 132 × 72 px cover 10.6 mm of
    # catheter (the clot plus 2.6 mm in front of it, where the robot works) by 5.8 mm (the
    # 5 mm catheter plus margin); sized for the per-frame budget (README).
    width_px: int = 132
    height_px: int = 72
    # The ROI is placed on the first clot seen: its rear face this far from the right edge.
    rear_margin_m: float = 0.5e-3
    # Optical blur: Gaussian PSF, σ in pixels (a slightly defocused f/8 lens; the catheter
    # wall's curvature smears edges too). 0 disables it.
    blur_sigma_px: float = 0.8
    # --- illumination (back light) -------------------------------------------------------
    # Linear illumination gradient: relative change of the back light across the ROI width
    # (x) and height; ±10 % is a typical LED panel's non-uniformity.
    illumination_gradient_x: float = 0.2
    illumination_gradient_v: float = 0.1
    # Back light in the clear fluid, as a fraction of the full well (leaves headroom for
    # the gradient and the shot noise without saturating).
    exposure_fill: float = 0.75
    # --- sensor --------------------------------------------------------------------------
    # Full-well capacity and read noise of a KAI-01050-class interline CCD (order of
    # magnitude: 20 ke⁻ and ~12 e⁻ rms). Shot noise follows from the signal (Poisson,
    # drawn as Gaussian since every lit pixel holds ≫ 100 e⁻).
    full_well_e: float = 20000.0
    read_noise_e: float = 12.0
    # Global noise scale (1 = the sensor above; 0 = noise-free rendering).
    noise_scale: float = 1.0
    # ADC depth; > 8 bits is published as mono16, MSB-aligned (Mono12 on the avA1000).
    bit_depth: int = 12
    # --- scene ---------------------------------------------------------------------------
    catheter_inner_radius_m: float = CATHETER_INNER_RADIUS_M
    catheter_wall_thickness_m: float = CATHETER_WALL_THICKNESS_M
    # Attenuation of the catheter wall (clear PVC/silicone): ~55 % transmission along the
    # longest chord (3 mm) near the lumen edge, so the walls show as darker bands.
    wall_attenuation_per_m: float = 200.0
    # Clot attenuation, Beer–Lambert: the back-lit clot transmits e^(−1.2) = 30 % along its
    # 4 mm diameter. A real whole-blood clot is darker; the twin keeps it translucent so that
    # the image carries its thickness (see docs/camera.md). Calibrated away per clot.
    clot_attenuation_per_m: float = 300.0
    # Frame-to-frame relative jitter of the clot's optical density: debris, bubbles and the
    # "continuous chemical reaction and interaction" noise of the paper's Fig. 7. 0.3 % keeps
    # the zero-input response flat within ~1 %, as in Fig. 7.
    clot_density_jitter: float = 0.003
    # The robot (NdFeB head, aluminium tail) is opaque.
    robot_transmittance: float = 0.0
    # Ray samples across the lumen when projecting the polar clot grid (1 per pixel).
    ray_samples: int = 50
    robot: RobotGeometry = field(default_factory=RobotGeometry)
    seed: int = 0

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
    robot_optical_depth: float = 2.5
    # Hysteresis: pixels connected to a robot core and above e^(−1.8) = 17 % transmission are
    # robot too (a blurred 4-px tail's core can miss the high threshold). Must stay above the
    # clot's thickest chord (1.2 at the default attenuation).
    robot_optical_depth_low: float = 1.8
    # A pixel whose optical depth exceeds this is a clot candidate: the thinnest chord in a
    # lumen-edge row (≈0.6 mm) gives ≈0.18, ten times the per-pixel noise (~0.015).
    clot_optical_depth: float = 0.06
    # Square structuring elements of the opening (drops noise specks, thin bridges) and the
    # closing (fills pinholes), pixels; 0 or 1 skips the operation. The closing is off by
    # default: pinholes change neither the optical-depth integral (taken over the clot's
    # box) nor the silhouette extents (first to last pixel per column), and it costs
    # ~0.13 ms per view.
    opening_px: int = 3
    closing_px: int = 0
    # Extra pixels around the robot mask that its blurred edge contaminates (≈3 σ_blur).
    robot_margin_px: int = 2
    # Pixels added around the clot mask before integrating, so the blurred rim is counted.
    rim_px: int = 2
    # Frames averaged to calibrate each clot against its known initial volume.
    calibration_frames: int = 10
    # Known initial volume of the clot (mm³): the paper weighs each clot (0.11 g). 0 = take
    # the volume of the first /clot/shape received, the twin's "weighing".
    calibration_volume_mm3: float = 0.0
    # Frames averaged into the flat field (back light + walls, no clot) at start-up.
    flat_field_frames: int = 16
    # Removal rate: robust (Theil–Sen) slope over a sliding window of simulated time. The
    # paper reports whole-trial slopes (40 min); 10 minutes keep the statistical error well
    # under 1 % of the 35 Hz rate at the default noise and average out the slow drift of the
    # robot's occlusion as it bores into the clot (bench_camera.py: on the rig physics a
    # 300-s window at the end of a 10-min run was 18 % off, the 600-s one 0.1 %). Shorter
    # windows follow a change of frequency faster.
    rate_window_s: float = 600.0
    # Publish a rate only when the window holds this many volume samples ...
    rate_min_samples: int = 50
    # ... spanning at least this fraction of the window.
    rate_min_span_fraction: float = 0.5
    # The samples in the window are reduced to medians of this many bins before the
    # Theil–Sen fit (robust as well, and keeps the fit O(bins²) at any frame rate).
    rate_bins: int = 60
    # Fit and publish the rate this often (simulated seconds).
    rate_period_s: float = 1.0
    # Volume estimator: 'optical_depth' (Beer–Lambert integral over the segmented clot,
    # both views averaged) or 'silhouette' (two-view elliptic disk integration, blind to
    # concave fronts; kept for comparison with the paper's silhouette method).
    method: str = 'optical_depth'

    def __post_init__(self) -> None:
        problems = validate_estimator_config(self)
        if problems:
            raise ValueError('; '.join(problems))


ESTIMATOR_METHODS = ('optical_depth', 'silhouette')

# Numeric ranges of the configuration, shared by validation and the node's descriptors:
# name -> (low, high), inclusive.
CAMERA_RANGES: dict[str, tuple[float, float]] = {
    'frame_rate_hz': (0.1, 1000.0),
    'top_view_every': (1, 1000),
    'pixel_pitch_m': (1e-7, 1e-4),
    'focal_length_m': (1e-3, 1.0),
    'working_distance_m': (1e-3, 10.0),
    'width_px': (1, 4096),
    'height_px': (1, 4096),
    'rear_margin_m': (0.0, 0.01),
    'blur_sigma_px': (0.0, 10.0),
    'illumination_gradient_x': (-1.0, 1.0),
    'illumination_gradient_v': (-1.0, 1.0),
    'exposure_fill': (0.01, 1.0),
    'full_well_e': (100.0, 1e7),
    'read_noise_e': (0.0, 1e4),
    'noise_scale': (0.0, 100.0),
    'bit_depth': (8, 16),
    'catheter_inner_radius_m': (1e-4, 0.05),
    'catheter_wall_thickness_m': (0.0, 0.01),
    'wall_attenuation_per_m': (0.0, 1e5),
    'clot_attenuation_per_m': (1.0, 1e5),
    'clot_density_jitter': (0.0, 0.5),
    'robot_transmittance': (0.0, 1.0),
    'ray_samples': (8, 4096),
    'seed': (0, 2 ** 31 - 1),
}
ESTIMATOR_RANGES: dict[str, tuple[float, float]] = {
    'robot_optical_depth': (0.1, 20.0),
    'robot_optical_depth_low': (0.1, 20.0),
    'clot_optical_depth': (0.0, 10.0),
    'opening_px': (0, 15),
    'closing_px': (0, 15),
    'robot_margin_px': (0, 20),
    'rim_px': (0, 20),
    'calibration_frames': (1, 10000),
    'calibration_volume_mm3': (0.0, 1e5),
    'flat_field_frames': (1, 1000),
    'rate_window_s': (1.0, 1e5),
    'rate_min_samples': (3, 1_000_000),
    'rate_min_span_fraction': (0.0, 1.0),
    'rate_bins': (3, 10000),
    'rate_period_s': (0.01, 1e4),
}


def _range_problems(cfg: Any, ranges: Mapping[str, tuple[float, float]]) -> list[str]:
    problems = []
    for name, (low, high) in ranges.items():
        value = getattr(cfg, name)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            problems.append(f'{name} must be a number, got {value!r}')
        elif not math.isfinite(value) or not low <= value <= high:
            problems.append(f'{name}={value!r} is outside [{low}, {high}]')
    return problems


def validate_camera_config(cfg: CameraConfig) -> list[str]:
    """Return the reasons ``cfg`` is unusable (empty when it is fine)."""
    problems = _range_problems(cfg, CAMERA_RANGES)
    if cfg.width_px < 8 or cfg.height_px < 8:
        problems.append(f'image of {cfg.width_px}x{cfg.height_px} px is too small (min 8x8)')
    return problems


def validate_estimator_config(cfg: EstimatorConfig) -> list[str]:
    """Return the reasons ``cfg`` is unusable (empty when it is fine)."""
    problems = _range_problems(cfg, ESTIMATOR_RANGES)
    if not problems and cfg.robot_optical_depth_low > cfg.robot_optical_depth:
        problems.append('robot_optical_depth_low must not exceed robot_optical_depth')
    if cfg.method not in ESTIMATOR_METHODS:
        problems.append(f'method must be one of {ESTIMATOR_METHODS}, got {cfg.method!r}')
    return problems


def camera_config_from_mapping(values: Mapping[str, Any],
                               base: CameraConfig | None = None) -> CameraConfig:
    """Return ``base`` (default config) with the camera fields found in ``values`` replaced."""
    base = base or CameraConfig()
    names = {f.name for f in fields(CameraConfig)} - {'robot'}
    return replace(base, **{k: v for k, v in values.items() if k in names})


def estimator_config_from_mapping(values: Mapping[str, Any],
                                  base: EstimatorConfig | None = None) -> EstimatorConfig:
    """Return ``base`` (default config) with the estimator fields in ``values`` replaced."""
    base = base or EstimatorConfig()
    names = {f.name for f in fields(EstimatorConfig)}
    return replace(base, **{k: v for k, v in values.items() if k in names})


def robot_geometry_from_rig() -> RobotGeometry:
    """Robot dimensions from ``config/rig.yaml`` (head + neck + tail) when it loads.

    Falls back to the named defaults above when the physics config is not available.
    """
    try:
        from clot_ros.physics.config import load_rig_config
        robot = load_rig_config().robot
        return RobotGeometry(
            tail_length_m=float(robot.tail_length_m),
            tail_diameter_m=float(robot.tail_outer_diameter_m),
            head_length_m=float(robot.head_length_m),
            head_diameter_m=float(robot.head_diameter_m),
            neck_length_m=float(robot.neck_length_m))
    except (ImportError, OSError, ValueError, AttributeError, TypeError):
        return RobotGeometry()
