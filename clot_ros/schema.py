"""One schema for every setting of clot_ros: the config files and the nodes' parameters.

A setting is a field of a frozen dataclass declared with :func:`setting`: its type is the
field's annotation, its :class:`Setting` metadata says what it means (description, unit) and
which values it takes (range, choices), and a node parameter's default is the field's default.
The same declaration serves

- the config files (``config/rig.yaml``, ``config/camera.yaml``): :func:`build` turns a YAML
  mapping into the dataclass tree and rejects unknown, missing, mistyped, non-finite and
  out-of-range values with a one-line :class:`ConfigError` naming the key;
- the nodes' ROS parameters: :mod:`clot_ros.ros.parameters` derives each parameter's
  descriptor (range, description, read-only) from the field and checks values with
  :func:`check_value`, the one validator of the package.

Config files are read on demand (:func:`read_yaml_mapping`, :func:`find_config_file`), never
at import. No rclpy here.
"""

from collections.abc import Mapping
from dataclasses import MISSING, Field, dataclass, field, fields, is_dataclass
import math
from pathlib import Path
import re
import typing
from typing import Any, TypeVar

PACKAGE_NAME = 'clot_ros'
T = TypeVar('T')
_SETTING = 'clot_ros.setting'
# PyYAML (YAML 1.1) reads 1e3 (no dot, no exponent sign) as a string.
_YAML11_FLOAT = re.compile(r'[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+')


class ConfigError(ValueError):
    """A bad configuration value; the message is one line and names the key."""


@dataclass(frozen=True)
class Setting:
    """What a setting means and which values it takes (inclusive range unless ``low_open``)."""

    description: str = ''
    unit: str = ''
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    choices: tuple[Any, ...] | None = None
    read_only: bool = False  # a node parameter that cannot change at run time

    def range_text(self) -> str:
        """Return the range as ``[low, high]`` (``(`` when the low end is open)."""
        low = '-inf' if self.low is None else _number(self.low)
        high = 'inf' if self.high is None else _number(self.high)
        return f'{"(" if self.low_open else "["}{low}, {high}]'


def _number(value: float) -> str:
    """Format a range end: integers in full, other numbers short (``%g``)."""
    return str(value) if isinstance(value, int) else f'{value:g}'


def setting(description: str = '', *, default: Any = MISSING, unit: str = '',
            low: float | None = None, high: float | None = None, low_open: bool = False,
            choices: tuple[Any, ...] | None = None, read_only: bool = False) -> Any:
    """Declare a dataclass field as a setting (see the module docstring)."""
    meta = Setting(description, unit, low, high, low_open, choices, read_only)
    return field(default=default, metadata={_SETTING: meta})


def setting_of(f: Field) -> Setting:
    """Return the :class:`Setting` of a dataclass field (an empty one if it has none)."""
    meta = f.metadata.get(_SETTING)
    return meta if isinstance(meta, Setting) else Setting()


def settings_of(cls: type) -> dict[str, tuple[Any, Field, Setting]]:
    """Field name -> (type, field, setting) of a settings dataclass, in declaration order."""
    hints = typing.get_type_hints(cls)
    return {f.name: (hints[f.name], f, setting_of(f)) for f in fields(cls)}


def _type_name(hint: Any) -> str:
    if hint is float:
        return 'a number'
    if hint is int:
        return 'an integer'
    if hint is bool:
        return 'true or false'
    if hint is str:
        return 'a string'
    return 'a list'


