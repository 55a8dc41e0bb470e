"""Reading the files a user hands the package: bounded, strict, and one line on any failure.

Every file clot_ros reads as input (rig configs and their overlays, the camera config,
protocols, ``--vary`` files, a study's resume files) goes through :func:`read_text`, and YAML or
JSON through :func:`load_yaml` / :func:`load_json`:

- opened only if it is a regular file (not a directory, ``/dev/zero``, a FIFO or a socket: a FIFO
  is opened without blocking, so a missing writer cannot hang the caller);
- at most :data:`MAX_INPUT_FILE_BYTES` (:data:`MAX_RESUME_FILE_BYTES` for a study's resume
  files), checked before and while reading;
- decoded strictly as UTF-8, the error naming the file and the byte offset;
- parsed with at most :data:`MAX_NESTING_DEPTH` levels of nesting and numbers of at most
  :data:`MAX_NUMBER_DIGITS` digits.

Each failure is an :class:`InputFileError` (a ``ConfigError``): one line that names the file.
No rclpy here.
"""

import json
import os
from pathlib import Path
import re
import stat
from typing import Any

import yaml

from clot_ros.schema import ConfigError

# Rig and camera configs, protocols and --vary files are a few KiB; 4 MiB leaves room for a
# long hand-written protocol and still parses in well under a second.
MAX_INPUT_FILE_BYTES = 4 * 1024 * 1024
# A study's points.jsonl grows by one line (~1 KiB) per finished point.
MAX_RESUME_FILE_BYTES = 256 * 1024 * 1024
# Deeper than any config the package defines (4 levels) by far; well below Python's
# recursion limit, which PyYAML's composer and json's decoder would otherwise hit.
MAX_NESTING_DEPTH = 64
# A float64 carries 17 significant digits and an int setting is far below 10**30; Python's own
# limit (4300 digits) raises an error that does not name the file.
MAX_NUMBER_DIGITS = 100

_LONG_NUMBER = re.compile(rf'[-+]?[0-9_]{{{MAX_NUMBER_DIGITS + 1},}}')
_LONG_NUMBER_ANYWHERE = re.compile(rf'[0-9]{{{MAX_NUMBER_DIGITS + 1},}}')


class InputFileError(ConfigError):
    """An input file that cannot be used; the message is one line naming the file."""


def read_bytes(path: str | os.PathLike, limit: int = MAX_INPUT_FILE_BYTES) -> bytes:
    """Return the bytes of ``path`` if it is a regular file of at most ``limit`` bytes."""
    path = Path(path)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, 'O_CLOEXEC', 0))
    except OSError as exc:
        raise InputFileError(f'{path}: cannot read ({exc.strerror})') from None
    try:
        info = os.fstat(fd)
        if stat.S_ISDIR(info.st_mode):
            raise InputFileError(f'{path}: is a directory, not a file')
        if not stat.S_ISREG(info.st_mode):
            raise InputFileError(f'{path}: not a regular file (a device, FIFO or socket)')
        if info.st_size > limit:
            raise InputFileError(f'{path}: {info.st_size} bytes, above the limit of {limit} '
                                 'for an input file')
        chunks = []
        total = 0
        while True:  # the file may grow while it is read
            chunk = os.read(fd, min(1 << 20, limit + 1 - total))
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
            if total > limit:
                raise InputFileError(f'{path}: above the limit of {limit} bytes for an input '
                                     'file')
        return b''.join(chunks)
    except OSError as exc:
        raise InputFileError(f'{path}: cannot read ({exc.strerror})') from None
    finally:
        os.close(fd)


def read_text(path: str | os.PathLike, limit: int = MAX_INPUT_FILE_BYTES) -> str:
    """Return the text of ``path`` (see :func:`read_bytes`), decoded strictly as UTF-8."""
    data = read_bytes(path, limit)
    try:
        return data.decode('utf-8')
    except UnicodeDecodeError as exc:
        raise InputFileError(f'{path}: not UTF-8 text (byte {exc.start}: '
                             f'{data[exc.start:exc.start + 1]!r})') from None


def _check_yaml_events(text: str, source: str) -> None:
    """Reject nesting deeper than MAX_NESTING_DEPTH and over-long numbers, before composing."""
    depth = 0
    try:
        for event in yaml.parse(text, Loader=yaml.SafeLoader):
            if isinstance(event, (yaml.MappingStartEvent, yaml.SequenceStartEvent)):
                depth += 1
                if depth > MAX_NESTING_DEPTH:
                    line = event.start_mark.line + 1 if event.start_mark else '?'
                    raise InputFileError(f'{source}: nested deeper than {MAX_NESTING_DEPTH} '
                                         f'levels (line {line})')
            elif isinstance(event, (yaml.MappingEndEvent, yaml.SequenceEndEvent)):
                depth -= 1
            elif isinstance(event, yaml.ScalarEvent) and event.style is None and \
                    _LONG_NUMBER_ANYWHERE.search(event.value):
                if _LONG_NUMBER.fullmatch(event.value.split('.')[0].split('e')[0]):
                    line = event.start_mark.line + 1 if event.start_mark else '?'
                    raise InputFileError(f'{source}: a number of more than '
                                         f'{MAX_NUMBER_DIGITS} digits (line {line})')
    except yaml.YAMLError as exc:
        raise InputFileError(f'{source}: not valid YAML ({str(exc).splitlines()[0]})') from None


def load_yaml(text: str, source: str) -> Any:
    """Parse YAML ``text`` (from ``source``, named in errors) within the limits above."""
    _check_yaml_events(text, source)
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise InputFileError(f'{source}: not valid YAML ({str(exc).splitlines()[0]})') from None
    except (RecursionError, ValueError, OverflowError) as exc:
        raise InputFileError(f'{source}: cannot be read as YAML ({type(exc).__name__})') \
            from None


def _bounded_int(text: str) -> int:
    if len(text.lstrip('-')) > MAX_NUMBER_DIGITS:
        raise ValueError(f'a number of more than {MAX_NUMBER_DIGITS} digits')
    return int(text)


def load_json(text: str, source: str) -> Any:
    """Parse JSON ``text`` (from ``source``, named in errors) within the limits above.

    ``NaN`` and ``Infinity`` (not JSON) are refused.
    """
    def constant(name: str) -> Any:
        raise ValueError(f'{name} is not a JSON number')

    depth = deepest = 0
    in_string = escaped = False
    brackets = text.count('[') + text.count('{')
    # nesting, outside strings (json's decoder recurses per level)
    for char in text if brackets > MAX_NESTING_DEPTH else '':
        if in_string:
            if escaped:
                escaped = False
            elif char == '\\':
                escaped = True
            elif char == '"':
                in_string = False
        elif char == '"':
            in_string = True
        elif char in '[{':
            depth += 1
            deepest = max(deepest, depth)
        elif char in ']}':
            depth -= 1
    if deepest > MAX_NESTING_DEPTH:
        raise InputFileError(f'{source}: nested deeper than {MAX_NESTING_DEPTH} levels')
    try:
        return json.loads(text, parse_int=_bounded_int, parse_constant=constant)
    except (ValueError, RecursionError) as exc:
        raise InputFileError(f'{source}: not valid JSON ({str(exc).splitlines()[0]})') from None


def read_yaml(path: str | os.PathLike, limit: int = MAX_INPUT_FILE_BYTES) -> Any:
    """Read and parse the YAML file ``path`` (any top level)."""
    return load_yaml(read_text(path, limit), str(path))
