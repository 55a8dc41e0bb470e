"""Typed, validated configuration of the rig model, loaded from ``config/rig.yaml``.

Every value the model assumes lives in one YAML file (``config/rig.yaml``; docs/model.md gives
each value's source); the dataclasses below declare each value's type and range in the
settings schema (:mod:`clot_ros.schema`). :func:`load_rig_config` turns the file into a tree of
frozen dataclasses and rejects, with a one-line :class:`ConfigError` naming the key, unknown
keys, missing keys, values of the wrong type, non-finite numbers and values out of their range
(negative lengths, for example). Overrides are a nested dict (or dotted keys) applied on top
of the file. A file may be an overlay of another (top-level ``extends: rig.yaml``, resolved
relative to it) holding only the keys that differ: ``config/rig_mechanisms.yaml`` selects the
mechanisms model of the clot contact (physics v2, docs/model.md) that way.
"""

from dataclasses import dataclass
import errno
import math
import os
from pathlib import Path
from typing import Any

from clot_ros.schema import (
    ConfigError,
    as_mapping,
    build,
    find_config_file,
    merge,
    nest,
    read_yaml_mapping,
    setting,
)

CONFIG_FILE_NAME = 'rig.yaml'
# top-level key of an overlay file: the base file it is merged over (relative to the overlay)
EXTENDS_KEY = 'extends'


def _positive() -> Any:
    return setting(low=0.0, low_open=True)


def _non_negative() -> Any:
    return setting(low=0.0)


def _within(low: float, high: float) -> Any:
    return setting(low=low, high=high)


def _at_least(low: float) -> Any:
    return setting(low=low)


def _at_most(high: float) -> Any:
    return setting(high=high)


def _choice(*values: Any) -> Any:
    return setting(choices=values)


def _free() -> Any:
    return setting()


@dataclass(frozen=True)
class FluidConfig:
    # a liquid a syringe pump pushes through a catheter: from below water's 1e-3 to far above
    # glycerol's 1.4 Pa·s (1e308 overflowed the hydrodynamics: robot_sim died of a segfault)
    viscosity_pa_s: float = _within(1.0e-4, 1.0e3)
    density_kg_per_m3: float = _positive()
    gravity_m_per_s2: float = _non_negative()


@dataclass(frozen=True)
class CatheterConfig:
    # a catheter segment, 0.1 to 100 mm across (1e-300 m overflowed: OverflowError); it must
    # also hold the robot (RigConfig)
    inner_diameter_m: float = _within(1.0e-4, 0.1)

    @property
    def radius_m(self) -> float:
        return 0.5 * self.inner_diameter_m


@dataclass(frozen=True)
class MagnetsConfig:
    model: str = _choice('cylinder', 'dipole')
    diameter_m: float = _positive()
    length_m: float = _positive()
    pole_face_field_t: float = _positive()
    target_mean_field_t: float = _positive()
    distance_m: float = _positive()  # calibrated: mean |B| at the origin = target


@dataclass(frozen=True)
class RobotConfig:
    head_diameter_m: float = _positive()
    head_length_m: float = _positive()
    head_density_kg_per_m3: float = _positive()
    head_remanence_t: float = _positive()
    neck_length_m: float = _non_negative()
    tail_length_m: float = _positive()
    tail_outer_diameter_m: float = _positive()
    tail_pitch_m: float = _positive()
    tail_wire_diameter_m: float = _positive()
    tail_density_kg_per_m3: float = _positive()
    tail_handedness: int = _choice(-1, 1)


@dataclass(frozen=True)
class HydrodynamicsConfig:
    tail_coefficients: str = _choice('lighthill', 'gray_hancock', 'stokeslet',
                                     'stokeslet_with_head')
    # resolution bounds: 256 converges (docs/model.md); 1e9 points took the memory and never
    # returned
    tail_quadrature_points: int = _within(8, 8192)
    stokeslet_points_per_blob: float = _within(0.25, 16.0)
    stokeslet_blob_factor: float = _positive()
    stokeslet_head_points: int = _within(50, 4800)  # dense O(N²) solve: 600 converges
    stokeslet_surface_blob_fraction: float = _positive()
    zeta_x: float = _positive()
    zeta_y: float = _positive()
    zeta_z: float = _positive()
    upsilon_x: float = _positive()
    upsilon_r_theta: float = _positive()
    interaction_angle_rad: float = _within(-math.pi, math.pi)
    minimum_wall_gap_m: float = _positive()
    wall_corrections: bool = _free()
    head_axial_wall_factor: str = _choice('centred', 'gap')


