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
                              'peak_frequencies_hz': [35.0], 'lysis_duration_s': 1.0,
                              'swim_duration_s': 0.2})
    path = tmp_path / 'rig.yaml'
    path.write_text(yaml.safe_dump(raw))
    return path


def test_validate_json_form(capsys, tmp_path):
    code = main(['validate', '--json', '--quiet', '--config', str(_short_config(tmp_path)),
                 '--seed', '50', '--heldout-trials', '2', '--workers', '1'])
    assert code == 0
    result = json.loads(capsys.readouterr().out)
    checks = result['checks']
    names = {c['name'] for c in checks}
    assert {'mean_field_at_robot_t', 'step_out_frequency_hz', 'swimming_speed_35hz_m_per_s',
            'removal_rate_30hz_mm3_per_min', 'removal_rate_35hz_mm3_per_min',
            'removal_rate_40hz_mm3_per_min', 'peak_removal_frequency_hz',
            'removal_at_or_below_20hz_mm3_per_min', 'removal_at_or_above_45hz_mm3_per_min',
            'lysis_rate_mm3_per_min', 'mean_field_at_origin_t'} <= names
    for check in checks:
        assert {'name', 'paper', 'model', 'tolerance', 'ok', 'heldout', 'prediction',
                'source'} <= set(check)
        heldout = check['heldout']
        for column in (check, heldout):
            if column['model'] is None:  # not measurable on these trials: a failed check
                assert not column['ok']
            else:
                assert column['ok'] == (abs(column['model'] - check['paper'])
                                        <= check['tolerance'])
    # 0.5-s trials are shorter than two steady-rate windows: the steady rate is not measured
    steady = next(c for c in checks if c['name'] == 'steady_rate_ratio_35hz')
    assert steady['model'] is None and not steady['ok']
    # 30 and 40 Hz are predictions (never fitted), 35 Hz is Table I's measured mean
    predictions = {c['name'] for c in checks if c['prediction']}
    assert {'removal_rate_30hz_mm3_per_min', 'removal_rate_40hz_mm3_per_min',
            'removal_ratio_30_to_35hz', 'removal_ratio_40_to_35hz'} == predictions
    by_name_ = {c['name']: c for c in checks}
    assert by_name_['removal_rate_35hz_mm3_per_min']['paper'] == -0.56
    assert by_name_['removal_rate_35hz_mm3_per_min']['tolerance'] == 0.27
    assert set(result['volume_ratios']) == {'rubbing_35hz', 'lysis'}
    assert result['duration_s'] == 0.5
    for check in checks:
        if check['clot_independent']:  # computed once, the same in both columns
            assert check['heldout']['model'] == check['model']
    independent = {c['name'] for c in checks if c['clot_independent']}
    assert {'step_out_frequency_hz', 'zero_input_volume_change_mm3'} <= independent
    assert 'removal_rate_35hz_mm3_per_min' not in independent
    assert result['calibration_clots'] == {'first_seed': 0, 'last_seed': 0, 'trials': 1}
    assert result['heldout_clots'] == {'first_seed': 50, 'last_seed': 51, 'trials': 2}
    by_name = {c['name']: c for c in checks}
    # the held-out column is the sweep of the held-out clots, the other that of seed 0
    config = load_rig_config(tmp_path / 'rig.yaml')
    v = config.validation
    (heldout,) = experiments.sweep(config, [35.0], v.duration_s, 2, 50, v.flow_rate_ml_per_h)
    (fitted,) = experiments.sweep(config, [35.0], v.duration_s, 1, 0, v.flow_rate_ml_per_h)
    rubbing = by_name['removal_rate_35hz_mm3_per_min']
    assert rubbing['heldout']['model'] == heldout.removal_rate_mm3_per_min
    assert rubbing['model'] == fitted.removal_rate_mm3_per_min


def test_validate_text_shows_both_columns_and_the_seeds(capsys, tmp_path):
    code = main(['validate', '--config', str(_short_config(tmp_path)), '--seed', '7',
                 '--heldout-trials', '1', '--workers', '1'])
    out, err = capsys.readouterr()
    assert code == 0
    assert 'calibration clots: seed 0, 1 clot; held-out clots: seed 7, 1 clot' in out
    assert 'calibration' in out and 'held-out' in out
    row = next(line for line in out.splitlines() if 'step_out_frequency_hz *' in line)
    assert row.split()[-4] == row.split()[-2]  # clot-independent: the same in both columns
    assert 'held-out clots seed 7' in err and 'validate [' in err  # progress on stderr


