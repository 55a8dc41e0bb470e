"""The offline commands never lose or clobber results, and bound the work a typo can start.

Real ``python -m clot_ros`` runs where the exit status and stderr matter (issue 11, items 5,
6, 7 and 9); simulated durations are tiny so that every run takes a few seconds.
"""

import errno
import json
import os
from pathlib import Path
import shutil
import signal
import struct
import subprocess
import sys
import time

import pytest
import yaml

from clot_ros.cli import main
from clot_ros.commands import _limits as limits
from clot_ros.commands import _outputs as outputs
from clot_ros.log.mcap_writer import McapWriter
from clot_ros.physics.config import default_config_path, load_rig_config

# About 50 runs of the command line as a process (~2 s each): not in make test-fast.
pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]
PNG = b'\x89PNG\r\n\x1a\n'
# A sweep that would take minutes if it started: refusals must come before any computing.
LONG_SWEEP = ['sweep', '--freqs', '20:45:1', '--duration-s', '30', '--trials', '10']
REFUSAL_S = 20.0  # start-up only (imports), far below LONG_SWEEP's minutes
# A Ctrl-C ends the command within this (the embedded cluster's teardown included): 2.1 s
# beside four CPU-bound processes and a test suite; the interrupted work takes minutes
CTRL_C_STOP_S = 8.0


def _env() -> dict[str, str]:
    return dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get('PYTHONPATH', ''))


def clot_ros(*args, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-m', 'clot_ros', *map(str, args)],
                          capture_output=True, text=True, env=_env(), timeout=120, check=False,
                          cwd=cwd)


def assert_one_error_line(result: subprocess.CompletedProcess, command: str) -> str:
    assert result.returncode == 2, result.stderr
    assert 'Traceback' not in result.stderr
    errors = [line for line in result.stderr.splitlines() if 'error' in line]
    assert len(errors) == 1, result.stderr
    assert errors[0].startswith(f'clot-ros {command}: error: ')
    return errors[0]


def _targets(tmp_path: Path) -> Path:
    path = tmp_path / 'lab.yaml'
    path.write_text(yaml.safe_dump({'frequencies_hz': [30.0, 35.0],
                                    'removal_rate_mm3_per_min': [-0.1, -0.5]}))
    return path


def _calibrate(tmp_path: Path, *extra) -> list:
    return ['calibrate', '--targets', _targets(tmp_path), '--duration-s', '0.3',
            '--max-evaluations', '3', *extra]


def _short_rig(tmp_path: Path) -> Path:
    raw = yaml.safe_load(default_config_path().read_text())
    raw['validation'].update({'duration_s': 0.3, 'trials': 1, 'sweep_start_hz': 30.0,
                              'sweep_stop_hz': 40.0, 'sweep_step_hz': 5.0,
                              'lysis_duration_s': 0.5, 'swim_duration_s': 0.2})
    path = tmp_path / 'rig.yaml'
    path.write_text(yaml.safe_dump(raw))
    return path


def _tiny_log(path: Path) -> Path:
    """Write an MCAP log with a shrinking /clot/volume_mm3 (what report needs, no ROS)."""
    with open(path, 'wb') as stream:
        writer = McapWriter(stream)
        writer.start('ros2', 'test')
        schema = writer.register_schema('std_msgs/msg/Float64', 'ros2msg', b'float64 data')
        channel = writer.register_channel('/clot/volume_mm3', 'cdr', schema)
        for k in range(50):
            t_ns = k * 100_000_000
            writer.add_message(channel, t_ns,
                               b'\x00\x01\x00\x00' + struct.pack('<d', 94.25 - 1e-3 * k), t_ns)
        writer.finish()
    return path


class Running:
    """A ``clot-ros`` subprocess whose stderr is read as it comes (to act on its progress)."""

    def __init__(self, *args) -> None:
        self.process = subprocess.Popen(
            [sys.executable, '-m', 'clot_ros', *map(str, args)], stdout=subprocess.PIPE,
            stderr=subprocess.PIPE, env=_env())
        assert self.process.stderr is not None
        os.set_blocking(self.process.stderr.fileno(), False)
        self.stderr = b''

    def wait_for(self, text: str, timeout: float = 60.0) -> None:
        deadline = time.monotonic() + timeout
        while text.encode() not in self.stderr:
            assert self.process.poll() is None, self.stderr.decode()
            assert time.monotonic() < deadline, self.stderr.decode()
            time.sleep(0.02)
            self.stderr += self.process.stderr.read() or b''

    def finish(self, timeout: float = 60.0) -> tuple[int, str, str]:
        os.set_blocking(self.process.stderr.fileno(), True)
        out, err = self.process.communicate(timeout=timeout)
        return self.process.returncode, out.decode(), (self.stderr + err).decode()

    def kill(self) -> None:
        if self.process.poll() is None:
            self.process.kill()
            self.process.communicate()