@dataclass(frozen=True)
class WallContactConfig:
    weighting_w: float = _within(0.0, 1.0)
    reference_penetration_m: float = _positive()
    reference_speed_m_per_s: float = _positive()


@dataclass(frozen=True)
class ClotConfig:
    # the clot-contact model: 'paper' (the tail tip, eqs. 11-16: contact_stiffness ..
    # removal_kappa) or 'mechanisms' (physics v2: contact nodes, fretting wear; young_modulus
    # .. head_contact_nodes); docs/model.md
    contact_model: str = _choice('paper', 'mechanisms')
    length_m: float = _positive()
    front_x_m: float = _free()
    tensile_strength_pa: float = _positive()        # τ (mechanisms: the fretting-wear threshold)
    contact_stiffness_n_per_m: float = _positive()
    damping_chi0: float = _free()
    damping_chi1_s: float = _non_negative()
    removal_sigma: float = _positive()
    removal_eta: float = _within(0.0, 1.0)
    removal_kappa: float = _non_negative()
    quadrant_weights: tuple[float, float, float, float] = _non_negative()
    n_rings: int = _at_least(1)
    n_sectors: int = _at_least(4)
    young_modulus_pa: float = _positive()           # E of the clot (calibrated in its range)
    poisson_ratio: float = _within(0.0, 0.5)
    winkler_factor: float = _positive()             # k' = factor x E* per unit wire length
    retardation_time_s: float = _non_negative()     # Kelvin-Voigt t_r (damper k t_r)
    friction_coefficient: float = _non_negative()   # μ of solid (asperity) contact
    strength_stiffening_ratio: float = _non_negative()  # β = E1/E0: fast strength (1 + β) τ
    strength_relaxation_time_s: float = _positive()     # t_s of the SLS's Maxwell arm
    removal_energy_j_per_m3: float = _positive()    # ε_r: frictional work per worn volume
    surface_roughness_m: float = _positive()        # σ: RMS roughness, mixed lubrication
    friction_slip_speed_m_per_s: float = _positive()  # regularisation of the friction direction
    tail_contact_nodes: int = _at_least(1)          # contact nodes along the helix wire
    head_contact_nodes: int = _at_least(1)          # contact nodes on the head's front face
    rubbing_film_gap_m: float = _non_negative()     # closure: h_eff of the head-clot film (0 off)

    @property
    def reduced_modulus_pa(self) -> float:
        """E* = E / (1 - ν²) (the clot against a rigid wire)."""
        return self.young_modulus_pa / (1.0 - self.poisson_ratio ** 2)


@dataclass(frozen=True)
class LysisConfig:
    reference_rate_mm3_per_min: float = _at_most(0.0)
    reference_dose_iu: float = _positive()
    reference_dose_volume_ml: float = _positive()
    reference_flow_rate_ml_per_h: float = _positive()
    half_saturation_concentration_iu_per_ml: float = _positive()
    half_saturation_flow_rate_ml_per_h: float = _positive()
    # combined therapy: lysis of a front cell that is being rubbed is (1 + γ) times faster
    # (0: rubbing and lysis add, no synergy; > 0 synergy, < 0 antagonism). No data in the
    # paper; a lab fits it with `clot-ros calibrate --targets` (docs/model.md).
    rubbing_synergy: float = _within(-1.0, 100.0)

    @property
    def reference_concentration_iu_per_ml(self) -> float:
        return self.reference_dose_iu / self.reference_dose_volume_ml


