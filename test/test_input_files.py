"""Bad input files: special files, huge, not UTF-8, too deep, over-long numbers: one line.

Every file the package reads as input goes through clot_ros.input_files; each attack is tried
on every loader (rig config, overlay base, camera config, protocol, --vary file) and on the
commands a user runs (clot-ros sweep / validate / calibrate / study, sim_node), which must end
in one line naming the file and exit status 2, quickly, without a traceback.
"""

import os
from pathlib import Path
import subprocess
import sys
import time

import pytest

from clot_ros.camera.config import load_camera_config
from clot_ros.input_files import MAX_INPUT_FILE_BYTES, load_json
from clot_ros.physics.config import load_rig_config
from clot_ros.protocol.parse import load_protocol
from clot_ros.schema import ConfigError, read_yaml_mapping

ROOT = Path(__file__).resolve().parents[1]
ENV = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get('PYTHONPATH', ''))


def bad_files(directory: Path) -> dict[str, tuple[Path, str]]:
    """Name -> (a bad input file, a fragment of its one-line error)."""
    fifo = directory / 'fifo.yaml'
    if not fifo.exists():
        os.mkfifo(fifo)
    loop = directory / 'loop.yaml'
    if not loop.is_symlink():
        loop.symlink_to(loop.name)  # a link to itself
    files = {
        'dev_zero': (Path('/dev/zero'), 'not a regular file'),
        'symlink_loop': (loop, 'Too many levels of symbolic links'),
        'fifo': (fifo, 'not a regular file'),
        'directory': (directory, 'is a directory'),
        'missing': (directory / 'absent.yaml', 'absent.yaml'),  # each loader words it
    }
    big = directory / 'big.yaml'
    with open(big, 'w') as f:  # sparse: 200 MB without writing them
        f.truncate(200 * 1024 * 1024)
    files['200_MB'] = (big, f'above the limit of {MAX_INPUT_FILE_BYTES}')
    utf = directory / 'latin1.yaml'
    utf.write_bytes('name: caf\xe9\n'.encode('latin-1'))
    files['invalid_utf8'] = (utf, 'not UTF-8 text (byte 9')
    deep = directory / 'deep.yaml'
    deep.write_text('a: ' + '[' * 5000 + ']' * 5000 + '\n')
    files['deep_nesting'] = (deep, 'nested deeper than 64 levels')
    deep_block = directory / 'deep_block.yaml'
    deep_block.write_text(''.join(' ' * i + f'k{i}:\n' for i in range(200)) + ' ' * 200 + 'v\n')
    files['deep_block_nesting'] = (deep_block, 'nested deeper than 64 levels')
    digits = directory / 'digits.yaml'
    digits.write_text('robot:\n  tail_pitch_m: ' + '7' * 5000 + '\n')
    files['5000_digits'] = (digits, 'a number of more than 100 digits (line 2)')
    return files


@pytest.fixture(scope='module')
def files(tmp_path_factory) -> dict[str, tuple[Path, str]]:
    return bad_files(tmp_path_factory.mktemp('bad_inputs'))


LOADERS = {
    'yaml mapping': read_yaml_mapping,
    'rig config': load_rig_config,
    'camera config': lambda p: load_camera_config(p),
    'protocol': load_protocol,
}


@pytest.mark.parametrize('loader', LOADERS)
def test_every_loader_refuses_each_bad_file_in_one_line(files, loader):
    for name, (path, fragment) in files.items():
        start = time.monotonic()
        with pytest.raises(ConfigError) as info:
            LOADERS[loader](Path(path))
        message = str(info.value)
        assert time.monotonic() - start < 10.0, (loader, name)
        assert '\n' not in message and str(path) in message, (loader, name, message)
        assert fragment in message, (loader, name, message)


def test_an_overlay_whose_base_is_a_bad_file(tmp_path, files):
    for name in ('dev_zero', 'fifo', '5000_digits'):
        path, fragment = files[name]
        overlay = tmp_path / f'overlay_{name}.yaml'
        overlay.write_text(f'extends: {path}\n')
        with pytest.raises(ConfigError) as info:
            load_rig_config(overlay)
        assert fragment in str(info.value) and str(path) in str(info.value), name


