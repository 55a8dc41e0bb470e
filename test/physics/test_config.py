"""Rig configuration: the default file loads, and bad values are rejected naming the key."""

from pathlib import Path

import pytest
import yaml

from clot_ros.physics.config import default_config_path, load_rig_config
from clot_ros.schema import ConfigError


def test_default_file_loads_into_frozen_config():
    config = load_rig_config()
    assert config.catheter.inner_diameter_m == pytest.approx(4e-3)
    assert config.fluid.viscosity_pa_s == pytest.approx(0.8882)
    with pytest.raises(AttributeError):
        config.fluid.viscosity_pa_s = 1.0  # frozen


def test_overrides_accept_dotted_and_nested_keys():
    config = load_rig_config(overrides={'clot.tensile_strength_pa': 2e3,
                                        'fluid': {'density_kg_per_m3': 1000.0}})
    assert config.clot.tensile_strength_pa == 2e3
    assert config.fluid.density_kg_per_m3 == 1000.0
    assert config.replace_values({'clot.length_m': 5e-3}).clot.length_m == 5e-3


def _write_modified(tmp_path: Path, section: str, key: str, value) -> Path:
    raw = yaml.safe_load(default_config_path().read_text())
    raw[section][key] = value
    path = tmp_path / 'rig.yaml'
    path.write_text(yaml.safe_dump(raw))
    return path


@pytest.mark.parametrize(('section', 'key', 'value', 'fragment'), [
    ('robot', 'tail_length_m', -2.2e-3, 'robot.tail_length_m = -0.0022 is out of range (0, inf]'),
    ('fluid', 'viscosity_pa_s', float('nan'), 'fluid.viscosity_pa_s must be a finite number'),
    ('clot', 'n_rings', 2.5, 'clot.n_rings must be an integer'),
    ('magnets', 'model', 'quadrupole', 'magnets.model must be one of cylinder, dipole'),
    ('wall_contact', 'weighting_w', 1.5, 'wall_contact.weighting_w = 1.5 is out of range [0, 1]'),
    # a resolution that would take the memory and never return (bench/attack_sweep.py)
    ('hydrodynamics', 'tail_quadrature_points', 10**9,
     'hydrodynamics.tail_quadrature_points = 1000000000 is out of range [8, 8192]'),
    # beyond any liquid or catheter: the hydrodynamics overflowed (OverflowError, a segfault)
    ('fluid', 'viscosity_pa_s', 1e308,
     'fluid.viscosity_pa_s = 1e+308 is out of range [0.0001, 1000]'),
    ('catheter', 'inner_diameter_m', 1e-300, 'catheter.inner_diameter_m = 1e-300 is out of range'),
    # narrower than the robot's 1-mm head
    ('catheter', 'inner_diameter_m', 0.8e-3,
     'the robot (widest 0.001 m: robot.head_diameter_m, robot.tail_outer_diameter_m) does '
     'not fit in catheter.inner_diameter_m = 0.0008'),
])
def test_bad_values_are_rejected_with_the_key(tmp_path, section, key, value, fragment):
    path = _write_modified(tmp_path, section, key, value)
    with pytest.raises(ConfigError) as info:
        load_rig_config(path)
    message = str(info.value)
    assert fragment in message
    assert '\n' not in message


def test_unknown_and_missing_keys_are_rejected(tmp_path):
    path = _write_modified(tmp_path, 'clot', 'colour', 'red')
    with pytest.raises(ConfigError, match=r'^clot\.colour: unknown key$'):
        load_rig_config(path)
    raw = yaml.safe_load(default_config_path().read_text())
    del raw['robot']['tail_pitch_m']
    path.write_text(yaml.safe_dump(raw))
    with pytest.raises(ConfigError, match=r'^robot\.tail_pitch_m: missing$'):
        load_rig_config(path)


def test_override_errors_name_the_key():
    with pytest.raises(ConfigError, match='catheter.inner_diameter_m'):
        load_rig_config(overrides={'catheter.inner_diameter_m': 0.0})
    with pytest.raises(ConfigError, match='simulation.nonsense'):
        load_rig_config(overrides={'simulation.nonsense': 1})


def test_an_overlay_holds_only_what_differs_from_its_base(tmp_path):
    base = default_config_path()
    overlay = tmp_path / 'overlay.yaml'
    overlay.write_text(f'extends: {base}\nclot:\n  contact_model: paper\n'
                       '  young_modulus_pa: 4.0e3\n')
    config = load_rig_config(overlay)
    default = load_rig_config()
    assert config.clot.contact_model == 'paper'
    assert config.clot.young_modulus_pa == 4.0e3
    # everything else is the base's, the rest of its section included
    assert config.clot.length_m == default.clot.length_m
    assert config.fluid == default.fluid
    assert config.replace_values({'clot.contact_model': 'mechanisms',
                                  'clot.young_modulus_pa': default.clot.young_modulus_pa}
                                 ) == default


def test_the_shipped_overlays_are_the_paper_model_and_the_closure_off():
    folder = default_config_path().parent
    default = load_rig_config()
    paper = load_rig_config(folder / 'rig_paper.yaml')
    mechanisms = load_rig_config(folder / 'rig_mechanisms.yaml')
    # the default: the mechanisms with the closure on (physics v3); rig_experiment.yaml names it
    assert default.clot.contact_model == 'mechanisms' and default.clot.rubbing_film_gap_m > 0.0
    assert load_rig_config(folder / 'rig_experiment.yaml') == default
    assert paper.clot.contact_model == 'paper'
    assert mechanisms.clot.contact_model == 'mechanisms'
    assert mechanisms.clot.rubbing_film_gap_m == 0.0
    for overlay in (paper, mechanisms):  # one rig: only the clot model and its fit differ
        for section in ('fluid', 'catheter', 'magnets', 'robot', 'hydrodynamics', 'lysis',
                        'validation'):
            assert getattr(overlay, section) == getattr(default, section), section


@pytest.mark.parametrize(('text', 'fragment'), [
    ('extends: rig.yaml\nclot:\n  colour: red\n', 'clot.colour: unknown key'),
    ('extends: no_such_base.yaml\n', 'no_such_base.yaml: cannot read'),
    ('extends: [rig.yaml]\n', 'extends: expected the base file name'),
    ('extends: overlay.yaml\n', 'extends: circular'),
    ('extends: rig.yaml\nclot:\n  contact_model: tip\n',
     'clot.contact_model must be one of paper, mechanisms'),
])
def test_bad_overlays_are_refused_in_one_line(tmp_path, text, fragment):
    (tmp_path / 'rig.yaml').write_text(default_config_path().read_text())
    overlay = tmp_path / 'overlay.yaml'
    overlay.write_text(text)
    with pytest.raises(ConfigError) as info:
        load_rig_config(overlay)
    assert fragment in str(info.value)
    assert '\n' not in str(info.value)