@dataclass(frozen=True)
class VariabilityConfig:
    stiffness_cv: float = _non_negative()          # k_bc (paper) or E (mechanisms)
    damping_cv: float = _non_negative()            # χ1 (paper) or t_r, t_s (mechanisms)
    removal_cv: float = _non_negative()            # κ (paper) or 1 / ε_r (mechanisms)
    strength_cv: float = _non_negative()           # τ
    surface_roughness_cv: float = _non_negative()  # σ (mechanisms)
    film_gap_cv: float = _non_negative()           # h_eff of the rubbing film (mechanisms)
    lysis_cv: float = _non_negative()
    front_roughness_m: float = _non_negative()


@dataclass(frozen=True)
class SimulationConfig:
    steps_per_revolution: int = _at_least(8)
    max_time_step_s: float = _positive()
    front_update_interval_steps: int = _at_least(1)
    field_harmonics: int = _at_least(1)
    field_cache_tolerance_m: float = _positive()
    initial_gap_m: float = _non_negative()
    removal_rate_time_constant_s: float = _positive()
    step_out_time_constant_s: float = _positive()
    step_out_tolerance: float = _within(0.0, 1.0)


@dataclass(frozen=True)
class AveragingConfig:
    """The two-timescale integrator of long trials (clot_ros.physics.averaging)."""

    settle_turns: int = _at_least(1)        # full turns to reach the orbit after a jump
    measure_turns: int = _at_least(1)       # full turns the orbit average is taken over
    slip_measure_turns: int = _at_least(1)  # ... while the robot phase-slips (stepped out)
    max_front_step_m: float = _positive()   # largest move of any front cell in one jump
    max_drift_m: float = _positive()        # largest axial move of the robot in one jump
    max_jump_s: float = _positive()         # longest jump
    still_period_s: float = _positive()     # the "turn" of magnets at rest (lysis alone)
    full_start_s: float = _non_negative()   # a trial's first seconds: always full integration


@dataclass(frozen=True)
class ValidationConfig:
    duration_s: float = _positive()
    trials: int = _at_least(1)
    seed: int = _at_least(0)          # calibration clots: seeds seed .. seed + trials - 1
    heldout_seed: int = _at_least(0)  # held-out clots: heldout_seed .. + heldout_trials - 1
    heldout_trials: int = _at_least(24)
    flow_rate_ml_per_h: float = _non_negative()
    sweep_start_hz: float = _positive()
    sweep_stop_hz: float = _positive()
    sweep_step_hz: float = _positive()
    swim_duration_s: float = _positive()
    swim_settle_speed_m_per_s: float = _positive()   # settled: vertical speed over a turn below
    swim_settle_max_s: float = _positive()           # longest settling before the measurement
    lysis_duration_s: float = _positive()
    peak_frequencies_hz: tuple[float, ...] = _positive()  # added to the grid near the peak
    steady_window_s: float = _positive()   # first / last window of a trial (steady rate)
    field_tolerance_t: float = _positive()
    step_out_tolerance_hz: float = _positive()
    swim_speed_tolerance_m_per_s: float = _positive()
    removal_tolerance_mm3_per_min: float = _positive()
    peak_tolerance_hz: float = _positive()
    negligible_removal_mm3_per_min: float = _positive()
    lysis_tolerance_mm3_per_min: float = _positive()
    removal_25hz_tolerance_mm3_per_min: float = _positive()
    removal_ratio_bounds: tuple[float, float] = _positive()   # 30 / 35 and 40 / 35 Hz
    removal_spread_bounds: tuple[float, float] = _positive()  # SD / |mean| at 35 Hz
    lysis_spread_bounds: tuple[float, float] = _positive()    # SD / |mean| of lysis
    steady_rate_tolerance: float = _positive()                # |last / first window - 1|


