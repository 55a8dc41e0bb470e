"""The offline commands on a real Dask cluster started outside the command.

A ``dask scheduler`` and two ``dask worker`` processes on the loopback, as a user starts
them (README).

Results are bit for bit those of the in-process run, both workers do work, a lost cluster is
one line with the finished points kept, and the study resumes from them.
"""

from collections.abc import Iterator
import json
import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import pytest

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]
START_TIMEOUT_S = 120.0  # two worker processes import numpy, numba and the kernels
RUN_TIMEOUT_S = 300.0
# 3 points x 2 clots of 2 s: a few seconds of computing, long enough for both workers
STUDY = ['study', '--vary', 'frequency_hz=30,35,40', '--trials', '2', '--duration-s', '2',
         '--quiet']


def _env() -> dict[str, str]:
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get('PYTHONPATH', ''))
    env.pop('DASK_SCHEDULER_ADDRESS', None)
    return env


def _dask(*args: str) -> subprocess.Popen[str]:
    return subprocess.Popen([sys.executable, '-m', 'distributed.cli.dask_' + args[0],
                             *args[1:]], env=_env(), stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, text=True, cwd=ROOT)


def clot_ros(*args: object, env: dict[str, str] | None = None
             ) -> subprocess.CompletedProcess[str]:
    return subprocess.run([sys.executable, '-m', 'clot_ros', *map(str, args)],
                          capture_output=True, text=True, env=env or _env(),
                          timeout=RUN_TIMEOUT_S, check=False, cwd=ROOT)


def _stop(process: subprocess.Popen[str]) -> None:
    if process.poll() is None:
        process.terminate()
        try:
            process.wait(timeout=30)
        except subprocess.TimeoutExpired:
            process.kill()
            process.wait()


class Cluster:
    """A scheduler on 127.0.0.1 (free port) and two single-threaded workers."""

    def __init__(self, directory: Path) -> None:
        scheduler_file = directory / 'scheduler.json'
        self.scheduler = _dask('scheduler', '--host', '127.0.0.1', '--port', '0',
                               '--no-dashboard', '--scheduler-file', str(scheduler_file))
        self.workers: list[subprocess.Popen[str]] = []
        deadline = time.monotonic() + START_TIMEOUT_S
        while not scheduler_file.exists():
            assert time.monotonic() < deadline, 'dask scheduler did not start'
            assert self.scheduler.poll() is None, 'dask scheduler exited'
            time.sleep(0.2)
        time.sleep(0.2)
        self.address = json.loads(scheduler_file.read_text())['address']
        self.workers = [_dask('worker', self.address, '--nthreads', '1', '--nworkers', '1',
                              '--no-dashboard', '--no-nanny', '--host', '127.0.0.1',
                              '--name', f'w{k}')
                        for k in range(2)]
        while self.executed() is None:
            assert time.monotonic() < deadline, 'dask workers did not connect'
            time.sleep(1.0)

    def executed(self) -> dict[str, int] | None:
        """Tasks each worker has run (None until both are connected)."""
        code = ('import json, sys; from distributed import Client\n'
                f'c = Client({self.address!r}, timeout=30)\n'
                'n = c.run(lambda dask_worker: dask_worker.state.executed_count)\n'
                'print(json.dumps(n) if len(n) == 2 else "null"); c.close()')
        out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                             env=_env(), timeout=120, check=False)
        return json.loads(out.stdout) if out.returncode == 0 and out.stdout.strip() else None

    def close(self) -> None:
        for process in (*self.workers, self.scheduler):
            _stop(process)


@pytest.fixture
def cluster(tmp_path: Path) -> Iterator[Cluster]:
    running = Cluster(tmp_path)
    try:
        yield running
    finally:
        running.close()


