"""Run the installed executables and the ``ros2`` front end as subprocesses, as a user does."""

import os
from pathlib import Path
import shutil
import subprocess
import sys
import time

import pytest

ROOT = Path(__file__).resolve().parents[2]
INSTALL_PREFIX = ROOT / 'install' / 'clot_ros'


def env(domain: int) -> dict[str, str]:
    """Environment of a subprocess: the built package on AMENT_PREFIX_PATH, a private domain."""
    result = dict(os.environ)
    result['ROS_DOMAIN_ID'] = str(domain)
    result['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    result['PYTHONUNBUFFERED'] = '1'
    prefixes = [p for p in result.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    for prefix in (str(Path(sys.prefix)), str(INSTALL_PREFIX)):
        if prefix not in prefixes:
            prefixes.insert(0, prefix)
    result['AMENT_PREFIX_PATH'] = os.pathsep.join(prefixes)
    bin_dir = str(Path(sys.executable).parent)
    result['PATH'] = bin_dir + os.pathsep + result.get('PATH', '')
    return result


def ros2() -> list[str]:
    """Return the ``ros2`` command (the installed wrapper, else the front end module)."""
    found = shutil.which('ros2', path=str(Path(sys.executable).parent)) or shutil.which('ros2')
    return [found] if found else [sys.executable, '-m', 'clot_ros.ros2cli_standin']


def require_built_package() -> None:
    """Fail (not skip) when the colcon build these tests run is missing (make build)."""
    if not (INSTALL_PREFIX / 'lib' / 'clot_ros' / 'sim_node').exists():
        pytest.fail(f'clot_ros is not built into {INSTALL_PREFIX} (run make build)')


def wait_for_text(path: Path, text: str, timeout_s: float, proc=None) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if path.exists() and text in path.read_text(errors='replace'):
            return True
        if proc is not None and proc.poll() is not None:
            return False
        time.sleep(0.05)
    return False


def run(args: list[str], domain: int, timeout_s: float = 60.0,
        cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(args, env=env(domain), capture_output=True, text=True,
                          timeout=timeout_s, cwd=cwd, check=False)


def kill_if_running(*processes: subprocess.Popen) -> None:
    """Clean-up of a test's processes: kill (and reap) every one still running."""
    for proc in processes:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def start_recording_sim_node(out: Path, stderr, domain: int, duration_s: float,
                             timeout_s: float = 240.0) -> tuple[subprocess.Popen, Path]:
    """Start ``sim_node`` at real time recording into ``out``; return it once its log exists.

    The log file is created at the first recorded message: the clock runs by then, and the
    camera's worker process has started (sim_node waits for it before the clock starts).
    stdout is a pipe (the summary line); ``stderr`` an open file.
    """
    proc = subprocess.Popen(
        ros2() + ['run', 'clot_ros', 'sim_node', '--ros-args', '-p', f'duration_s:={duration_s}',
                  '-p', 'real_time_factor:=1.0', '-p', f'output_dir:={out}'],
        env=env(domain), stdout=subprocess.PIPE, stderr=stderr, text=True)
    deadline = time.monotonic() + timeout_s
    while not (out.exists() and list(out.glob('*.mcap'))):
        if time.monotonic() > deadline or proc.poll() is not None:
            kill_if_running(proc)
            pytest.fail(f'sim_node wrote no log into {out} (exit {proc.returncode})')
        time.sleep(0.1)
    return proc, next(out.glob('*.mcap'))
