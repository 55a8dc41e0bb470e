"""The clot-ros sweep / validate / calibrate commands: JSON forms and user errors."""

import json
from pathlib import Path

import pytest
import yaml

from clot_ros.cli import main
from clot_ros.physics import experiments
from clot_ros.physics.calibration import write_values
from clot_ros.physics.config import default_config_path, load_rig_config


def test_sweep_json_form(capsys, tmp_path):
    plot = tmp_path / 'fig9.png'
    code = main(['sweep', '--freqs', '30:35:5', '--duration-s', '0.5', '--trials', '2',
                 '--json', '--plot', str(plot)])
    out, err = capsys.readouterr()
    assert code == 0
    result = json.loads(out)
    assert [p['frequency_hz'] for p in result['points']] == [30.0, 35.0]
    for point in result['points']:
        assert set(point) == {'frequency_hz', 'removal_rate_mm3_per_min', 'removal_rate_sd'}
        assert point['removal_rate_sd'] >= 0.0
    assert 'sweep' in err  # progress bar goes to stderr
    assert plot.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_sweep_command_gives_the_library_sweep(capsys, config):
    # the command sweeps one frequency at a time (to keep finished points on Ctrl-C)
    code = main(['sweep', '--freqs', '30,35', '--duration-s', '0.3', '--trials', '2',
                 '--seed', '3', '--json', '--quiet'])
    assert code == 0
    points = json.loads(capsys.readouterr().out)['points']
    expected = experiments.sweep(config, [30.0, 35.0], 0.3, 2, 3,
                                 config.validation.flow_rate_ml_per_h)
    assert points == [p.as_json() for p in expected]


@pytest.mark.parametrize('args', [
    ['sweep', '--freqs', '40:30:5', '--duration-s', '1'],
    ['sweep', '--freqs', '30', '--duration-s', '1', '--seed', '-1'],
    ['sweep', '--freqs', '30', '--duration-s', '1e5'],
    ['sweep', '--freqs', '20:45:1e-9', '--duration-s', '1'],
    ['sweep', '--freqs', '30', '--duration-s', '1', '--plot', 'fig9.mcap'],
    ['sweep', '--freqs', 'abc', '--duration-s', '1'],
    ['sweep', '--freqs', '30', '--duration-s', '-1'],
])
def test_sweep_rejects_bad_input_in_one_line(capsys, args):
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith('clot-ros sweep: error:')
    assert '\n' not in err


def _short_config(tmp_path: Path) -> Path:
    raw = yaml.safe_load(default_config_path().read_text())
    raw['validation'].update({'duration_s': 0.5, 'trials': 1, 'sweep_start_hz': 30.0,
                              'sweep_stop_hz': 40.0, 'sweep_step_hz': 5.0,
                              'lysis_duration_s': 1.0, 'swim_duration_s': 0.2})
    path = tmp_path / 'rig.yaml'
    path.write_text(yaml.safe_dump(raw))
    return path


def test_validate_json_form(capsys, tmp_path):
    code = main(['validate', '--json', '--quiet', '--config', str(_short_config(tmp_path))])
    assert code == 0
    checks = json.loads(capsys.readouterr().out)['checks']
    names = {c['name'] for c in checks}
    assert {'mean_field_at_robot_t', 'step_out_frequency_hz', 'swimming_speed_35hz_m_per_s',
            'removal_rate_30hz_mm3_per_min', 'removal_rate_35hz_mm3_per_min',
            'removal_rate_40hz_mm3_per_min', 'peak_removal_frequency_hz',
            'removal_at_or_below_20hz_mm3_per_min', 'removal_at_or_above_45hz_mm3_per_min',
            'lysis_rate_mm3_per_min'} <= names
    for check in checks:
        assert set(check) == {'name', 'paper', 'model', 'tolerance', 'ok'}
        assert check['ok'] == (abs(check['model'] - check['paper']) <= check['tolerance'])


def test_calibrate_refits_to_a_labs_targets(capsys, tmp_path):
    targets = tmp_path / 'lab.yaml'
    targets.write_text(yaml.safe_dump({'frequencies_hz': [30.0, 35.0],
                                       'removal_rate_mm3_per_min': [-0.1, -0.5]}))
    output = tmp_path / 'fitted.yaml'
    code = main(['calibrate', '--targets', str(targets), '--duration-s', '0.5',
                 '--max-evaluations', '3', '--json', '--quiet', '--output', str(output)])
    assert code == 0
    report = json.loads(capsys.readouterr().out)
    assert 'hydrodynamics.zeta_x' not in report['values']  # no step-out target given
    fitted = load_rig_config(output)
    assert fitted.clot.removal_kappa == pytest.approx(report['values']['clot.removal_kappa'],
                                                      rel=1e-5)
    assert '# clot front position' in output.read_text()  # comments kept


def test_write_values_replaces_only_the_named_key():
    text = 'clot:\n  a_m: 1.0  # note\n  b_m: 2.0\nother:\n  a_m: 3.0\n'
    new = write_values(text, {'clot.a_m': 5.5})
    assert new == 'clot:\n  a_m: 5.5  # note\n  b_m: 2.0\nother:\n  a_m: 3.0\n'
    with pytest.raises(KeyError):
        write_values(text, {'clot.c_m': 1.0})
