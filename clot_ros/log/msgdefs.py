"""Message definitions and type hashes as rosbag2 Jazzy stores them in MCAP schemas.

``full_definition('sensor_msgs/msg/Image')`` is the ``ros2msg`` schema text that rosbag2's
``LocalMessageDefinitionSource::get_full_text`` builds: the root ``.msg`` text verbatim, then
every dependency once, depth first in sorted order per file, each preceded by a newline, a line of
80 ``=`` and ``MSG: <type as written in the field>``. The ``.msg`` files and the RIHS01 hashes
(``<Name>.json``) come from ``<prefix>/share/<pkg>/msg/`` of the installed ROS packages.
"""

import functools
import importlib
import json
import os
from pathlib import Path
import re
import sys

# rosbag2's MSG_FIELD_TYPE_REGEX and PRIMITIVE_TYPES (rosbag2_cpp, jazzy).
_FIELD_TYPE_RE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_PRIMITIVE_TYPES = frozenset((
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
    'int32', 'uint32', 'int64', 'uint64', 'string'))
_DELIMITER = '=' * 80 + '\n'
_MAX_DEPTH = 50


class DefinitionNotFoundError(LookupError):
    """No installed ``.msg`` file for a type."""


def _split_type(type_name: str) -> tuple[str, str, str]:
    parts = type_name.split('/')
    if len(parts) == 2:
        return parts[0], 'msg', parts[1]
    if len(parts) == 3:
        return parts[0], parts[1], parts[2]
    raise ValueError(f'not a ROS type name: {type_name!r} (expected pkg/msg/Name)')


def _prefixes() -> list[Path]:
    env = os.environ.get('AMENT_PREFIX_PATH', '')
    prefixes = [Path(p) for p in env.split(os.pathsep) if p]
    # The PyPI wheels do not set AMENT_PREFIX_PATH; their share/ lives under sys.prefix.
    prefixes.append(Path(sys.prefix))
    return prefixes


@functools.cache
def share_dir(package: str) -> Path:
    """Return the share directory of ``package`` (ament index, then ``sys.prefix``)."""
    for prefix in _prefixes():
        if (prefix / 'share' / 'ament_index' / 'resource_index' / 'packages' / package).exists() \
                or (prefix / 'share' / package).is_dir():
            return prefix / 'share' / package
    raise DefinitionNotFoundError(f'package {package!r} is not installed')


@functools.cache
def _load(type_name: str) -> tuple[str, tuple[str, ...]]:
    package, namespace, name = _split_type(type_name)
    path = share_dir(package) / namespace / f'{name}.msg'
    try:
        text = path.read_text(encoding='utf-8')
    except OSError:
        raise DefinitionNotFoundError(f'no .msg definition for {type_name}') from None
    deps = set()
    for match in _FIELD_TYPE_RE.finditer(text):
        field_type = match.group(1)
        if field_type in _PRIMITIVE_TYPES:
            continue
        deps.add(field_type if '/' in field_type else f'{package}/{field_type}')
    return text, tuple(sorted(deps))


@functools.cache
def full_definition(type_name: str) -> str:
    """Return rosbag2's concatenated ``ros2msg`` definition of ``type_name``."""
    seen: set[str] = set()

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise RecursionError(f'definition of {type_name} nests too deep')
        text, deps = _load(name)
        parts = [text]
        for dep in deps:
            if dep not in seen:
                seen.add(dep)
                parts.append('\n' + _DELIMITER + f'MSG: {dep}\n' + append(dep, depth - 1))
        return ''.join(parts)

    return append(type_name, _MAX_DEPTH)


@functools.cache
def type_hash(type_name: str) -> str:
    """Return the RIHS01 type hash of ``type_name`` from its installed ``.json``, or ``''``."""
    try:
        package, namespace, name = _split_type(type_name)
        path = share_dir(package) / namespace / f'{name}.json'
        data = json.loads(path.read_text(encoding='utf-8'))
    except (OSError, ValueError, DefinitionNotFoundError):
        return ''
    for entry in data.get('type_hashes', []):
        if entry.get('type_name') == f'{package}/{namespace}/{name}':
            return str(entry.get('hash_string', ''))
    return ''


def message_class(type_name: str) -> type:
    """Import the Python class of ``type_name`` (``pkg/msg/Name``); raise LookupError if absent."""
    package, namespace, name = _split_type(type_name)
    try:
        module = importlib.import_module(f'{package}.{namespace}')
        return getattr(module, name)
    except (ImportError, AttributeError):
        raise LookupError(f'message type {type_name} is not installed') from None


def has_header_stamp(type_name: str) -> bool:
    """Whether CDR bytes of ``type_name`` start with a stamp (std_msgs/Header or a Time)."""
    try:
        cls = message_class(type_name)
    except LookupError:
        return False
    # A rosidl-generated class has this class method; the message classes ship no types.
    fields = list(cls.get_fields_and_field_types().values())  # type: ignore[attr-defined]
    return bool(fields) and fields[0] in ('std_msgs/Header', 'builtin_interfaces/Time')