# -- item 6 (and 9): outputs checked before any computing; existing files need --force ----

@pytest.mark.parametrize('plot, message', [
    ('/nonexistent/dir/x.png', 'directory /nonexistent/dir does not exist'),
    ('x.mcap', "format 'mcap' is not supported"),
    ('x', 'no file extension'),
    ('existing.png', 'file exists (--force replaces it)'),
    ('folder.png', 'is a directory'),
])
def test_sweep_checks_plot_before_computing(tmp_path, plot, message):
    existing = tmp_path / 'existing.png'
    existing.write_bytes(b'earlier plot')
    (tmp_path / 'folder.png').mkdir()
    start = time.monotonic()
    result = clot_ros(*LONG_SWEEP, '--json', '--plot', plot, cwd=tmp_path)
    line = assert_one_error_line(result, 'sweep')
    assert message in line and '--plot' in line
    assert time.monotonic() - start < REFUSAL_S
    assert 'sweep [' not in result.stderr and result.stdout == ''  # nothing computed
    assert existing.read_bytes() == b'earlier plot'


def test_sweep_force_replaces_plot(tmp_path):
    plot = tmp_path / 'fig9.svg'
    plot.write_text('earlier plot')
    result = clot_ros('sweep', '--freqs', '30,35', '--duration-s', '0.2', '--json', '--quiet',
                      '--plot', plot, '--force')
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)['plot'] == str(plot)
    assert plot.read_text().lstrip().startswith('<?xml')
    assert [p.name for p in tmp_path.iterdir()] == ['fig9.svg']  # no temporary file left


@pytest.mark.parametrize('output, message', [
    ('/nonexistent/dir/out.yaml', 'directory /nonexistent/dir does not exist'),
    ('existing.yaml', 'file exists (--force replaces it)'),
    ('out.png', "format 'png' is not supported"),
])
def test_calibrate_checks_output_before_computing(tmp_path, output, message):
    (tmp_path / 'existing.yaml').write_text('earlier: 1\n')
    start = time.monotonic()
    result = clot_ros(*_calibrate(tmp_path, '--max-evaluations', '5000', '--output', output),
                      cwd=tmp_path)
    line = assert_one_error_line(result, 'calibrate')
    assert message in line and '--output' in line
    assert time.monotonic() - start < REFUSAL_S
    assert 'evaluation' not in result.stderr and result.stdout == ''
    assert (tmp_path / 'existing.yaml').read_text() == 'earlier: 1\n'


def test_calibrate_force_replaces_output(tmp_path):
    output = tmp_path / 'fitted.yaml'
    output.write_text('earlier: 1\n')
    result = clot_ros(*_calibrate(tmp_path, '--json', '--quiet', '--output', output, '--force'))
    assert result.returncode == 0, result.stderr
    values = json.loads(result.stdout)['values']
    fitted = load_rig_config(output)
    assert fitted.clot.removal_energy_j_per_m3 == pytest.approx(
        values['clot.removal_energy_j_per_m3'], rel=1e-5)


def test_report_refuses_empty_and_non_empty_output_directories(tmp_path):
    log = _tiny_log(tmp_path / 'run.mcap')
    line = assert_one_error_line(clot_ros('report', log, '-o', '', cwd=tmp_path), 'report')
    assert "-o ''" in line and 'empty path' in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ['run.mcap']  # nothing written here
    earlier = tmp_path / 'earlier'
    earlier.mkdir()
    (earlier / 'summary.txt').write_text('an earlier report\n')
    line = assert_one_error_line(clot_ros('report', log, '-o', earlier), 'report')
    assert 'directory is not empty' in line and '--force' in line
    assert [p.name for p in earlier.iterdir()] == ['summary.txt']
    result = clot_ros('report', log, '-o', earlier, '--force')
    assert result.returncode == 0, result.stderr
    assert 'removal rate' in (earlier / 'summary.txt').read_text()
    assert (earlier / 'volume_ratio.png').read_bytes()[:8] == PNG
    result = clot_ros('report', log, '-o', tmp_path / 'new' / 'nested')  # created
    assert result.returncode == 0, result.stderr
    assert len(list((tmp_path / 'new' / 'nested').iterdir())) == 5


