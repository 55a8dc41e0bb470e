"""Typed, validated configuration of the rig model, loaded from ``config/rig.yaml``.

Every value the model assumes lives in one YAML file (``config/rig.yaml``; docs/model.md gives
each value's source). :func:`load_rig_config` turns it into a tree of frozen dataclasses and
rejects, with a one-line :class:`ConfigError` naming the key, unknown keys, missing keys,
values of the wrong type, non-finite numbers and values out of their range (negative lengths,
for example). Overrides are a nested dict (or dotted keys) applied on top of the file.
"""

from dataclasses import dataclass, field, fields, is_dataclass
import math
import os
from pathlib import Path
import re
import typing
from typing import Any

import yaml

PACKAGE_NAME = 'clot_ros'
CONFIG_FILE_NAME = 'rig.yaml'
_YAML11_FLOAT = re.compile(r'[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+')


class ConfigError(ValueError):
    """A bad configuration value; the message is one line and names the key."""


def _positive(**extra: Any) -> Any:
    return field(metadata={'min': 0.0, 'min_open': True, **extra})


def _non_negative(**extra: Any) -> Any:
    return field(metadata={'min': 0.0, **extra})


def _within(low: float, high: float) -> Any:
    return field(metadata={'min': low, 'max': high})


def _choice(*values: str) -> Any:
    return field(metadata={'choices': values})


def _free() -> Any:
    return field(metadata={})


@dataclass(frozen=True)
class FluidConfig:
    viscosity_pa_s: float = _positive()
    density_kg_per_m3: float = _positive()
    gravity_m_per_s2: float = _non_negative()


@dataclass(frozen=True)
class CatheterConfig:
    inner_diameter_m: float = _positive()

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
    tail_handedness: int = field(metadata={'choices': (-1, 1)})


@dataclass(frozen=True)
class HydrodynamicsConfig:
    tail_coefficients: str = _choice('lighthill', 'gray_hancock')
    tail_quadrature_points: int = field(metadata={'min': 8})
    zeta_x: float = _positive()
    zeta_y: float = _positive()
    zeta_z: float = _positive()
    upsilon_x: float = _positive()
    upsilon_r_theta: float = _positive()
    interaction_angle_rad: float = _within(-math.pi, math.pi)
    minimum_wall_gap_m: float = _positive()
    wall_corrections: bool = _free()


@dataclass(frozen=True)
class WallContactConfig:
    weighting_w: float = _within(0.0, 1.0)
    reference_penetration_m: float = _positive()
    reference_speed_m_per_s: float = _positive()


@dataclass(frozen=True)
class ClotConfig:
    length_m: float = _positive()
    front_x_m: float = _free()
    tensile_strength_pa: float = _positive()
    contact_stiffness_n_per_m: float = _positive()
    damping_chi0: float = _free()
    damping_chi1_s: float = _non_negative()
    removal_sigma: float = _positive()
    removal_eta: float = _within(0.0, 1.0)
    removal_kappa: float = _non_negative()
    quadrant_weights: tuple[float, float, float, float] = _non_negative()
    n_rings: int = field(metadata={'min': 1})
    n_sectors: int = field(metadata={'min': 4})


@dataclass(frozen=True)
class LysisConfig:
    reference_rate_mm3_per_min: float = field(metadata={'max': 0.0})
    reference_dose_iu: float = _positive()
    reference_dose_volume_ml: float = _positive()
    reference_flow_rate_ml_per_h: float = _positive()
    half_saturation_concentration_iu_per_ml: float = _positive()
    half_saturation_flow_rate_ml_per_h: float = _positive()

    @property
    def reference_concentration_iu_per_ml(self) -> float:
        return self.reference_dose_iu / self.reference_dose_volume_ml


@dataclass(frozen=True)
class VariabilityConfig:
    stiffness_cv: float = _non_negative()
    damping_cv: float = _non_negative()
    removal_cv: float = _non_negative()
    lysis_cv: float = _non_negative()
    front_roughness_m: float = _non_negative()


