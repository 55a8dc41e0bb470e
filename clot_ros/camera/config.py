"""Configuration of the virtual camera: optics, sensor, scene and estimator (frozen dataclasses).

Every number of the imaging model is a named field here, with its source or rationale next to
it and in ``docs/camera.md`` ("Camera model"); the default values are those of
``config/camera.yaml``, read when this module is imported. The node builds these objects from
its ROS parameters (:func:`camera_config_from_mapping`); the pure modules take only these
objects.

Lengths are metres, times seconds, signals electrons (e⁻) or digital numbers (DN).
"""

from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
import math
from pathlib import Path
import typing
from typing import Any

from clot_ros.physics.config import ConfigError, find_config_file, read_yaml_mapping

CONFIG_FILE_NAME = 'camera.yaml'


def default_camera_config_path() -> Path:
    """Locate ``camera.yaml``: next to the package source, else the installed share dir."""
    return find_config_file(CONFIG_FILE_NAME)


class _Section:
    """One section of ``camera.yaml``: typed look-ups, and a check that no key is left over.

    The dataclasses below take their defaults from it; a missing key, a value of the wrong
    type or a key no field uses (a typo) is a :class:`ConfigError` naming the key.
    """

    def __init__(self, raw: dict[str, Any], path: Path, name: str) -> None:
        values = raw.get(name)
        if not isinstance(values, dict):
            raise ConfigError(f'{path}: {name}: expected a mapping')
        self._values, self._path, self._name = values, path, name
        self._used: set[str] = set()

    def get(self, key: str, kind: type) -> Any:
        where = f'{self._path}: {self._name}.{key}'
        if key not in self._values:
            raise ConfigError(f'{where}: missing')
        value = self._values[key]
        self._used.add(key)
        if kind is float and isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
        if isinstance(value, kind) and not isinstance(value, bool):
            return value
        raise ConfigError(f'{where}: expected {kind.__name__}, got {value!r}')

    def check_all_used(self) -> None:
        unknown = sorted(set(self._values) - self._used)
        if unknown:
            raise ConfigError(f'{self._path}: {self._name}.{unknown[0]}: unknown key')


def _load_sections(path: Path) -> tuple[_Section, _Section]:
    raw = read_yaml_mapping(path)
    unknown = sorted(set(raw) - {'camera', 'estimator'})
    if unknown:
        raise ConfigError(f'{path}: {unknown[0]}: unknown section')
    return _Section(raw, path, 'camera'), _Section(raw, path, 'estimator')


# The defaults of every camera and estimator setting: config/camera.yaml (its values, with
# their sources, are also in docs/camera.md).
_CAMERA, _ESTIMATOR = _load_sections(default_camera_config_path())