@pytest.mark.parametrize('args, message', [
    (['--seed', '3'], 'overlap the calibration clots (seeds 0-5'),
    (['--seed', '0', '--trials', '2'], 'overlap the calibration clots'),
    (['--seed', '8', '--trials', '9'], 'choose a seed of at least 9'),
    (['--heldout-trials', '0'], '--heldout-trials must be >= 1'),
    (['--seed', '-1'], '--seed -1 must be >= 0'),
])
def test_validate_refuses_a_heldout_set_on_calibration_clots_in_one_line(capsys, args,
                                                                          message):
    assert main(['validate', '--quiet', *args]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith('clot-ros validate: error:') and message in err
    assert '\n' not in err


def test_calibrate_names_its_clots_and_never_fits_heldout_ones(capsys, tmp_path):
    raw = yaml.safe_load(default_config_path().read_text())
    raw['validation']['heldout_seed'] = 4
    rig = tmp_path / 'rig.yaml'
    rig.write_text(yaml.safe_dump(raw))
    assert main(['calibrate', '--config', str(rig), '--trials', '5', '--quiet']) == 2
    err = capsys.readouterr().err.strip()
    assert 'seeds 0-4' in err and 'held-out clots (seeds 4-27' in err and '\n' not in err
    targets = tmp_path / 'lab.yaml'
    targets.write_text(yaml.safe_dump({'frequencies_hz': [35.0],
                                       'removal_rate_mm3_per_min': [-0.5]}))
    code = main(['calibrate', '--config', str(rig), '--targets', str(targets), '--trials', '2',
                 '--duration-s', '0.3', '--max-evaluations', '1', '--json', '--quiet',
                 '--workers', '1'])
    assert code == 0
    assert json.loads(capsys.readouterr().out)['seeds'] == [0, 1]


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
    assert fitted.clot.removal_energy_j_per_m3 == pytest.approx(
        report['values']['clot.removal_energy_j_per_m3'], rel=1e-5)
    assert '# calibrated within [1, 10] kPa' in output.read_text()  # comments kept


@pytest.mark.slow  # the step-out fit of zeta_x
def test_calibrate_under_the_mechanisms_fits_their_coefficients_in_their_ranges(capsys,
                                                                               tmp_path):
    overlay = default_config_path().parent / 'rig_mechanisms.yaml'
    targets = tmp_path / 'lab.yaml'
    targets.write_text(yaml.safe_dump({'frequencies_hz': [30.0, 35.0],
                                       'removal_rate_mm3_per_min': [-0.1, -0.5],
                                       'step_out_hz': 67.3}))
    output = tmp_path / 'sub' / 'fitted.yaml'
    output.parent.mkdir()
    code = main(['calibrate', '--config', str(overlay), '--targets', str(targets),
                 '--duration-s', '0.5', '--max-evaluations', '3', '--json', '--quiet',
                 '--output', str(output)])
    assert code == 0
    values = json.loads(capsys.readouterr().out)['values']
    assert 'clot.removal_kappa' not in values and 'clot.front_x_m' not in values
    base = load_rig_config(overlay)
    bounds = {'clot.young_modulus_pa': base.calibration.young_modulus_bounds_pa,
              'clot.friction_coefficient': base.calibration.friction_bounds,
              'clot.surface_roughness_m': base.calibration.surface_roughness_bounds_m,
              'clot.removal_energy_j_per_m3': base.calibration.removal_energy_bounds_j_per_m3}
    for key, (low, high) in bounds.items():
        assert low <= values[key] <= high, key
    # the output is an overlay of the same base, with the fitted keys (zeta_x added to it)
    text = output.read_text()
    assert 'extends: ' in text and '# the closure off' in text
    fitted = load_rig_config(output)
    assert fitted.clot.contact_model == 'mechanisms'
    assert fitted.hydrodynamics.zeta_x == pytest.approx(values['hydrodynamics.zeta_x'],
                                                        rel=1e-5)
    assert fitted.clot.removal_energy_j_per_m3 == pytest.approx(
        values['clot.removal_energy_j_per_m3'], rel=1e-5)
    assert fitted.fluid == base.fluid


def test_write_values_adds_what_an_overlay_lacks_only_when_asked():
    text = 'extends: rig.yaml\nclot:\n  a_m: 1.0  # note\n\nother:\n  b: 2.0\n'
    new = write_values(text, {'clot.c_m': 1.5, 'fluid.d': 3.0}, add_missing=True)
    assert new == ('extends: rig.yaml\nclot:\n  a_m: 1.0  # note\n  c_m: 1.5  # calibrated\n'
                   '\nother:\n  b: 2.0\n\nfluid:\n  d: 3  # calibrated\n')
    with pytest.raises(KeyError):
        write_values(text, {'clot.c_m': 1.0})


def test_write_values_replaces_only_the_named_key():
    text = 'clot:\n  a_m: 1.0  # note\n  b_m: 2.0\nother:\n  a_m: 3.0\n'
    new = write_values(text, {'clot.a_m': 5.5})
    assert new == 'clot:\n  a_m: 5.5  # note\n  b_m: 2.0\nother:\n  a_m: 3.0\n'
    with pytest.raises(KeyError):
        write_values(text, {'clot.c_m': 1.0})