# -- item 5: a write that fails after computing still delivers the results -----------------

def test_sweep_prints_results_when_the_plot_cannot_be_written(tmp_path):
    folder = tmp_path / 'plots'
    folder.mkdir()
    run = Running('sweep', '--freqs', '20:45:1', '--duration-s', '2', '--json',
                  '--plot', folder / 'fig9.png')
    try:
        run.wait_for('sweep [')
        shutil.rmtree(folder)  # the directory goes away while the sweep computes
        code, out, err = run.finish()
    finally:
        run.kill()
    assert code == 2, err
    result = json.loads(out)
    assert len(result['points']) == 26 and 'plot' not in result
    errors = [line for line in err.splitlines() if 'error' in line]
    assert len(errors) == 1 and 'Traceback' not in err
    assert errors[0].startswith(f'clot-ros sweep: error: cannot write {folder / "fig9.png"}: ')
    assert 'printed above' in errors[0]


def test_calibrate_keeps_the_fit_when_the_output_cannot_be_written(tmp_path):
    folder = tmp_path / 'out'
    folder.mkdir()
    output = folder / 'fitted.yaml'
    run = Running(*_calibrate(tmp_path, '--json', '--output', output))
    try:
        run.wait_for('calibrate: evaluation')
        shutil.rmtree(folder)
        code, out, err = run.finish()
    finally:
        run.kill()
    assert code == 2, err
    report = json.loads(out)  # the fitted values reach stdout
    assert 'clot.removal_energy_j_per_m3' in report['values'] and 'output' not in report
    errors = [line for line in err.splitlines() if 'error' in line]
    assert len(errors) == 1 and 'Traceback' not in err
    assert f'cannot write {output}: ' in errors[0]
    fallback = Path(report['fallback_output'])
    try:
        assert str(fallback) in errors[0]
        fitted = load_rig_config(fallback)
        assert fitted.clot.removal_energy_j_per_m3 == pytest.approx(
            report['values']['clot.removal_energy_j_per_m3'], rel=1e-5)
    finally:
        fallback.unlink()


def test_report_prints_the_summary_when_files_cannot_be_written(tmp_path, capsys,
                                                                monkeypatch):
    log = _tiny_log(tmp_path / 'run.mcap')

    def disk_full(src, dst):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(dst))

    monkeypatch.setattr(outputs.os, 'replace', disk_full)
    assert main(['report', str(log), '-o', str(tmp_path / 'report')]) == 2
    out, err = capsys.readouterr()
    assert 'removal rate     -0.6000 mm3/min' in out  # the summary still reaches stdout
    assert 'report written' not in out
    lines = err.strip().splitlines()
    assert len(lines) == 1
    assert lines[0].startswith('clot-ros report: error: cannot write ')
    assert 'No space left on device (and 4 more); the summary is printed above' in lines[0]
    assert list((tmp_path / 'report').iterdir()) == []  # no temporary files left


def test_failed_atomic_write_keeps_the_existing_file(tmp_path):
    path = tmp_path / 'rig.yaml'
    path.write_text('earlier\n')

    def fail(temporary):
        temporary.write_text('half')
        raise OSError(errno.ENOSPC, 'No space left on device')

    with pytest.raises(OSError):
        outputs.write_atomically(path, fail, force=True)
    assert path.read_text() == 'earlier\n'
    assert [p.name for p in tmp_path.iterdir()] == ['rig.yaml']
    with pytest.raises(FileExistsError):  # appeared while computing, no --force
        outputs.write_text_atomically(path, 'new\n', force=False)
    assert path.read_text() == 'earlier\n'
    outputs.write_text_atomically(path, 'new\n', force=True)
    assert path.read_text() == 'new\n'


# -- items 7 and 9: bounded inputs, seeds, one line before any work -----------------------

