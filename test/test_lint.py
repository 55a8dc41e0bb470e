"""Lint the package the ROS way: ruff (ament_flake8 + ament_pep257 rules), mypy, private rclpy.

The checkers come with ``make venv`` (requirements.txt); on a full ROS install without them
(rosdep gives python3-mypy, not ruff) the check that lacks its tool is skipped, saying so.
"""

from pathlib import Path
import re
import shutil
import subprocess
import sys

import pytest

ROOT = Path(__file__).resolve().parents[1]
# rclpy's private attributes that clot_ros uses; only clot_ros/ros/ may name them.
PRIVATE_RCLPY = re.compile(r'\._time_source\b|_parameter_overrides\b|_callback_type\b'
                           r'|\._parameters\b|Node\.executor\.f(get|set)')


def _tool(name: str) -> str:
    found = shutil.which(name, path=str(Path(sys.executable).parent)) or shutil.which(name)
    if found is None:
        pytest.skip(f'{name} is not installed (make venv installs it)')
    return found


def test_ruff_clean():
    result = subprocess.run([_tool('ruff'), 'check', '--no-cache', str(ROOT)],
                            capture_output=True, text=True, check=False)
    assert result.returncode == 0, result.stdout + result.stderr


def test_mypy_clean():
    result = subprocess.run([_tool('mypy'), '--config-file', str(ROOT / 'mypy.ini')],
                            capture_output=True, text=True, check=False, cwd=ROOT)
    assert result.returncode == 0, result.stdout + result.stderr


def test_private_rclpy_api_only_in_the_ros_package():
    offenders = []
    for path in sorted((ROOT / 'clot_ros').rglob('*.py')):
        if path.parent.name == 'ros' and path.parent.parent.name == 'clot_ros':
            continue
        for number, line in enumerate(path.read_text().splitlines(), 1):
            if PRIVATE_RCLPY.search(line):
                offenders.append(f'{path.relative_to(ROOT)}:{number}: {line.strip()}')
    assert not offenders, '\n'.join(offenders)
