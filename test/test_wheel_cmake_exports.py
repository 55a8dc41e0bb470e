"""interfaces/fix_wheel_cmake_exports.py: the wheels' CMake exports name this interpreter."""

from pathlib import Path
import subprocess
import sys
import sysconfig

SCRIPT = Path(__file__).resolve().parents[1] / 'interfaces' / 'fix_wheel_cmake_exports.py'
# As the PyPI ROS wheels ship it (share/std_msgs/cmake/...__rosidl_generator_pyExport.cmake).
EXPORT = """set_target_properties(std_msgs::std_msgs__rosidl_generator_py PROPERTIES
  INTERFACE_INCLUDE_DIRECTORIES "/opt/python/cp311-cp311/include/python3.11;\
/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include"
  INTERFACE_LINK_LIBRARIES "std_msgs::std_msgs__rosidl_typesupport_c"
)
"""


def _run(prefix: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(SCRIPT), str(prefix)], capture_output=True,
                          text=True, timeout=60, check=False)


def test_rewrites_build_machine_paths_once_and_touches_nothing_else(tmp_path):
    cmake = tmp_path / 'share' / 'std_msgs' / 'cmake'
    cmake.mkdir(parents=True)
    export = cmake / 'export_std_msgs__rosidl_generator_pyExport.cmake'
    export.write_text(EXPORT)
    other = cmake / 'std_msgsConfig.cmake'
    other.write_text('# /opt/python/cp311-cp311 in a file that is not an export\n')
    first = _run(tmp_path)
    assert first.returncode == 0, first.stderr
    assert '1 CMake exports' in first.stderr
    paths = sysconfig.get_paths()
    fixed = export.read_text()
    assert '/opt/python' not in fixed
    assert f'"{paths["include"]};{paths["purelib"]}/numpy/_core/include"' in fixed
    assert 'INTERFACE_LINK_LIBRARIES "std_msgs::std_msgs__rosidl_typesupport_c"' in fixed
    assert other.read_text().startswith('# /opt/python')
    second = _run(tmp_path)
    assert (second.returncode, second.stderr, export.read_text()) == (0, '', fixed)


def test_an_unknown_build_machine_path_is_one_error_line(tmp_path):
    cmake = tmp_path / 'share' / 'foo_msgs' / 'cmake'
    cmake.mkdir(parents=True)
    (cmake / 'export_foo_msgsExport.cmake').write_text('"/opt/python/cp311-cp311/bin/x"\n')
    result = _run(tmp_path)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('fix_wheel_cmake_exports: error: ')
    assert 'Traceback' not in result.stderr