@pytest.mark.parametrize('args, option, limit', [
    (['sweep', '--freqs', '20:45:1e-9', '--duration-s', '1'], '--freqs',
     str(limits.MAX_FREQUENCY_POINTS)),
    (['sweep', '--freqs', ','.join(['30'] * 1001), '--duration-s', '1'], '--freqs',
     str(limits.MAX_FREQUENCY_POINTS)),
    (['sweep', '--freqs', '20:45:1e-320', '--duration-s', '1'], '--freqs',
     str(limits.MAX_FREQUENCY_POINTS)),
    (['sweep', '--freqs', '30,500', '--duration-s', '1'], '500 Hz',
     f'{limits.MAX_FREQUENCY_HZ:g} Hz'),
    (['sweep', '--freqs', '30', '--duration-s', '1e9'], '--duration-s 1e+09',
     f'{limits.MAX_DURATION_S:g} s'),
    (['sweep', '--freqs', '30', '--duration-s', '1', '--trials', '1000'], '--trials 1000',
     str(limits.MAX_TRIALS)),
    (['sweep', '--freqs', '20:45:0.05', '--duration-s', '1', '--trials', '20'], '--trials 20',
     str(limits.MAX_SIMULATIONS)),
    (['sweep', '--freqs', '30', '--duration-s', '1', '--seed', '-1'], '--seed -1', '>= 0'),
    (['sweep', '--freqs', '30', '--duration-s', '1', '--seed', str(2 ** 32)],
     f'--seed {2 ** 32}', '2**32'),
    (['sweep', '--freqs', '30', '--duration-s', '1', '--seed', str(2 ** 32 - 1),
      '--trials', '2'], f'--seed {2 ** 32 - 1}', '2**32'),
    (['calibrate', '--duration-s', '1e9'], '--duration-s 1e+09',
     f'{limits.MAX_DURATION_S:g} s'),
    (['calibrate', '--max-evaluations', '1000000'], '--max-evaluations 1000000',
     str(limits.MAX_EVALUATIONS)),
    (['calibrate', '--search', '1000000'], '--search 1000000', str(limits.MAX_SEARCH_POINTS)),
    (['calibrate', '--trials', '1000'], '--trials 1000', str(limits.MAX_TRIALS)),
    (['validate', '--trials', '1000'], '--trials 1000', str(limits.MAX_TRIALS)),
])
def test_unbounded_work_is_refused_in_one_line(args, option, limit):
    start = time.monotonic()
    result = clot_ros(*args)
    line = assert_one_error_line(result, args[0])
    assert option in line and limit in line
    assert len(line) < 200
    assert time.monotonic() - start < REFUSAL_S and result.stdout == ''


def test_seed_at_the_top_of_the_range_runs():
    result = clot_ros('sweep', '--freqs', '30', '--duration-s', '0.1', '--quiet', '--json',
                      '--seed', str(2 ** 32 - 1))
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)['seed'] == 2 ** 32 - 1


def test_limits_allow_the_papers_studies():
    # Fig. 9 (20:45:1, 6 trials of 8 s), the shipped calibration (100 evaluations, 32 starts)
    assert limits.grid_size(20.0, 45.0, 1.0) == 26 <= limits.MAX_FREQUENCY_POINTS
    assert 26 * 6 <= limits.MAX_SIMULATIONS and 6 <= limits.MAX_TRIALS
    assert 8.0 <= limits.MAX_DURATION_S and 45.0 <= limits.MAX_FREQUENCY_HZ
    assert 100 <= limits.MAX_EVALUATIONS and 32 <= limits.MAX_SEARCH_POINTS


# -- item 9: validate reads every configuration file the rig uses --------------------------

@pytest.mark.parametrize('broken, message', [
    ('camera', 'frame_rate_hz'), ('camera_section', 'unknown section'), ('rig', 'rig.yaml')])
def test_validate_refuses_a_broken_config_in_one_line(tmp_path, broken, message):
    rig = _short_rig(tmp_path)
    camera = tmp_path / 'camera.yaml'
    raw = yaml.safe_load((default_config_path().parent / 'camera.yaml').read_text())
    if broken == 'camera':
        raw['camera']['frame_rate_hz'] = -1.0
    elif broken == 'camera_section':
        raw['lens'] = {'focal_length_m': 0.012}
    else:
        rig.write_text(rig.read_text() + 'unknown_section: {}\n')
    camera.write_text(yaml.safe_dump(raw))
    start = time.monotonic()
    result = clot_ros('validate', '--quiet', '--config', rig, '--camera-config', camera)
    line = assert_one_error_line(result, 'validate')
    assert message in line
    assert time.monotonic() - start < REFUSAL_S and result.stdout == ''


