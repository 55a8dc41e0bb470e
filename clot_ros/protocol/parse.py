"""Read and validate a protocol file into typed steps (no rclpy).

A protocol file is YAML::

    name: lysis_streptokinase          # optional (default: the file name without .yaml)
    description: ...                   # optional
    steps:                             # required, at least one step, run in order
      - kind: set_pump                 # set_magnets | set_pump | set_controller
        name: full dose                # optional (default: the kind)
        agent: streptokinase           # the node's runtime parameters
        flow_rate_ml_per_h: 10.0
      - kind: wait                     # wait | wait_volume_ratio | wait_converged
        duration_s: 2400.0

Everything is checked before anything runs; the first problem is one
:class:`~clot_ros.schema.ConfigError` line naming the file, the step (1-based index and name)
and the key: an unknown kind, an unknown key, a missing key, a wrongly typed or out-of-range
value (the ranges of the target node's declared parameters, :mod:`clot_ros.rig.parameters`),
a read-only parameter.
"""

from collections.abc import Callable, Mapping
from dataclasses import dataclass
import math
from pathlib import Path
from typing import Any

from clot_ros.protocol.steps import (
    CONTROLLER_STATE_KEYS,
    CONTROLLER_STATE_REF,
    WAIT_KINDS,
    ControllerStateRef,
    Protocol,
    SetKind,
    SetParameters,
    Step,
    set_kinds,
)
from clot_ros.schema import (
    ConfigError,
    build,
    check_value,
    find_config_file,
    read_yaml_mapping,
    settings_of,
)

PROTOCOLS_DIR = 'protocols'  # under config/: the shipped protocols
TOP_LEVEL_KEYS = ('name', 'description', 'steps')
STEP_KEYS = ('kind', 'name')


def kinds() -> tuple[str, ...]:
    """Every step kind, in the order docs/nodes.md (protocol) lists them."""
    return (*set_kinds(), *WAIT_KINDS)


def find_protocol(name: str | Path) -> Path:
    """Return the protocol file ``name``: a path, or the name of a shipped protocol.

    A bare name (``rubbing_35hz``, with or without ``.yaml``) that is not a file here is looked
    up in the package's ``config/protocols/`` (source tree, else the installed share dir).
    """
    path = Path(name)
    if path.exists() or path.is_symlink():  # a device, FIFO, directory or a link loop too:
        return path  # the reader says what is wrong
    if path.parent == Path('.') and path.name:
        file_name = path.name if path.suffix == '.yaml' else f'{path.name}.yaml'
        try:
            return find_config_file(f'{PROTOCOLS_DIR}/{file_name}')
        except ConfigError:
            pass
    raise ConfigError(f'{path}: no such protocol file (nor a shipped protocol of that name in '
                      f'config/{PROTOCOLS_DIR}/)')


def load_protocol(name: str | Path) -> Protocol:
    """Read and validate a protocol file (:func:`find_protocol`); ConfigError (one line) if bad."""
    path = find_protocol(name)
    return parse_protocol(read_yaml_mapping(path), str(path), default_name=path.stem)


def parse_protocol(raw: Mapping[str, Any], where: str = 'protocol',
                   default_name: str = 'protocol') -> Protocol:
    """Validate the mapping of a protocol file (``where`` names it in messages)."""
    for key in raw:
        if key not in TOP_LEVEL_KEYS:
            raise ConfigError(f'{where}: {key}: unknown key (a protocol has '
                              f'{", ".join(TOP_LEVEL_KEYS)})')
    name = raw.get('name', default_name)
    description = raw.get('description', '')
    for key, value in (('name', name), ('description', description)):
        if not isinstance(value, str):
            raise ConfigError(f'{where}: {key} must be a string, got {value!r}')
    if 'steps' not in raw:
        raise ConfigError(f'{where}: steps: missing')
    raw_steps = raw['steps']
    if not isinstance(raw_steps, list) or not raw_steps:
        raise ConfigError(f'{where}: steps must be a non-empty list of steps')
    steps = tuple(parse_step(index, raw_step, where)
                  for index, raw_step in enumerate(raw_steps, start=1))
    return Protocol(name, description, where, steps)


def parse_step(index: int, raw: Any, where: str = 'protocol') -> Step:
    """Validate step ``index`` (1-based) of a protocol."""
    lead = f'{where}: step {index}'
    if not isinstance(raw, Mapping):
        raise ConfigError(f'{lead}: expected a mapping with a kind, got {raw!r}')
    kind = raw.get('kind')
    name = raw.get('name', kind)
    if name is not None and not isinstance(name, str):
        raise ConfigError(f'{lead}: name must be a string, got {name!r}')
    if name is not None:
        lead = f'{lead} ({name})'
    if kind is None:
        raise ConfigError(f'{lead}: kind: missing (one of {", ".join(kinds())})')
    keys = {k: v for k, v in raw.items() if k not in STEP_KEYS}
    set_kind = set_kinds().get(kind) if isinstance(kind, str) else None
    if set_kind is not None:
        action: Any = _set_parameters(set_kind, kind, keys, lead)
    elif isinstance(kind, str) and kind in WAIT_KINDS:
        action = build(WAIT_KINDS[kind], keys, prefix=f'{lead}: ')
    else:
        raise ConfigError(f'{lead}: kind: unknown kind {kind!r} (one of {", ".join(kinds())})')
    return Step(index, str(name), kind, action)