def check_value(name: str, hint: Any, value: Any, meta: Setting) -> tuple[Any, str | None]:
    """Check ``value`` against a setting of type ``hint``; return (value, reason).

    ``value`` comes back converted where that loses nothing (an integer for a float, a YAML
    1.1 number string); ``reason`` is None when the value is acceptable, else one line naming
    ``name``.
    """
    origin = typing.get_origin(hint)
    if origin in (tuple, list):
        if not isinstance(value, (list, tuple)):
            return value, f'{name} must be a list, got {value!r}'
        args = typing.get_args(hint)
        if origin is tuple and not (len(args) == 2 and args[1] is Ellipsis):
            if len(value) != len(args):
                return value, f'{name} must have {len(args)} values, got {len(value)}'
            item_hints = list(args)
        else:
            if not value:
                return value, f'{name} must not be empty'
            item_hints = [args[0] if args else Any] * len(value)
        items = []
        for i, (item_hint, item) in enumerate(zip(item_hints, value)):
            item, reason = check_value(f'{name}[{i}]', item_hint, item, meta)
            if reason is not None:
                return value, reason
            items.append(item)
        return (tuple(items) if origin is tuple else items), None
    if hint is bool:
        if not isinstance(value, bool):
            return value, f'{name} must be true or false, got {value!r}'
        return value, None
    if hint is float:
        if isinstance(value, str) and _YAML11_FLOAT.fullmatch(value.strip()):
            value = float(value)
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return value, f'{name} must be a number, got {value!r}'
        value = float(value)
        if not math.isfinite(value):
            return value, f'{name} must be a finite number, got {value!r}'
    elif hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            return value, f'{name} must be an integer, got {value!r}'
    elif hint is str:
        if not isinstance(value, str):
            return value, f'{name} must be a string, got {value!r}'
    if meta.choices is not None and value not in meta.choices:
        return value, (f'{name} must be one of {", ".join(str(c) for c in meta.choices)}, '
                       f'got {value!r}')
    if meta.low is not None or meta.high is not None:
        low = -math.inf if meta.low is None else meta.low
        high = math.inf if meta.high is None else meta.high
        if value < low or value > high or (meta.low_open and value <= low):
            return value, f'{name} = {value!r} is out of range {meta.range_text()}'
    return value, None


def build(cls: type, raw: Any, prefix: str = '', where: str = '') -> Any:
    """Build the settings dataclass ``cls`` (nested ones too) from a mapping; ConfigError else.

    A field without a default must be in ``raw``; a key no field declares is an error (a
    typo). ``where`` (a file name) and ``prefix`` (the dotted path) name the key in messages.
    """
    lead = f'{where}: ' if where else ''
    if not isinstance(raw, Mapping):
        raise ConfigError(f'{lead}{prefix.rstrip(".") or "config"}: expected a mapping')
    declared = settings_of(cls)
    values = {}
    for name, (hint, f, meta) in declared.items():
        key = f'{prefix}{name}'
        if name not in raw:
            if f.default is MISSING and f.default_factory is MISSING:
                raise ConfigError(f'{lead}{key}: missing')
            continue
        if isinstance(hint, type) and is_dataclass(hint):
            values[name] = build(hint, raw[name], key + '.', where)
            continue
        value, reason = check_value(key, hint, raw[name], meta)
        if reason is not None:
            raise ConfigError(lead + reason)
        values[name] = value
    for key in raw:
        if key not in declared:
            raise ConfigError(f'{lead}{prefix}{key}: unknown key')
    return cls(**values)


def from_values(cls: type[T], values: Mapping[str, Any], **extra: Any) -> T:
    """Return the dataclass ``cls`` built from the entries of ``values`` that are its fields."""
    names = {f.name for f in fields(cls)}  # type: ignore[arg-type]
    return cls(**{k: v for k, v in values.items() if k in names}, **extra)


def as_mapping(obj: Any) -> Any:
    """Return a settings dataclass tree as nested dicts (the inverse of :func:`build`)."""
    if is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: as_mapping(getattr(obj, f.name)) for f in fields(obj)}
    return obj


def nest(overrides: Mapping[str, Any]) -> dict[str, Any]:
    """Turn dotted keys (``'clot.length_m': 1``) into nested dicts."""
    nested: dict[str, Any] = {}
    for key, value in overrides.items():
        parts = str(key).split('.')
        node = nested
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        if isinstance(value, Mapping):
            node[parts[-1]] = merge(node.get(parts[-1], {}), nest(value))
        else:
            node[parts[-1]] = value
    return nested


def merge(base: Any, extra: Mapping[str, Any]) -> dict[str, Any]:
    """Return ``base`` with ``extra`` merged in, recursively (mappings of mappings)."""
    merged = dict(base) if isinstance(base, Mapping) else {}
    for key, value in extra.items():
        if isinstance(value, Mapping) and isinstance(merged.get(key), Mapping):
            merged[key] = merge(merged[key], value)
        else:
            merged[key] = value
    return merged


def find_config_file(file_name: str) -> Path:
    """Locate a default config file: ``config/`` next to the package source, else the share dir."""
    candidates = [Path(__file__).resolve().parents[1] / 'config' / file_name]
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


def read_yaml_mapping(config_path: Path) -> dict[str, Any]:
    """Read a YAML file whose top level is a mapping; ConfigError (one line) otherwise.

    The file is read within :mod:`clot_ros.input_files`' limits (a regular file, its size,
    strict UTF-8, nesting depth, number size).
    """
    from clot_ros.input_files import read_yaml
    raw = read_yaml(config_path)
    if not isinstance(raw, dict):
        raise ConfigError(f'{config_path}: top level must be a mapping')
    return raw