@dataclass(frozen=True)
class SimulationConfig:
    steps_per_revolution: int = field(metadata={'min': 8})
    max_time_step_s: float = _positive()
    front_update_interval_steps: int = field(metadata={'min': 1})
    field_harmonics: int = field(metadata={'min': 1})
    field_cache_tolerance_m: float = _positive()
    initial_gap_m: float = _non_negative()
    removal_rate_time_constant_s: float = _positive()
    step_out_time_constant_s: float = _positive()
    step_out_tolerance: float = _within(0.0, 1.0)


@dataclass(frozen=True)
class ValidationConfig:
    duration_s: float = _positive()
    trials: int = field(metadata={'min': 1})
    seed: int = _free()
    flow_rate_ml_per_h: float = _non_negative()
    sweep_start_hz: float = _positive()
    sweep_stop_hz: float = _positive()
    sweep_step_hz: float = _positive()
    swim_duration_s: float = _positive()
    lysis_duration_s: float = _positive()
    field_tolerance_t: float = _positive()
    step_out_tolerance_hz: float = _positive()
    swim_speed_tolerance_m_per_s: float = _positive()
    removal_tolerance_mm3_per_min: float = _positive()
    peak_tolerance_hz: float = _positive()
    negligible_removal_mm3_per_min: float = _positive()
    lysis_tolerance_mm3_per_min: float = _positive()


@dataclass(frozen=True)
class CalibrationConfig:
    duration_s: float = _positive()
    target_frequencies_hz: tuple[float, ...] = _positive()
    target_removal_mm3_per_min: tuple[float, ...] = field(metadata={'max': 0.0})
    target_step_out_hz: float = _positive()
    target_weights: tuple[float, ...] = _non_negative()
    max_contact_stiffness_n_per_m: float = _positive()
    max_evaluations: int = field(metadata={'min': 1})
    negligible_target_mm3_per_min: float = _non_negative()
    negligible_weight: float = _non_negative()
    peak_weight: float = _non_negative()
    peak_margin_fraction: float = field(metadata={'min': 0.0, 'max': 1.0})
    search_points: int = field(metadata={'min': 0})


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
    validation: ValidationConfig
    calibration: CalibrationConfig

    def replace_values(self, overrides: dict[str, Any]) -> 'RigConfig':
        """Return a copy with ``overrides`` (nested or dotted keys) applied and validated."""
        return _build(RigConfig, _merge(_to_dict(self), _nest(overrides)), '')


def find_config_file(file_name: str) -> Path:
    """Locate a default config file: ``config/`` next to the package source, else the share dir."""
    candidates = [Path(__file__).resolve().parents[2] / 'config' / file_name]
    try:
        from ament_index_python.packages import get_package_share_directory
        share = get_package_share_directory(PACKAGE_NAME)
        candidates.append(Path(share) / 'config' / file_name)
    except Exception:  # noqa: BLE001 - ament index absent or package not installed
        pass
    for path in candidates:
        if path.is_file():
            return path
    raise ConfigError(f'{file_name} not found (looked in '
                      f'{", ".join(str(p) for p in candidates)})')


def default_config_path() -> Path:
    """Locate ``rig.yaml``: next to the package source, else the installed share dir."""
    return find_config_file(CONFIG_FILE_NAME)


def read_yaml_mapping(config_path: Path) -> dict[str, Any]:
    """Read a YAML file whose top level is a mapping; ConfigError (one line) otherwise."""
    try:
        raw = yaml.safe_load(config_path.read_text())
    except OSError as exc:
        raise ConfigError(f'{config_path}: cannot read ({exc.strerror})') from exc
    except yaml.YAMLError as exc:
        raise ConfigError(f'{config_path}: not valid YAML ({str(exc).splitlines()[0]})') from exc
    if not isinstance(raw, dict):
        raise ConfigError(f'{config_path}: top level must be a mapping')
    return raw


def load_rig_config(path: str | os.PathLike[str] | None = None,
                    overrides: dict[str, Any] | None = None) -> RigConfig:
    """Load and validate the rig configuration (default file: ``config/rig.yaml``)."""
    config_path = Path(path) if path is not None else default_config_path()
    raw = read_yaml_mapping(config_path)
    if overrides:
        raw = _merge(raw, _nest(overrides))
    return _build(RigConfig, raw, '')


