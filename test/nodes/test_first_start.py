"""First start: make build compiles the numba kernels into a cache the installed package uses.

And where a compile still happens at start-up, the node says so in one INFO line.
"""

import json
from pathlib import Path
import subprocess
import sys
import threading
import time

import node_procs as procs
import pytest

from clot_ros.compile_kernels import COMPILE_NOTICE, compile_notice

# Imported from the colcon install (cwd outside the source tree), as `ros2 run` does.
PROBE = """
import json
from pathlib import Path
from clot_ros import compile_kernels
from clot_ros.physics import kernels, reaction
compile_kernels.compile_physics()
stats = {name: (f.stats.cache_path, sum(f.stats.cache_misses.values()),
                sum(f.stats.cache_hits.values()))
         for name, f in (('run_steps', kernels.run_steps),
                         ('reaction', reaction._reaction_about_centre),
                         ('motor_loads', reaction._motor_loads))}
print(json.dumps({'module': kernels.__file__, 'stats': stats}))
"""


@pytest.mark.slow  # needs the colcon install and make build's compile
def test_installed_package_loads_the_kernels_make_build_cached(tmp_path):
    procs.require_built_package()
    result = subprocess.run([sys.executable, '-c', PROBE], cwd=tmp_path, env=procs.env(0),
                            capture_output=True, text=True, timeout=600, check=False)
    assert result.returncode == 0, result.stderr[-3000:]
    report = json.loads(result.stdout.splitlines()[-1])
    for name, (cache_path, misses, hits) in report['stats'].items():
        assert misses == 0 and hits >= 1, (name, cache_path, report['module'])


def test_compile_notice_is_said_once_only_when_slow():
    said: list[str] = []
    lock = threading.Lock()

    def say(text: str) -> None:
        with lock:
            said.append(text)

    with compile_notice(say, after_s=0.2):
        pass  # cached: fast, nothing said
    time.sleep(0.3)
    assert said == []
    with compile_notice(say, after_s=0.1):
        time.sleep(0.4)  # compiling
    time.sleep(0.2)
    assert said == [COMPILE_NOTICE] == ['compiling the physics kernels (first run only)']


@pytest.mark.ros  # needs the colcon install (make build), like the node tests
def test_clot_ros_is_on_path_in_a_sourced_workspace(tmp_path):
    """`source install/setup.bash` puts install/clot_ros/bin on PATH: `clot-ros` runs from it."""
    procs.require_built_package()
    setup = procs.ROOT / 'install' / 'setup.bash'
    venv_bin = Path(sys.executable).parent
    script = (f'source {venv_bin}/activate && source {setup} && command -v clot-ros && '
              f'clot-ros --version')
    env = {'HOME': str(tmp_path), 'PATH': '/usr/bin:/bin'}  # nothing of ours on PATH before
    result = subprocess.run(['bash', '-c', script], cwd=tmp_path, env=env, capture_output=True,
                            text=True, timeout=120, check=False)
    assert result.returncode == 0, result.stderr
    where, version = result.stdout.splitlines()[:2]
    assert where == str(procs.INSTALL_PREFIX / 'bin' / 'clot-ros')
    assert version.startswith('clot-ros ')
    ros2 = procs.run(procs.ros2() + ['run', 'clot_ros', 'clot-ros', '--version'], 0)
    assert ros2.returncode == 0 and ros2.stdout == result.stdout.splitlines()[1] + '\n'
