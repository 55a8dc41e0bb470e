"""Point the ROS wheels' CMake exports at this interpreter's include directories.

The PyPI ROS 2 wheels are built in a manylinux container whose Python lives in
``/opt/python/cp311-cp311``; about twenty message packages' exported CMake targets
(``share/<pkg>/cmake/export_<pkg>__rosidl_generator_pyExport.cmake``) still name that
interpreter's ``include/python3.11`` and numpy's ``site-packages/numpy/_core/include``.
CMake refuses an imported target with a missing include directory, so building any
interface package against those wheels (here: ``interfaces/tf2_msgs``) fails until the
paths name the venv's interpreter. This rewrites them in place; it is idempotent (a
patched file holds no build-machine path, so a second run changes nothing) and touches
nothing else. `make build` runs it before building tf2_msgs.

Usage: ``python interfaces/fix_wheel_cmake_exports.py PREFIX`` (the venv).
"""

from __future__ import annotations

from pathlib import Path
import re
import sys
import sysconfig

# The wheels' build-machine interpreter prefix, e.g. /opt/python/cp311-cp311.
BUILD_MACHINE_PREFIX = re.compile(r'/opt/python/cp3\d+-cp3\d+')
EXPORT_GLOB = 'share/*/cmake/*Export*.cmake'


def replacements() -> list[tuple[re.Pattern[str], str]]:
    """Return (build-machine path, this interpreter's) pairs: include dir, site-packages."""
    paths = sysconfig.get_paths()
    prefix = BUILD_MACHINE_PREFIX.pattern
    return [
        (re.compile(prefix + r'/include/python3\.\d+'), paths['include']),
        (re.compile(prefix + r'/lib/python3\.\d+/site-packages'), paths['purelib']),
    ]


def rewrite(text: str) -> str:
    """Return the text with every known build-machine path replaced by this interpreter's."""
    for pattern, local in replacements():
        text = pattern.sub(local.replace('\\', '\\\\'), text)  # a literal replacement
    return text


def fix_prefix(prefix: Path) -> list[Path]:
    """Rewrite the exports under prefix; the files changed (none on a second run)."""
    changed = []
    for path in sorted(prefix.glob(EXPORT_GLOB)):
        text = path.read_text()
        if not BUILD_MACHINE_PREFIX.search(text):
            continue
        fixed = rewrite(text)
        left = BUILD_MACHINE_PREFIX.search(fixed)
        if left:
            raise ValueError(f'{path}: unknown build-machine path near {left.group(0)!r}')
        path.write_text(fixed)
        changed.append(path)
    return changed


def main(argv: list[str]) -> int:
    if len(argv) != 1:
        print('usage: fix_wheel_cmake_exports.py PREFIX', file=sys.stderr)
        return 2
    include = Path(sysconfig.get_paths()['include'])
    if not (include / 'Python.h').is_file():
        print(f'fix_wheel_cmake_exports: error: no Python.h in {include} (install the '
              'Python development headers to build tf2_msgs)', file=sys.stderr)
        return 2
    try:
        changed = fix_prefix(Path(argv[0]))
    except (OSError, ValueError) as error:
        print(f'fix_wheel_cmake_exports: error: {error}', file=sys.stderr)
        return 2
    if changed:
        print(f'fix_wheel_cmake_exports: {len(changed)} CMake exports now name {include}',
              file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