def _set_parameters(set_kind: SetKind, kind: str, keys: Mapping[str, Any],
                    lead: str) -> SetParameters:
    declared = settings_of(set_kind.parameters)
    runtime = [n for n, (_hint, _field, meta) in declared.items() if not meta.read_only]
    if not keys:
        raise ConfigError(f'{lead}: {kind} needs at least one of {", ".join(runtime)}')
    values: dict[str, Any] = {}
    for key, value in keys.items():
        if key not in declared:
            raise ConfigError(f'{lead}: {key}: unknown key ({kind} sets {", ".join(runtime)} '
                              f'of {set_kind.node})')
        hint, _field, meta = declared[key]
        if meta.read_only:
            raise ConfigError(f'{lead}: {key} is read-only (a start-up parameter of '
                              f'{set_kind.node})')
        if isinstance(value, Mapping) and CONTROLLER_STATE_REF in value:
            values[key] = _reference(key, value, lead)
            continue
        checked, reason = check_value(key, hint, value, meta)
        if reason is not None:
            raise ConfigError(f'{lead}: {reason}')
        values[key] = checked
    return SetParameters(set_kind.node, values, set_kind.parameters)


def _reference(key: str, value: Mapping[str, Any], lead: str) -> ControllerStateRef:
    state_key = value[CONTROLLER_STATE_REF]
    if len(value) != 1 or state_key not in CONTROLLER_STATE_KEYS:
        raise ConfigError(f'{lead}: {key}: {{{CONTROLLER_STATE_REF}: KEY}} takes one KEY of '
                          f'/controller/state ({", ".join(CONTROLLER_STATE_KEYS)}), got '
                          f'{dict(value)!r}')
    return ControllerStateRef(str(state_key))


def resolve(action: SetParameters, state: Mapping[str, str]) -> tuple[dict[str, Any], str | None]:
    """Return the values of ``action`` with references taken from ``state`` (key-values).

    The second item is None when every value is acceptable, else one line naming the key.
    """
    declared = settings_of(action.declarations)
    values: dict[str, Any] = {}
    for key, value in action.values.items():
        if isinstance(value, ControllerStateRef):
            text = state.get(value.key)
            if text is None:
                return values, (f'{key}: no {value.key} on /controller/state yet')
            hint, _field, meta = declared[key]
            try:
                number: Any = float(text) if hint is float else text
            except ValueError:
                return values, f'{key}: {value.key} = {text!r} on /controller/state'
            number, reason = check_value(key, hint, number, meta)
            if reason is not None:
                return values, f'{reason} (/controller/state {value.key})'
            values[key] = number
            continue
        values[key] = value
    return values, None


@dataclass(frozen=True)
class Declared:
    """What a running node declares for one parameter (its descriptor, as plain values).

    ``type_name``: ``bool``, ``integer``, ``double``, ``string`` (or another ROS parameter
    type); empty when the node does not declare the parameter.
    """

    type_name: str
    read_only: bool = False
    low: float | None = None
    high: float | None = None


_TYPE_NAMES = {bool: 'bool', int: 'integer', float: 'double', str: 'string'}


def check_declared(protocol: Protocol, declared: Callable[[str, str], Declared]) -> None:
    """Check every set value against the running nodes' descriptors (``declared(node, key)``).

    Before the protocol runs: the static checks use :mod:`clot_ros.rig.parameters`; this one
    what the running nodes actually declare (the rate_controller's ranges, whatever its
    declarations). :class:`ConfigError` (one line naming the step and the key) otherwise.
    """
    for step in protocol.steps:
        action = step.action
        if not isinstance(action, SetParameters):
            continue
        lead = f'{protocol.path}: {step.label}'
        for key, value in action.values.items():
            found = declared(action.node, key)
            if not found.type_name:
                raise ConfigError(f'{lead}: {key}: /{action.node} has no such parameter')
            if found.read_only:
                raise ConfigError(f'{lead}: {key} is read-only on /{action.node}')
            if isinstance(value, ControllerStateRef):
                continue  # checked when the step runs
            given = _TYPE_NAMES.get(type(value), '')
            if given != found.type_name and not (given == 'integer'
                                                 and found.type_name == 'double'):
                raise ConfigError(f'{lead}: {key} is a {found.type_name} on /{action.node}, '
                                  f'got {value!r}')
            low = -math.inf if found.low is None else found.low
            high = math.inf if found.high is None else found.high
            if isinstance(value, (int, float)) and not isinstance(value, bool) and not (
                    low <= value <= high or math.isclose(value, low)
                    or math.isclose(value, high)):
                raise ConfigError(f'{lead}: {key} = {value!r} is out of range [{low:g}, '
                                  f'{high:g}] of /{action.node}')