def _nest(overrides: dict[str, Any]) -> dict[str, Any]:
    nested: dict[str, Any] = {}
    for key, value in overrides.items():
        parts = str(key).split('.')
        node = nested
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        if isinstance(value, dict):
            node[parts[-1]] = _merge(node.get(parts[-1], {}), _nest(value))
        else:
            node[parts[-1]] = value
    return nested


def _merge(base: Any, extra: dict[str, Any]) -> dict[str, Any]:
    merged = dict(base) if isinstance(base, dict) else {}
    for key, value in extra.items():
        if isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = _merge(merged[key], value)
        else:
            merged[key] = value
    return merged


def _to_dict(obj: Any) -> Any:
    if is_dataclass(obj):
        return {f.name: _to_dict(getattr(obj, f.name)) for f in fields(obj)}
    return obj


def _build(cls: type, raw: Any, prefix: str) -> Any:
    if not isinstance(raw, dict):
        raise ConfigError(f'{prefix.rstrip(".") or "config"}: expected a mapping')
    hints = typing.get_type_hints(cls)
    names = {f.name for f in fields(cls)}
    for key in raw:
        if key not in names:
            raise ConfigError(f'{prefix}{key}: unknown key')
    values = {}
    for f in fields(cls):
        key = f'{prefix}{f.name}'
        if f.name not in raw:
            raise ConfigError(f'{key}: missing')
        hint = hints[f.name]
        if is_dataclass(hint):
            values[f.name] = _build(hint, raw[f.name], key + '.')
        else:
            values[f.name] = _convert(hint, raw[f.name], key, f.metadata)
    return cls(**values)


def _convert(hint: Any, value: Any, key: str, meta: Any) -> Any:
    origin = typing.get_origin(hint)
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f'{key}: expected a list, got {value!r}')
        args = typing.get_args(hint)
        if len(args) == 2 and args[1] is Ellipsis:
            items = [_convert(args[0], v, f'{key}[{i}]', meta) for i, v in enumerate(value)]
            if not items:
                raise ConfigError(f'{key}: must not be empty')
            return tuple(items)
        if len(value) != len(args):
            raise ConfigError(f'{key}: expected {len(args)} values, got {len(value)}')
        return tuple(_convert(a, v, f'{key}[{i}]', meta)
                     for i, (a, v) in enumerate(zip(args, value)))
    if hint is bool:
        if not isinstance(value, bool):
            raise ConfigError(f'{key}: expected true or false, got {value!r}')
        return value
    if hint is str:
        if not isinstance(value, str):
            raise ConfigError(f'{key}: expected a string, got {value!r}')
        result: Any = value
    elif hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f'{key}: expected an integer, got {value!r}')
        result = value
    elif hint is float:
        if isinstance(value, str) and _YAML11_FLOAT.fullmatch(value.strip()):
            value = float(value)  # PyYAML reads 1e3 (no exponent sign) as a string
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f'{key}: expected a number, got {value!r}')
        result = float(value)
        if not math.isfinite(result):
            raise ConfigError(f'{key}: must be finite, got {value!r}')
    else:  # pragma: no cover - a programming error in the dataclasses above
        raise TypeError(f'{key}: unsupported type {hint}')
    _check_range(result, key, meta)
    return result


def _check_range(value: Any, key: str, meta: Any) -> None:
    if 'choices' in meta and value not in meta['choices']:
        raise ConfigError(f'{key}: must be one of {list(meta["choices"])}, got {value!r}')
    if 'min' in meta:
        low = meta['min']
        if value < low or (meta.get('min_open') and value == low):
            relation = '>' if meta.get('min_open') else '>='
            raise ConfigError(f'{key}: must be {relation} {low}, got {value!r}')
    if 'max' in meta and value > meta['max']:
        raise ConfigError(f'{key}: must be <= {meta["max"]}, got {value!r}')


__all__ = ['ConfigError', 'RigConfig', 'default_config_path', 'load_rig_config']
