"""``clot-ros study`` in process: its tables, its refusals, and combined-therapy calibration."""

import csv
import json

import pytest
import yaml

from clot_ros.cli import main
from clot_ros.physics import experiments, model
from clot_ros.physics.config import load_rig_config

FULL_DOSE = 150000.0


def test_study_table_has_one_row_per_point_and_clot(capsys, tmp_path):
    out = tmp_path / 'dose_x_frequency'
    spec = tmp_path / 'vary.yaml'
    spec.write_text(yaml.safe_dump({'lytic_concentration_iu_per_ml': [0, FULL_DOSE]}))
    code = main(['study', '--vary', 'frequency_hz=30:35:5', '--vary', str(spec), '--vary',
                 'clot.tensile_strength_pa=900,1000', '--trials', '2', '--duration-s', '1',
                 '-o', str(out), '--workers', '1', '--quiet'])
    assert code == 0, capsys.readouterr().err
    with (out / 'results.csv').open() as stream:
        rows = list(csv.DictReader(stream))
    assert len(rows) == 2 * 2 * 2 * 2
    assert list(rows[0]) == ['frequency_hz', 'lytic_concentration_iu_per_ml',
                             'clot.tensile_strength_pa', 'seed', 'removal_rate_mm3_per_min',
                             'volume_ratio', 'stepped_out', 'in_contact']
    config = load_rig_config().replace_values({'clot.tensile_strength_pa': 900})
    first = experiments.run_trial(config, 30.0, 1.0, 1, config.validation.flow_rate_ml_per_h,
                                  0.0, integration='averaged')
    match = [r for r in rows if r['frequency_hz'] == '30.0' and r['seed'] == '1'
             and r['clot.tensile_strength_pa'] == '900'
             and float(r['lytic_concentration_iu_per_ml']) == 0.0]
    assert float(match[0]['removal_rate_mm3_per_min']) == first.removal_rate_mm3_per_min
    with (out / 'summary.csv').open() as stream:
        summary = list(csv.DictReader(stream))
    assert len(summary) == 8 and {s['n'] for s in summary} == {'2'}
    pngs = sorted(p.name for p in out.glob('*.png'))
    assert len(pngs) == 3 + 3  # one curve per varied value, a heat map per pair
    # rerun: everything is there, nothing is recomputed, the tables are the same
    before = (out / 'points.jsonl').read_text()
    assert main(['study', '--vary', 'frequency_hz=30:35:5', '--vary', str(spec), '--vary',
                 'clot.tensile_strength_pa=900,1000', '--trials', '2', '--duration-s', '1',
                 '-o', str(out), '--workers', '1']) == 0
    assert '8 points already' in capsys.readouterr().err
    assert (out / 'points.jsonl').read_text() == before