@dataclass(frozen=True)
class CalibrationConfig:
    duration_s: float = _positive()
    target_frequencies_hz: tuple[float, ...] = _positive()
    target_removal_mm3_per_min: tuple[float, ...] = _at_most(0.0)
    target_step_out_hz: float = _positive()
    target_weights: tuple[float, ...] = _non_negative()
    max_contact_stiffness_n_per_m: float = _positive()
    # mechanisms: physical ranges of the fitted clot coefficients (docs/model.md gives sources)
    young_modulus_bounds_pa: tuple[float, float] = _positive()
    friction_bounds: tuple[float, float] = _positive()
    removal_energy_bounds_j_per_m3: tuple[float, float] = _positive()
    surface_roughness_bounds_m: tuple[float, float] = _positive()
    rubbing_film_gap_bounds_m: tuple[float, float] = _positive()  # h_eff (closure on only)
    max_evaluations: int = _at_least(1)
    negligible_target_mm3_per_min: float = _non_negative()
    negligible_weight: float = _non_negative()
    peak_weight: float = _non_negative()
    peak_margin_fraction: float = _within(0.0, 1.0)
    search_points: int = _at_least(0)


@dataclass(frozen=True)
class RigConfig:
    fluid: FluidConfig
    catheter: CatheterConfig
    magnets: MagnetsConfig
    robot: RobotConfig
    hydrodynamics: HydrodynamicsConfig
    wall_contact: WallContactConfig
    clot: ClotConfig
    lysis: LysisConfig
    variability: VariabilityConfig
    simulation: SimulationConfig
    averaging: AveragingConfig
    validation: ValidationConfig
    calibration: CalibrationConfig

    def __post_init__(self) -> None:
        widest_m = max(self.robot.head_diameter_m, self.robot.tail_outer_diameter_m)
        if widest_m >= self.catheter.inner_diameter_m:
            raise ConfigError(
                f'the robot (widest {widest_m!r} m: robot.head_diameter_m, '
                f'robot.tail_outer_diameter_m) does not fit in catheter.inner_diameter_m = '
                f'{self.catheter.inner_diameter_m!r}')

    def replace_values(self, overrides: dict[str, Any]) -> 'RigConfig':
        """Return a copy with ``overrides`` (nested or dotted keys) applied and validated."""
        return build(RigConfig, merge(as_mapping(self), nest(overrides)))


def default_config_path() -> Path:
    """Locate ``rig.yaml``: next to the package source, else the installed share dir."""
    return find_config_file(CONFIG_FILE_NAME)


def read_config_mapping(config_path: Path) -> dict[str, Any]:
    """Read a rig configuration file, resolving ``extends`` (an overlay) into one mapping.

    A file with a top-level ``extends: BASE.yaml`` (resolved relative to the file) holds only
    the keys that differ from BASE: they are merged over it (BASE may extend another file).
    ConfigError (one line) for a missing or circular base or an ``extends`` that is not a
    file name.
    """
    seen: list[Path] = []
    layers = []
    path = config_path
    while True:
        try:
            resolved = path.resolve()
        except RuntimeError:  # Python 3.11's resolve() on a loop of symbolic links
            raise ConfigError(f'{path}: cannot read ({os.strerror(errno.ELOOP)})') from None
        except OSError as exc:
            raise ConfigError(f'{path}: cannot read ({exc.strerror or exc})') from None
        if resolved in seen:
            raise ConfigError(f'{config_path}: extends: circular ({path} again)')
        seen.append(resolved)
        raw = read_yaml_mapping(path)
        base = raw.pop(EXTENDS_KEY, None)
        layers.append(raw)
        if base is None:
            break
        if not isinstance(base, str) or not base.strip():
            raise ConfigError(f'{path}: {EXTENDS_KEY}: expected the base file name, got {base!r}')
        path = path.parent / base
    merged: dict[str, Any] = {}
    for layer in reversed(layers):
        merged = merge(merged, layer)
    return merged


def load_rig_config(path: str | os.PathLike[str] | None = None,
                    overrides: dict[str, Any] | None = None) -> RigConfig:
    """Load and validate the rig configuration (default file: ``config/rig.yaml``).

    ``path`` may be an overlay (``extends``, :func:`read_config_mapping`), e.g.
    ``config/rig_mechanisms.yaml``.
    """
    config_path = Path(path) if path is not None else default_config_path()
    raw = read_config_mapping(config_path)
    if overrides:
        raw = merge(raw, nest(overrides))
    return build(RigConfig, raw)


__all__ = ['ConfigError', 'RigConfig', 'default_config_path', 'load_rig_config',
           'read_config_mapping']