def test_study_and_sweep_on_a_cluster_equal_the_in_process_run(cluster, tmp_path):
    local = clot_ros(*STUDY, '-o', tmp_path / 'local', '--workers', '1')
    assert local.returncode == 0, local.stderr
    remote = clot_ros(*STUDY, '-o', tmp_path / 'remote', '--scheduler', cluster.address)
    assert remote.returncode == 0, remote.stderr
    for name in ('results.csv', 'summary.csv'):
        assert (tmp_path / 'remote' / name).read_bytes() == (tmp_path / 'local' / name
                                                                ).read_bytes()
    assert (tmp_path / 'remote' / 'removal_rate_vs_frequency_hz.png').stat().st_size > 0
    counts = cluster.executed()
    assert counts is not None and sum(counts.values()) >= 6
    assert all(n >= 1 for n in counts.values()), counts  # both workers did work
    # the address may come from the environment too (as dask-jobqueue users set it)
    sweep = ['sweep', '--freqs', '30,35', '--duration-s', '1', '--trials', '2', '--json',
             '--quiet']
    in_process = clot_ros(*sweep, '--workers', '1')
    on_cluster = clot_ros(*sweep, env=dict(_env(), DASK_SCHEDULER_ADDRESS=cluster.address))
    assert in_process.returncode == 0 and on_cluster.returncode == 0, on_cluster.stderr
    assert json.loads(on_cluster.stdout) == json.loads(in_process.stdout)


def test_a_lost_cluster_is_one_line_and_the_study_resumes(cluster, tmp_path):
    out = tmp_path / 'study'
    # full integration of 30 s: long enough trials (~0.5 s each) to kill the cluster mid-way
    args = ['study', '--vary', 'frequency_hz=30:40:2', '--trials', '2', '--duration-s', '30',
            '--integration', 'full', '--quiet', '-o', out]
    process = subprocess.Popen([sys.executable, '-m', 'clot_ros', *map(str, args),
                                '--scheduler', cluster.address], env=_env(), cwd=ROOT,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    points = out / 'points.jsonl'
    deadline = time.monotonic() + RUN_TIMEOUT_S
    while not (points.exists() and points.read_text().count('\n') >= 1):
        assert time.monotonic() < deadline and process.poll() is None, process.communicate()
        time.sleep(0.1)
    cluster.scheduler.kill()  # the scheduler gone mid-study, then its workers
    cluster.close()
    _, err = process.communicate(timeout=RUN_TIMEOUT_S)
    assert process.returncode == 2, err
    assert 'Traceback' not in err
    errors = [line for line in err.splitlines() if 'error' in line]
    assert len(errors) == 1 and 'lost the Dask cluster' in errors[0], err
    kept = points.read_text().count('\n')
    assert kept >= 1
    resumed = clot_ros(*args, '--workers', '1')
    assert resumed.returncode == 0, resumed.stderr
    fresh = clot_ros(*args[:-1], tmp_path / 'fresh', '--workers', '1')
    assert fresh.returncode == 0, fresh.stderr
    assert (out / 'results.csv').read_bytes() == (tmp_path / 'fresh' / 'results.csv'
                                                  ).read_bytes()
    # the finished points were read back, not recomputed: one line per point in the store
    assert points.read_text().count('\n') == 6


def test_ctrl_c_keeps_finished_points_and_a_rerun_continues(tmp_path):
    out = tmp_path / 'study'
    args = ['study', '--vary', 'frequency_hz=30:40:2', '--trials', '1', '--duration-s', '3',
            '-o', out, '--workers', '1']
    process = subprocess.Popen([sys.executable, '-m', 'clot_ros', *map(str, args)],
                               env=_env(), cwd=ROOT, stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    points = out / 'points.jsonl'
    deadline = time.monotonic() + RUN_TIMEOUT_S
    while not (points.exists() and points.read_text().count('\n') >= 2):
        assert time.monotonic() < deadline and process.poll() is None, process.communicate()
        time.sleep(0.05)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=RUN_TIMEOUT_S)
    assert process.returncode == 130, err
    assert 'run the same command again to continue' in err
    kept = points.read_text().splitlines()
    assert 2 <= len(kept) < 6
    resumed = clot_ros(*args)
    assert resumed.returncode == 0, resumed.stderr
    assert f'{len(kept)} points already' in resumed.stderr
    assert points.read_text().splitlines()[:len(kept)] == kept  # never recomputed
    rows = (out / 'results.csv').read_text().splitlines()
    assert len(rows) == 1 + 6 and rows[0].startswith('frequency_hz,seed,')