def test_validate_missing_camera_config_is_one_line(tmp_path):
    result = clot_ros('validate', '--quiet', '--camera-config', tmp_path / 'nope.yaml')
    assert 'nope.yaml' in assert_one_error_line(result, 'validate')


# -- progress written to a file (CI, a pipe): whole lines, about one per step of the bar ----

def test_progress_to_a_file_is_lines_not_a_redraw_per_trial():
    result = clot_ros('sweep', '--freqs', '20:45:0.25', '--duration-s', '0.5', '--json')
    assert result.returncode == 0, result.stderr
    bars = [line for line in result.stderr.splitlines() if line.startswith('sweep [')]
    assert '\r' not in result.stderr
    assert 2 <= len(bars) <= 32  # 101 trials: a line per bar step (30), not 101
    assert bars[-1].split('] ')[1].startswith('101/101')
    assert len(json.loads(result.stdout)['points']) == 101


# -- item 7: Ctrl-C stops every long loop promptly, without a traceback --------------------

def test_ctrl_c_stops_a_sweep_and_prints_the_finished_points():
    run = Running('sweep', '--freqs', '20:45:0.5', '--duration-s', '4', '--json')
    try:
        run.wait_for('sweep [')
        run.wait_for('/51 ')
        time.sleep(0.3)
        sent = time.monotonic()
        run.process.send_signal(signal.SIGINT)
        code, out, err = run.finish(timeout=3 * CTRL_C_STOP_S)
        elapsed = time.monotonic() - sent
    finally:
        run.kill()
    assert code == 130, err
    assert elapsed < CTRL_C_STOP_S
    assert 'Traceback' not in err
    assert err.strip().splitlines()[-1].startswith('clot-ros sweep: interrupted (')
    result = json.loads(out)  # the finished frequencies are kept
    assert result['interrupted'] is True
    assert 0 < len(result['points']) < 51
    # the finished frequencies, in sweep order (trials run in parallel: not always a prefix)
    finished = [p['frequency_hz'] for p in result['points']]
    assert finished == sorted(finished)
    assert set(finished) <= {20.0 + 0.5 * k for k in range(51)}


def test_a_handled_ctrl_c_does_not_end_the_command_killed_by_sigint(tmp_path):
    """A Ctrl-C in the imports, out of a source string's evaluation, then the command's status.

    CPython remembers that the last string it evaluated (exec of a str, as dataclasses does at
    import) ended in KeyboardInterrupt, and at exit kills itself with SIGINT (status -2) even
    though the interruption was handled: `clot-ros study` ended so after its one line when a
    Ctrl-C came during its start-up (a clean-clone run beside four CPU-bound processes).
    """
    # run as `python -m`, as clot-ros is (python -c exits otherwise); the subcommands are
    # imported first, so no later import evaluates a string before the exit
    (tmp_path / 'interrupted_import.py').write_text(
        'from clot_ros.cli import build_parser, entry\n'
        'build_parser()\n'
        'try:\n'
        "    exec('raise KeyboardInterrupt')  # a Ctrl-C inside an import's exec\n"
        'except KeyboardInterrupt:\n'
        '    pass\n'
        'entry()\n')
    env = _env()
    env['PYTHONPATH'] = f'{tmp_path}{os.pathsep}{env["PYTHONPATH"]}'
    result = subprocess.run([sys.executable, '-m', 'interrupted_import', '--version'],
                            capture_output=True, text=True, env=env, timeout=120, check=False)
    assert result.returncode == 0, (result.returncode, result.stderr)  # not -2: SIGINT
    assert result.stdout.startswith('clot-ros ')


@pytest.mark.parametrize('command', ['calibrate', 'validate'])
def test_ctrl_c_stops_calibrate_and_validate(tmp_path, command):
    if command == 'calibrate':
        run = Running(*_calibrate(tmp_path, '--max-evaluations', '500'))
        started = 'calibrate: evaluation'
    else:
        run = Running('validate', '--config', _short_rig(tmp_path))
        started = 'validate ['
    try:
        run.wait_for(started)
        sent = time.monotonic()
        run.process.send_signal(signal.SIGINT)
        code, _, err = run.finish(timeout=3 * CTRL_C_STOP_S)
        elapsed = time.monotonic() - sent
    finally:
        run.kill()
    assert code == 130, err
    assert elapsed < CTRL_C_STOP_S and 'Traceback' not in err
    assert err.strip().splitlines()[-1].startswith(f'clot-ros {command}: interrupted')
