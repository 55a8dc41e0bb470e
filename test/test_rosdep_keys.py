"""package.xml and requirements.txt name the same dependencies (issue 23, finding 9).

``rosdep install`` installs what package.xml declares; ``make`` installs requirements.txt. Each
requirement is either one of package.xml's rosdep keys (:data:`ROSDEP_KEYS`), brought by one
(:data:`BROUGHT_BY`), pip-only tooling (:data:`PIP_ONLY`: the PyPI ROS wheels, colcon and the
tf2_msgs build), or has no rosdep key: then package.xml says so in a comment with its exact
pip command, and README.md and docs/full_ros.md give the same ``pip install`` line where
``rosdep install`` users look. A new requirement, a changed pin or a dropped key fails here.
"""

from pathlib import Path
import re
import xml.etree.ElementTree as ET

ROOT = Path(__file__).resolve().parents[1]

# requirement (PyPI name, lower case) -> its rosdep key in package.xml
ROSDEP_KEYS = {
    'ros-jazzy-rclpy': 'rclpy',
    'numpy': 'python3-numpy',
    'scipy': 'python3-scipy',
    'numba': 'python3-numba',
    'pyyaml': 'python3-yaml',
    'matplotlib': 'python3-matplotlib',
    'scikit-image': 'python3-skimage',
    'mcap-ros2-support': 'mcap-ros2-support',
    'pytest': 'python3-pytest',
    'pytest-xdist': 'python3-pytest-xdist',
    'hypothesis': 'python3-hypothesis',
    'ros-jazzy-domain-coordinator': 'domain_coordinator',
    'rosbags': 'python3-rosbags-pip',
    'urdf-parser-py': 'urdfdom_py',
    'websockets': 'python3-websockets',
    'ruff': 'python3-ruff-pip',
    'mypy': 'python3-mypy',
    'types-pyyaml': 'python3-types-pyyaml',
}
# requirement -> the requirement whose key brings it (package.xml's comment says so)
BROUGHT_BY = {'mcap': 'mcap-ros2-support', 'zstandard': 'mcap'}
# the message packages of the wheel (std_msgs, geometry_msgs, ...: each its own key)
MESSAGE_KEYS = ('rcl_interfaces', 'builtin_interfaces', 'rosgraph_msgs', 'std_msgs',
                'geometry_msgs', 'sensor_msgs', 'visualization_msgs', 'diagnostic_msgs')
PIP_ONLY = re.compile(r'^(ros-jazzy-(common-interfaces|ament-.*|python-cmake-module|rosidl-.*)'
                      r'|colcon-.*|setuptools)$')


def _requirements() -> dict[str, str]:
    """Return requirements.txt as name (lower case, extras dropped) -> version."""
    pins = {}
    for line in (ROOT / 'requirements.txt').read_text().splitlines():
        line = line.split('#', 1)[0].strip()
        if line:
            name, version = line.split('==')
            pins[re.sub(r'\[.*\]', '', name).lower()] = version
    return pins


def _package_xml() -> tuple[set[str], str]:
    """Return package.xml's dependency keys and its comments' text."""
    text = (ROOT / 'package.xml').read_text()
    root = ET.fromstring(text)
    keys = {e.text.strip() for e in root if e.tag.endswith('depend') and e.text}
    comments = ' '.join(' '.join(c.split()) for c in re.findall(r'<!--(.*?)-->', text, re.S))
    return keys, comments


def _no_key(pins: dict[str, str]) -> dict[str, str]:
    return {name: version for name, version in pins.items()
            if name not in ROSDEP_KEYS and name not in BROUGHT_BY and not PIP_ONLY.match(name)}


def test_every_requirement_has_a_rosdep_key_or_says_why_not():
    pins = _requirements()
    keys, comments = _package_xml()
    for name, key in ROSDEP_KEYS.items():
        assert name in pins, f'{name} is no longer in requirements.txt: drop {key} here'
        assert key in keys, f'package.xml does not declare {key} (requirements.txt: {name})'
    for name, via in BROUGHT_BY.items():
        assert name in pins and via in pins, (name, via)
        assert re.search(rf'\b{via}\b brings \b{name}\b', comments), \
            f'package.xml does not say that {via} brings {name}'
    assert set(MESSAGE_KEYS) <= keys
    missing = _no_key(pins)
    assert missing, 'every requirement has a rosdep key: drop the no-key paragraphs'
    for name, version in missing.items():
        assert f'{name}=={version}' in comments, \
            f"requirements.txt pins {name}=={version}; package.xml's comment on it (no " \
            f'rosdep key, how to install it) does not say {name}=={version}'
        assert 'no rosdep key' in comments or 'has no key' in comments


def test_the_full_ros_instructions_install_what_rosdep_cannot():
    command = 'pip install ' + ' '.join(f'{n}=={v}' for n, v in _no_key(_requirements()).items())
    for page in ('README.md', 'docs/full_ros.md'):
        assert command in (ROOT / page).read_text(), f'{page} lacks `{command}`'