def test_json_limits():
    for text, fragment in (('[' * 5000 + ']' * 5000, 'nested deeper'),
                           ('{"a": ' + '1' * 5000 + '}', 'more than 100 digits'),
                           ('{"a": NaN}', 'NaN is not a JSON number')):
        with pytest.raises(ConfigError, match=fragment):
            load_json(text, 'x.json')
    assert load_json('{"a": [1, 2.5, "s"]}', 'x.json') == {'a': [1, 2.5, 's']}


def clot_ros(*args: str, timeout_s: float = 120.0) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, '-m', 'clot_ros', *args], capture_output=True,
                          text=True, env=ENV, timeout=timeout_s, check=False)


def test_the_commands_refuse_each_bad_file_with_one_line_and_exit_2(tmp_path, files):
    commands = {
        'sweep': lambda p: ['sweep', '--config', p, '--freqs', '20:30:10', '--trials', '1',
                            '--duration-s', '1', '--json'],
        'validate': lambda p: ['validate', '--config', p],
        'validate --camera-config': lambda p: ['validate', '--camera-config', p],
        'calibrate': lambda p: ['calibrate', '--config', p],
        'calibrate --targets': lambda p: ['calibrate', '--targets', p],
        'study --config': lambda p: ['study', '--config', p, '--vary', 'frequency_hz=20,30',
                                     '--trials', '1', '--duration-s', '1',
                                     '-o', str(tmp_path / 'study')],
        'study --vary': lambda p: ['study', '--vary', p, '--trials', '1', '--duration-s', '1',
                                   '-o', str(tmp_path / 'study')],
    }
    for command, make in commands.items():
        for name in ('dev_zero', 'fifo', 'symlink_loop', '200_MB', 'invalid_utf8',
                     'deep_nesting', '5000_digits'):
            path, fragment = files[name]
            shown = str(path)
            if command == 'study --vary' and not shown.endswith('.yaml'):
                continue  # --vary takes FILE.yaml (else NAME=SPEC)
            result = clot_ros(*make(shown))
            lines = result.stderr.strip().splitlines()
            assert result.returncode == 2, (command, name, result.stderr[-2000:])
            assert 'Traceback' not in result.stderr, (command, name, result.stderr[-2000:])
            assert len(lines) == 1 and fragment in lines[0] and shown in lines[0], \
                (command, name, lines)
    assert not (tmp_path / 'study').exists()


@pytest.mark.ros
def test_sim_node_refuses_a_bad_rig_config_or_protocol_with_one_line_and_exit_2(tmp_path, files,
                                                                             domain):
    sys.path.insert(0, str(ROOT / 'test' / 'nodes'))
    import node_procs as procs

    procs.require_built_package()
    cases = [('rig_config', 'dev_zero'), ('rig_config', 'fifo'), ('rig_config', '5000_digits'),
             ('rig_config', 'deep_nesting'), ('protocol', 'invalid_utf8'),
             ('protocol', 'dev_zero')]
    for parameter, name in cases:
        path, fragment = files[name]
        start = time.monotonic()
        result = procs.run(procs.ros2() + ['run', 'clot_ros', 'sim_node', '--ros-args', '-p',
                                           f'{parameter}:={path}', '-p', 'duration_s:=1.0',
                                           '-p', f'output_dir:={tmp_path}'],
                           domain, timeout_s=120.0)
        lines = [line for line in result.stderr.strip().splitlines() if line.strip()]
        assert result.returncode == 2, (parameter, name, result.stderr[-3000:])
        assert 'Traceback' not in result.stderr, (parameter, name, result.stderr[-3000:])
        assert len(lines) == 1 and fragment in lines[0] and str(path) in lines[0], \
            (parameter, name, lines)
        assert time.monotonic() - start < 60.0, (parameter, name)
    assert not list(tmp_path.glob('*.mcap'))


def test_control_param_values_within_the_limits(capsys):
    from clot_ros.cli import main

    for value, fragment in (('[' * 5000, 'nested deeper than 64 levels'),
                            ('7' * 5000, 'a number of more than 100 digits')):
        assert main(['control', '--mode', 'seek', '--duration-s', '1', '--param',
                     f'min_frequency_hz={value}']) == 2
        err = capsys.readouterr().err.strip()
        assert '\n' not in err and f'--param min_frequency_hz: {fragment}' in err, err