# Rig geometry (../shared/INTERFACE.md, "The rig"; issue 4): catheter inner diameter 4 mm.
CATHETER_INNER_RADIUS_M = 0.002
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
    frame_rate_hz: float = _CAMERA.get('frame_rate_hz', float)
    # The top camera takes a frame every this many side-camera frames: the paper's second
    # camera (a Sony XCD-X710 FireWire camera, 30 fps at full resolution) is 4 times slower
    # than its 120 fps Basler avA1000-120kc, so 2.5 fps at the default 10 fps. Between top
    # frames the volume uses the latest top measurement (≤ 0.3 s old at the defaults; the
    # clot loses ~0.005 mm³ in that time at the paper's 35 Hz rate). It also keeps the
    # camera's cost in sim_node down: a top frame costs about as much as a side frame.
    top_view_every: int = _CAMERA.get('top_view_every', int)
    # --- optics: pinhole model, scaled orthographic (weak perspective) projection ---------
    # Sensor pixel pitch: 5.5 µm, the KAI-01050-class CCD of the paper's Basler aviator
    # avA1000-120k series (datasheet value, not re-measured here).
    pixel_pitch_m: float = _CAMERA.get('pixel_pitch_m', float)
    # A 12 mm C-mount lens at 175 mm working distance: object pixel = pitch · D / f ≈ 80 µm,
    # so the 4 mm lumen spans 50 rows and the 346 µm tail 4.3 px (at 100 µm the blurred
    # tail's core is too faint to tell from a thick clot chord reliably). The catheter's
    # depth (4 mm) is small next to D, so the projection is orthographic with the scale at
    # the axis; the perspective scale change across the lumen is only ±R/D = ±1.1 % and
    # symmetric.
    focal_length_m: float = _CAMERA.get('focal_length_m', float)
    working_distance_m: float = _CAMERA.get('working_distance_m', float)
    # Region of interest (AOI) read out of the sensor, pixels. 132 × 72 px cover 10.6 mm of
    # catheter (the clot plus 2.6 mm in front of it, where the robot works) by 5.8 mm (the
    # 5 mm catheter plus margin); sized for the per-frame budget (README).
    width_px: int = _CAMERA.get('width_px', int)
    height_px: int = _CAMERA.get('height_px', int)
    # The ROI is placed on the first clot seen: its rear face this far from the right edge.
    rear_margin_m: float = _CAMERA.get('rear_margin_m', float)
    # Optical blur: Gaussian PSF, σ in pixels (a slightly defocused f/8 lens; the catheter
    # wall's curvature smears edges too). 0 disables it.
    blur_sigma_px: float = _CAMERA.get('blur_sigma_px', float)
    # --- illumination (back light) -------------------------------------------------------
    # Linear illumination gradient: relative change of the back light across the ROI width
    # (x) and height; ±10 % is a typical LED panel's non-uniformity.
    illumination_gradient_x: float = _CAMERA.get('illumination_gradient_x', float)
    illumination_gradient_v: float = _CAMERA.get('illumination_gradient_v', float)
    # Back light in the clear fluid, as a fraction of the full well (leaves headroom for
    # the gradient and the shot noise without saturating).
    exposure_fill: float = _CAMERA.get('exposure_fill', float)
    # --- sensor --------------------------------------------------------------------------
    # Full-well capacity and read noise of a KAI-01050-class interline CCD (order of
    # magnitude: 20 ke⁻ and ~12 e⁻ rms). Shot noise follows from the signal (Poisson,
    # drawn as Gaussian since every lit pixel holds ≫ 100 e⁻).
    full_well_e: float = _CAMERA.get('full_well_e', float)
    read_noise_e: float = _CAMERA.get('read_noise_e', float)
    # Global noise scale (1 = the sensor above; 0 = noise-free rendering).
    noise_scale: float = _CAMERA.get('noise_scale', float)
    # ADC depth; > 8 bits is published as mono16, MSB-aligned (Mono12 on the avA1000).
    bit_depth: int = _CAMERA.get('bit_depth', int)
    # --- scene ---------------------------------------------------------------------------
    catheter_inner_radius_m: float = _CAMERA.get('catheter_inner_radius_m', float)
    catheter_wall_thickness_m: float = _CAMERA.get('catheter_wall_thickness_m', float)
    # Attenuation of the catheter wall (clear PVC/silicone): ~55 % transmission along the
    # longest chord (3 mm) near the lumen edge, so the walls show as darker bands.
    wall_attenuation_per_m: float = _CAMERA.get('wall_attenuation_per_m', float)
    # Clot attenuation, Beer–Lambert: the back-lit clot transmits e^(−1.2) = 30 % along its
    # 4 mm diameter. A real whole-blood clot is darker; the twin keeps it translucent so that
    # the image carries its thickness (see docs/camera.md). Calibrated away per clot.
    clot_attenuation_per_m: float = _CAMERA.get('clot_attenuation_per_m', float)
    # Frame-to-frame relative jitter of the clot's optical density: debris, bubbles and the
    # "continuous chemical reaction and interaction" noise of the paper's Fig. 7. 0.3 % keeps
    # the zero-input response flat within ~1 %, as in Fig. 7.
    clot_density_jitter: float = _CAMERA.get('clot_density_jitter', float)
    # The robot (NdFeB head, aluminium tail) is opaque.
    robot_transmittance: float = _CAMERA.get('robot_transmittance', float)
    # Ray samples across the lumen when projecting the polar clot grid (1 per pixel).
    ray_samples: int = _CAMERA.get('ray_samples', int)
    robot: RobotGeometry = field(default_factory=RobotGeometry)
    seed: int = _CAMERA.get('seed', int)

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
    robot_optical_depth: float = _ESTIMATOR.get('robot_optical_depth', float)
    # Hysteresis: pixels connected to a robot core and above e^(−1.8) = 17 % transmission are
    # robot too (a blurred 4-px tail's core can miss the high threshold). Must stay above the
    # clot's thickest chord (1.2 at the default attenuation).
    robot_optical_depth_low: float = _ESTIMATOR.get('robot_optical_depth_low', float)
    # A pixel whose optical depth exceeds this is a clot candidate: the thinnest chord in a
    # lumen-edge row (≈0.6 mm) gives ≈0.18, ten times the per-pixel noise (~0.015).
    clot_optical_depth: float = _ESTIMATOR.get('clot_optical_depth', float)
    # Square structuring elements of the opening (drops noise specks, thin bridges) and the
    # closing (fills pinholes), pixels; 0 or 1 skips the operation. The closing is off by
    # default: pinholes change neither the optical-depth integral (taken over the clot's
    # box) nor the silhouette extents (first to last pixel per column), and it costs
    # ~0.13 ms per view.
    opening_px: int = _ESTIMATOR.get('opening_px', int)
    closing_px: int = _ESTIMATOR.get('closing_px', int)
    # Extra pixels around the robot mask that its blurred edge contaminates (≈3 σ_blur).
    robot_margin_px: int = _ESTIMATOR.get('robot_margin_px', int)
    # Pixels added around the clot mask before integrating, so the blurred rim is counted.
    rim_px: int = _ESTIMATOR.get('rim_px', int)
    # Frames averaged to calibrate each clot against its known initial volume.
    calibration_frames: int = _ESTIMATOR.get('calibration_frames', int)
    # Known initial volume of the clot (mm³): the paper weighs each clot (0.11 g). 0 = take
    # the volume of the first /clot/shape received, the twin's "weighing".
    calibration_volume_mm3: float = _ESTIMATOR.get('calibration_volume_mm3', float)
    # Frames averaged into the flat field (back light + walls, no clot) at start-up.
    flat_field_frames: int = _ESTIMATOR.get('flat_field_frames', int)
    # Removal rate: robust (Theil–Sen) slope over a sliding window of simulated time. The
    # paper reports whole-trial slopes (40 min); 10 minutes keep the statistical error well
    # under 1 % of the 35 Hz rate at the default noise and average out the slow drift of the
    # robot's occlusion as it bores into the clot (bench_camera.py: on the rig physics a
    # 300-s window at the end of a 10-min run was 18 % off, the 600-s one 0.1 %). Shorter
    # windows follow a change of frequency faster.
    rate_window_s: float = _ESTIMATOR.get('rate_window_s', float)
    # Publish a rate only when the window holds this many volume samples ...
    rate_min_samples: int = _ESTIMATOR.get('rate_min_samples', int)
    # ... spanning at least this fraction of the window.
    rate_min_span_fraction: float = _ESTIMATOR.get('rate_min_span_fraction', float)
    # The samples in the window are reduced to medians of this many bins before the
    # Theil–Sen fit (robust as well, and keeps the fit O(bins²) at any frame rate).
    rate_bins: int = _ESTIMATOR.get('rate_bins', int)
    # Fit and publish the rate this often (simulated seconds).
    rate_period_s: float = _ESTIMATOR.get('rate_period_s', float)
    # Volume estimator: 'optical_depth' (Beer–Lambert integral over the segmented clot,
    # both views averaged) or 'silhouette' (two-view elliptic disk integration, blind to
    # concave fronts; kept for comparison with the paper's silhouette method).
    method: str = _ESTIMATOR.get('method', str)

    def __post_init__(self) -> None:
        problems = validate_estimator_config(self)
        if problems:
            raise ValueError('; '.join(problems))


ESTIMATOR_METHODS = ('optical_depth', 'silhouette')
_CAMERA.check_all_used()
_ESTIMATOR.check_all_used()


def check_camera_config_file(path: str | Path) -> None:
    """Raise ConfigError naming the first problem of a ``camera.yaml`` (the defaults' rules)."""
    camera, estimator = _load_sections(Path(path))
    for cls, section in ((CameraConfig, camera), (EstimatorConfig, estimator)):
        hints = typing.get_type_hints(cls)
        for f in fields(cls):
            if f.name != 'robot':
                section.get(f.name, hints[f.name])
        section.check_all_used()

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
