"""The offline commands on a real Dask cluster started outside the command.

A ``dask scheduler`` and two ``dask worker`` processes on the loopback, as a user starts
them (README).

Results are bit for bit those of the in-process run, both workers do work, a lost cluster is
one line with the finished points kept, and the study resumes from them.
"""

from collections.abc import Iterator
from contextlib import contextmanager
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


@contextmanager
def _study_process(*args: object, code: str | None = None) -> Iterator[subprocess.Popen[str]]:
    """Run ``clot-ros ARGS`` (or ``python -c CODE ARGS``); killed if the test ends first."""
    command = ([sys.executable, '-c', code] if code else [sys.executable, '-m', 'clot_ros'])
    process = subprocess.Popen([*command, *map(str, args)], env=_env(), cwd=ROOT,
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        yield process
    finally:
        if process.poll() is None:
            process.kill()
        process.communicate()


def _wait_for_points(process: subprocess.Popen[str], points: Path, count: int) -> None:
    """Return once the study has finished COUNT points; fail (the study killed) otherwise."""
    deadline = time.monotonic() + RUN_TIMEOUT_S
    while not (points.exists() and points.read_text().count('\n') >= count):
        if process.poll() is not None or time.monotonic() >= deadline:
            if process.poll() is None:
                process.kill()
            _, err = process.communicate()
            pytest.fail(f'the study ended (status {process.returncode}) or ran past '
                        f'{RUN_TIMEOUT_S:g} s before {count} finished points: {err[-3000:]}')
        time.sleep(0.05)


def _exit_of(process: subprocess.Popen[str]) -> str:
    """Return the study's stderr once it exits; fail (the study killed) if it runs on."""
    try:
        return process.communicate(timeout=RUN_TIMEOUT_S)[1]
    except subprocess.TimeoutExpired:
        process.kill()
        err = process.communicate()[1]
        pytest.fail(f'the study did not exit within {RUN_TIMEOUT_S:g} s: {err[-3000:]}')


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
    points = out / 'points.jsonl'
    with _study_process(*args, '--scheduler', cluster.address) as process:
        _wait_for_points(process, points, 1)
        cluster.scheduler.kill()  # the scheduler gone mid-study, then its workers
        cluster.close()
        err = _exit_of(process)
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
    points = out / 'points.jsonl'
    with _study_process(*args) as process:
        _wait_for_points(process, points, 2)
        process.send_signal(signal.SIGINT)
        err = _exit_of(process)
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


# -- every wait on a cluster is bounded ------------------------------------------------------

SHORT_WAIT_S = 4.0  # the bounds of _parallel, shortened for these tests (60 s and 20 s shipped)


def clot_ros_with_short_waits(*args: object, env: dict[str, str] | None = None
                              ) -> subprocess.CompletedProcess[str]:
    """``clot-ros ARGS`` (its main) with NO_WORKERS_TIMEOUT_S and CONNECT_TIMEOUT_S short."""
    code = ('import sys; from clot_ros.commands import _parallel as p\n'
            f'p.NO_WORKERS_TIMEOUT_S = p.CONNECT_TIMEOUT_S = {SHORT_WAIT_S}\n'
            'from clot_ros.cli import main; raise SystemExit(main(sys.argv[1:]))')
    return subprocess.run([sys.executable, '-c', code, *map(str, args)], capture_output=True,
                          text=True, env=env or _env(), timeout=RUN_TIMEOUT_S, check=False,
                          cwd=ROOT)


def _one_error_line(result: subprocess.CompletedProcess[str]) -> str:
    assert result.returncode == 2, result.stderr[-3000:]
    assert 'Traceback' not in result.stderr, result.stderr[-3000:]
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('clot-ros study: error: '), lines
    return lines[0]


def _scheduler(directory: Path, env: dict[str, str], cwd: Path) -> tuple[
        subprocess.Popen[str], str]:
    scheduler_file = directory / 'scheduler.json'
    process = subprocess.Popen(
        [sys.executable, '-m', 'distributed.cli.dask_scheduler', '--host', '127.0.0.1',
         '--port', '0', '--no-dashboard', '--scheduler-file', str(scheduler_file)],
        env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, text=True, cwd=cwd)
    deadline = time.monotonic() + START_TIMEOUT_S
    while not (scheduler_file.exists() and scheduler_file.read_text().strip()):
        assert time.monotonic() < deadline and process.poll() is None, 'no dask scheduler'
        time.sleep(0.2)
    return process, json.loads(scheduler_file.read_text())['address']


def test_a_cluster_without_workers_or_that_loses_them_all_is_one_line(cluster, tmp_path):
    out = tmp_path / 'study'
    args = ['study', '--vary', 'frequency_hz=30:40:2', '--trials', '2', '--duration-s', '30',
            '--integration', 'full', '--quiet', '-o', out, '--scheduler', cluster.address]
    code = ('import sys; from clot_ros.commands import _parallel as p\n'
            f'p.NO_WORKERS_TIMEOUT_S = {SHORT_WAIT_S}\n'
            'from clot_ros.cli import main; raise SystemExit(main(sys.argv[1:]))')
    points = out / 'points.jsonl'
    with _study_process(*args, code=code) as process:
        _wait_for_points(process, points, 1)
        for worker in cluster.workers:  # every worker gone; the scheduler stays, waiting
            worker.kill()
        err = _exit_of(process)
    assert process.returncode == 2, err
    assert 'Traceback' not in err
    assert len(err.strip().splitlines()) == 1 and 'has no workers (waited 4 s)' in err, err
    assert 'trials finished and kept' in err and 'run the same command again' in err
    assert points.read_text().count('\n') >= 1  # the finished points stay
    # and a cluster that never had one: the same line, the directory holds the study only
    started = time.monotonic()
    empty = clot_ros_with_short_waits('study', '--vary', 'frequency_hz=30', '--duration-s',
                                      '0.2', '-o', tmp_path / 'empty', '--quiet', '--scheduler',
                                      cluster.address)
    assert 'has no workers (waited 4 s); 0 of 1 trials' in _one_error_line(empty)
    assert time.monotonic() - started < 60.0


def test_a_port_that_is_not_a_dask_scheduler_is_one_line(tmp_path):
    import socket
    import threading

    silent, http = socket.socket(), socket.socket()
    accepted: list[socket.socket] = []

    def serve(server: socket.socket, reply: bytes | None) -> None:
        while True:
            try:
                connection, _ = server.accept()
            except OSError:
                return
            accepted.append(connection)
            if reply is not None:
                try:
                    connection.recv(65536)
                    connection.sendall(reply)
                except OSError:
                    pass

    try:
        for server, reply in ((silent, None), (http, b'HTTP/1.1 400 Bad Request\r\n'
                                               b'Content-Length: 11\r\n\r\nbad request')):
            server.bind(('127.0.0.1', 0))
            server.listen(16)
            threading.Thread(target=serve, args=(server, reply), daemon=True).start()
        for server, fragment in ((silent, 'did not answer in 4 s'),
                                 (http, 'does not answer as a Dask scheduler')):
            address = f'tcp://127.0.0.1:{server.getsockname()[1]}'
            started = time.monotonic()
            result = clot_ros_with_short_waits('study', '--vary', 'frequency_hz=30',
                                               '--duration-s', '0.2', '-o', tmp_path / 'o',
                                               '--quiet', '--scheduler', address)
            assert fragment in _one_error_line(result) and address in result.stderr
            assert time.monotonic() - started < 60.0
    finally:
        for s in (silent, http, *accepted):
            s.close()


def test_a_scheduler_that_cannot_import_clot_ros_is_one_line(tmp_path):
    bare = dict(_env(), PYTHONPATH='')  # the scheduler's machine: no clot_ros
    scheduler, address = _scheduler(tmp_path, bare, cwd=tmp_path)
    worker = _dask('worker', address, '--nthreads', '1', '--no-nanny', '--no-dashboard',
                   '--host', '127.0.0.1')
    try:
        result = clot_ros('study', '--vary', 'frequency_hz=30', '--duration-s', '0.2', '-o',
                          tmp_path / 'o', '--quiet', '--scheduler', address)
        line = _one_error_line(result)
        assert f'the Dask scheduler at {address} cannot import clot_ros' in line, line
        assert 'where the scheduler runs' in line
    finally:
        _stop(worker)
        _stop(scheduler)


def test_ctrl_c_while_the_embedded_cluster_starts_is_one_line(tmp_path):
    # from before the cluster exists to its first trials: each a single line, status 130
    for delay_s in (0.5, 1.5, 2.5, 3.0, 3.3, 3.6, 5.0):
        with _study_process('study', '--vary', 'frequency_hz=30:40:2', '--duration-s', '1',
                            '-o', tmp_path / f'c{delay_s}', '--workers', '2',
                            '--quiet') as process:
            time.sleep(delay_s)  # the attack's timing, not a wait for a state
            process.send_signal(signal.SIGINT)
            err = _exit_of(process)
        if process.returncode == 0:
            continue  # finished before the Ctrl-C (a fast machine)
        assert process.returncode == 130, (delay_s, err)
        assert 'Traceback' not in err and 'AssertionError' not in err, (delay_s, err)
        assert len(err.strip().splitlines()) == 1, (delay_s, err)