@pytest.mark.parametrize('vary, expected', [
    ('helix.pitch_m=300e-6,600e-6', 'helix.pitch_m: not an input'),
    ('robot.tail_pitch_m=-1e-6', 'robot.tail_pitch_m = -1e-06 is out of range (0, inf]'),
    ('clot.removal_eta=0.5,2', 'clot.removal_eta = 2.0 is out of range [0, 1]'),
    ('frequency_hz=20:500:10', 'frequency_hz = 110 is out of range [-100, 100]'),
    ('flow_rate_ml_per_h=-1', 'flow_rate_ml_per_h = -1 is out of range [0, inf)'),
    ('frequency_hz=45:20:5', 'need START <= STOP and STEP > 0'),
    ('magnets.model=cylinder,cube', 'magnets.model must be one of cylinder, dipole'),
    ('frequency_hz=30,30', 'a value is given twice'),
])
def test_bad_vary_is_one_line_naming_the_key_and_range(capsys, tmp_path, vary, expected):
    assert main(['study', '--vary', vary, '--duration-s', '1', '-o',
                 str(tmp_path / 'out')]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith('clot-ros study: error: ') and '\n' not in err
    assert expected in err
    assert not (tmp_path / 'out').exists()  # refused before anything was written


def test_a_different_study_in_the_same_directory_is_refused(capsys, tmp_path):
    args = ['study', '--vary', 'frequency_hz=30', '--duration-s', '0.2', '-o',
            str(tmp_path / 'out'), '--workers', '1', '--quiet']
    assert main(args) == 0
    assert main([*args[:4], '0.3', *args[5:]]) == 2
    assert 'holds a different study (differs in duration_s)' in capsys.readouterr().err


def test_calibrate_fits_the_synergy_to_combined_therapy_targets(capsys, tmp_path):
    config = load_rig_config()
    flow = config.validation.flow_rate_ml_per_h
    synergic = config.replace_values({'lysis.rubbing_synergy': 3.0})
    measured = experiments.run_trial(synergic, 35.0, 1.0, 0, flow, FULL_DOSE,
                                     clot_sample=model.ClotSample(), integration='full')
    targets = tmp_path / 'lab.yaml'
    targets.write_text(yaml.safe_dump({'combined': [{
        'frequency_hz': 35.0, 'lytic_concentration_iu_per_ml': FULL_DOSE,
        'removal_rate_mm3_per_min': measured.removal_rate_mm3_per_min}]}))
    code = main(['calibrate', '--targets', str(targets), '--duration-s', '1', '--json',
                 '--quiet', '--workers', '1', '--integration', 'full'])
    assert code == 0
    report = json.loads(capsys.readouterr().out)
    assert set(report['values']) == {'lysis.rubbing_synergy'}
    assert report['values']['lysis.rubbing_synergy'] == pytest.approx(3.0, abs=0.05)
    assert report['combined'][0]['model_mm3_per_min'] == pytest.approx(
        measured.removal_rate_mm3_per_min, rel=1e-3)


def test_vary_values_are_numbers_as_typed():
    from clot_ros.commands.study import parse_values

    # YAML would read 300e-6 as a string; a comma list and a YAML list both give numbers
    assert parse_values('robot.tail_pitch_m', '300e-6,428e-6') == [300e-6, 428e-6]
    assert parse_values('robot.tail_pitch_m', ['300e-6', 6e-4]) == [300e-6, 6e-4]
    assert parse_values('magnets.model', 'cylinder,dipole') == ['cylinder', 'dipole']
    assert parse_values('frequency_hz', '20:30:5') == [20.0, 25.0, 30.0]


def test_a_torn_last_line_is_recomputed_and_nothing_else(capsys, tmp_path):
    out = tmp_path / 'out'
    args = ['study', '--vary', 'frequency_hz=30,35,40', '--duration-s', '0.2', '-o', str(out),
            '--workers', '1', '--quiet']
    assert main(args) == 0
    points = out / 'points.jsonl'
    lines = points.read_text().splitlines()
    points.write_text('\n'.join(lines[:2]) + '\n' + lines[2][:25])  # killed while writing
    assert main([*args[:-1]]) == 0
    assert '2 points already' in capsys.readouterr().err
    assert points.read_text().splitlines()[:2] == lines[:2]
    assert (out / 'results.csv').read_text().count('\n') == 1 + 3


def _one_line_error(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert err.startswith('clot-ros study: error: ') and '\n' not in err, err
    assert 'Traceback' not in err
    return err


def test_damaged_resume_files_are_one_line_naming_the_file_and_line(capsys, tmp_path):
    out = tmp_path / 'out'
    args = ['study', '--vary', 'frequency_hz=30,35', '--duration-s', '0.2', '-o', str(out),
            '--workers', '1', '--quiet']
    assert main(args) == 0
    capsys.readouterr()
    points = out / 'points.jsonl'
    good = points.read_text()
    lines = good.splitlines()
    for damaged, fragment in (
            (lines[0][:-1] + 'NaNx\n' + lines[1] + '\n', f'{points} line 1: not valid JSON'),
            ('[1, 2]\n' + lines[1] + '\n', f'{points} line 1: not a finished point'),
            (lines[0] + '\n{"key": "[30.0]", "trials": [{"seed": 0}]}\n',
             f'{points} line 2: not a finished point'),
            (lines[0] + '\n' + '{"a": ' + '1' * 5000 + '}\n', f'{points} line 2: not valid')):
        points.write_text(damaged)
        assert main(args) == 2, damaged
        assert fragment in _one_line_error(capsys)
    points.unlink()
    points.mkdir()
    assert main(args) == 2
    assert f'{points}: is a directory' in _one_line_error(capsys)
    points.rmdir()
    points.write_text(good)
    study = out / 'study.json'
    definition = study.read_text()
    study.write_text('[1, 2, 3]\n')
    assert main(args) == 2
    assert f'{study}: not a JSON object' in _one_line_error(capsys)
    study.write_text('{"vary": ' + '[' * 5000)
    assert main(args) == 2
    assert f'{study}: nested deeper than 64 levels' in _one_line_error(capsys)
    study.write_text(definition)
    assert main(args) == 0  # repaired: resumes with nothing to compute
    assert points.read_text() == good


def test_a_point_with_fewer_trials_than_the_study_is_recomputed(capsys, tmp_path):
    out = tmp_path / 'out'
    args = ['study', '--vary', 'frequency_hz=30,35', '--trials', '3', '--duration-s', '0.2',
            '-o', str(out), '--workers', '1']
    assert main(args) == 0
    points = out / 'points.jsonl'
    lines = points.read_text().splitlines()
    first = json.loads(lines[0])
    first['trials'] = first['trials'][:1]  # 1 of 3 trials: not finished
    points.write_text(json.dumps(first) + '\n' + lines[1] + '\n')
    capsys.readouterr()
    assert main(args) == 0
    assert '1 points already' in capsys.readouterr().err
    with (out / 'results.csv').open() as stream:
        assert len(list(csv.DictReader(stream))) == 2 * 3
    assert sorted(points.read_text().splitlines()[1:]) == sorted(lines)


def test_a_second_study_in_a_directory_in_use_is_refused(capsys, tmp_path):
    import os
    from pathlib import Path
    import subprocess
    import sys

    out = tmp_path / 'out'
    args = ['study', '--vary', 'frequency_hz=20:40:1', '--trials', '4', '--duration-s', '1',
            '-o', str(out), '--workers', '1', '--quiet']
    root = Path(__file__).resolve().parents[2]
    env = dict(os.environ, PYTHONPATH=str(root) + os.pathsep + os.environ.get('PYTHONPATH', ''))
    # the first run: a child that reports once it holds the lock (its progress line)
    first = subprocess.Popen([sys.executable, '-m', 'clot_ros', *args[:-1]], env=env,
                             stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, text=True)
    try:
        assert first.stderr is not None
        line = first.stderr.readline()
        assert line.startswith('study: 21 points x 4 trials'), line
        assert main(args) == 2
        assert 'another study is running in this directory' in _one_line_error(capsys)
        before = (out / 'points.jsonl').read_text() if (out / 'points.jsonl').exists() else ''
        assert first.poll() is None
    finally:
        first.kill()
        first.wait(timeout=60)
        if first.stderr is not None:
            first.stderr.close()
    # the lock went with the process: a rerun continues where the killed run stopped
    resumed = main(['study', '--vary', 'frequency_hz=20:40:1', '--trials', '4',
                    '--duration-s', '1', '-o', str(out), '--workers', '1'])
    assert resumed == 0
    assert (out / 'points.jsonl').read_text().startswith(before)
