"""Protocol files: every shipped one parses; each kind of bad file is one line.

The line names the step and the key; set values are checked with the ranges of the target
node's own declarations.
"""

from dataclasses import fields
from pathlib import Path

import pytest
import yaml

from clot_ros.protocol.parse import Declared, check_declared, kinds, load_protocol, parse_step
from clot_ros.protocol.steps import (
    ControllerStateRef,
    SetParameters,
    Wait,
    WaitConverged,
    WaitVolumeRatio,
)
from clot_ros.rig.parameters import MagnetDriverParameters, SyringePumpParameters
from clot_ros.schema import ConfigError, setting_of

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = sorted((ROOT / 'config' / 'protocols').glob('*.yaml'))


def _write(tmp_path: Path, steps, **top) -> Path:
    path = tmp_path / 'bad.yaml'
    path.write_text(yaml.safe_dump({**top, 'steps': steps}, sort_keys=False))
    return path


def _error(path: Path) -> str:
    with pytest.raises(ConfigError) as info:
        load_protocol(path)
    message = str(info.value)
    assert '\n' not in message and message.startswith(f'{path}: ')
    return message


def test_the_paper_protocols_are_shipped():
    names = {p.stem for p in SHIPPED}
    assert {'zero_input', 'lysis_streptokinase', 'rubbing_35hz', 'closed_loop_seek_hold'} <= names
    assert {f'fig8_rubbing_{f}hz' for f in range(20, 50, 5)} <= names


@pytest.mark.parametrize('path', SHIPPED, ids=[p.stem for p in SHIPPED])
def test_every_shipped_protocol_parses(path):
    protocol = load_protocol(path)
    assert protocol.name == path.stem and protocol.description and protocol.steps
    assert [s.index for s in protocol.steps] == list(range(1, len(protocol.steps) + 1))
    assert all(s.kind in kinds() for s in protocol.steps)


def test_lysis_delivers_the_full_dose_concentration_at_10_ml_per_h_for_40_minutes():
    protocol = load_protocol(ROOT / 'config' / 'protocols' / 'lysis_streptokinase.yaml')
    pump = next(s.action for s in protocol.steps
                if isinstance(s.action, SetParameters) and s.action.node == 'syringe_pump')
    assert pump.values['agent'] == 'streptokinase'
    assert pump.values['dose_iu'] / pump.values['syringe_volume_ml'] == 150_000.0
    assert pump.values['flow_rate_ml_per_h'] == 10.0
    waits = [s.action for s in protocol.steps if isinstance(s.action, Wait)]
    assert sum(w.duration_s for w in waits) == 2400.0
    magnets = next(s.action for s in protocol.steps
                   if isinstance(s.action, SetParameters) and s.action.node == 'magnet_driver')
    assert magnets.values == {'enabled': False}


@pytest.mark.parametrize('frequency_hz', range(20, 50, 5))
def test_fig8_series_rubs_at_its_frequency_for_40_minutes(frequency_hz):
    protocol = load_protocol(ROOT / 'config' / 'protocols' / f'fig8_rubbing_{frequency_hz}hz.yaml')
    sets = [s.action for s in protocol.steps if isinstance(s.action, SetParameters)]
    assert {'frequency_hz': float(frequency_hz), 'enabled': True} in [a.values for a in sets]
    assert {'agent': 'saline', 'flow_rate_ml_per_h': 10.0, 'running': True} in [
        a.values for a in sets]
    assert sum(s.action.duration_s for s in protocol.steps if isinstance(s.action, Wait)) \
        == 2400.0


def test_closed_loop_seeks_then_holds_the_estimated_optimum():
    protocol = load_protocol(ROOT / 'config' / 'protocols' / 'closed_loop_seek_hold.yaml')
    kinds_in_order = [s.kind for s in protocol.steps]
    assert kinds_in_order.index('wait_converged') < len(kinds_in_order) - 1
    seek = next(s.action for s in protocol.steps if s.kind == 'set_controller')
    assert seek.values['control_mode'] == 'seek'
    hold = [s.action for s in protocol.steps[kinds_in_order.index('wait_converged'):]
            if isinstance(s.action, SetParameters) and s.action.node == 'magnet_driver']
    assert hold[0].values['frequency_hz'] == ControllerStateRef('estimated_optimum_hz')
    converge = next(s.action for s in protocol.steps if isinstance(s.action, WaitConverged))
    assert converge.timeout_s > 0.0


def test_a_step_is_named_by_index_and_name(tmp_path):
    path = _write(tmp_path, [{'kind': 'wait', 'duration_s': 1.0},
                             {'kind': 'set_magnets', 'name': 'fast', 'frequency_hz': 500.0}])
    assert _error(path) == (f'{path}: step 2 (fast): frequency_hz = 500.0 is out of range '
                            '[-100, 100]')


def test_unknown_step_kind(tmp_path):
    path = _write(tmp_path, [{'kind': 'rub', 'frequency_hz': 35.0}])
    message = _error(path)
    assert message.startswith(f"{path}: step 1 (rub): kind: unknown kind 'rub' (one of ")
    assert 'set_magnets' in message and 'wait_converged' in message


def test_unknown_key_of_a_set_step_lists_what_it_sets(tmp_path):
    path = _write(tmp_path, [{'kind': 'set_magnets', 'name': 'rub', 'frequncy_hz': 35.0}])
    message = _error(path)
    assert message.startswith(f'{path}: step 1 (rub): frequncy_hz: unknown key (set_magnets '
                              'sets frequency_hz, ramp_hz_per_s, enabled of magnet_driver)')


def test_unknown_key_of_a_wait(tmp_path):
    path = _write(tmp_path, [{'kind': 'wait', 'duration_s': 1.0, 'timeout_s': 2.0}])
    assert _error(path) == f'{path}: step 1 (wait): timeout_s: unknown key'


def test_unknown_top_level_key(tmp_path):
    path = _write(tmp_path, [{'kind': 'wait', 'duration_s': 1.0}], stesp=[])
    assert _error(path).startswith(f'{path}: stesp: unknown key')


@pytest.mark.parametrize('step, expected', [
    ({'kind': 'set_pump', 'flow_rate_ml_per_h': 600.0},
     'flow_rate_ml_per_h = 600.0 is out of range [0, 500]'),
    ({'kind': 'set_pump', 'syringe_volume_ml': 0.0},
     'syringe_volume_ml = 0.0 is out of range (0, 60]'),
    ({'kind': 'set_pump', 'agent': 'urokinase'},
     "agent must be one of saline, streptokinase, got 'urokinase'"),
    ({'kind': 'set_magnets', 'enabled': 'yes'}, "enabled must be true or false, got 'yes'"),
    ({'kind': 'set_magnets', 'ramp_hz_per_s': float('nan')},
     'ramp_hz_per_s must be a finite number, got nan'),
    ({'kind': 'wait', 'duration_s': 0.0}, 'duration_s = 0.0 is out of range (0, 1e+07]'),
    ({'kind': 'wait_volume_ratio', 'volume_ratio': 1.5, 'timeout_s': 60.0},
     'volume_ratio = 1.5 is out of range (0, 1]'),
    ({'kind': 'wait_converged', 'timeout_s': 60.0, 'on_timeout': 'retry'},
     "on_timeout must be one of fail, continue, got 'retry'"),
    ({'kind': 'set_controller', 'control_mode': 'fast'},
     "control_mode must be one of off, seek, track, got 'fast'"),
])
def test_value_out_of_range_or_of_the_wrong_type(tmp_path, step, expected):
    path = _write(tmp_path, [step])
    assert _error(path) == f'{path}: step 1 ({step["kind"]}): {expected}'


def test_set_ranges_are_the_nodes_declarations():
    """The protocol checks with the node's own range: a value at the end is accepted."""
    for cls, kind in ((MagnetDriverParameters, 'set_magnets'), (SyringePumpParameters,
                                                                 'set_pump')):
        for f in fields(cls):
            meta = setting_of(f)
            if meta.read_only or meta.high is None:
                continue
            step = parse_step(1, {'kind': kind, f.name: meta.high})
            assert step.action.values[f.name] == meta.high
            with pytest.raises(ConfigError, match=f'{f.name} = .* is out of range'):
                parse_step(1, {'kind': kind, f.name: meta.high * 1.5 + 1.0})


@pytest.mark.parametrize('step, expected', [
    ({'kind': 'wait'}, 'step 1 (wait): duration_s: missing'),
    ({'kind': 'wait_volume_ratio', 'volume_ratio': 0.9},
     'step 1 (wait_volume_ratio): timeout_s: missing'),
    ({'kind': 'wait_converged'}, 'step 1 (wait_converged): timeout_s: missing'),
    ({'name': 'rub', 'frequency_hz': 35.0}, 'step 1 (rub): kind: missing (one of '),
    ({'kind': 'set_pump', 'name': 'nothing'},
     'step 1 (nothing): set_pump needs at least one of flow_rate_ml_per_h, agent, running, '
     'syringe_volume_ml, dose_iu'),
])
def test_missing_key(tmp_path, step, expected):
    path = _write(tmp_path, [step])
    assert _error(path).startswith(f'{path}: {expected}')


def test_missing_steps_and_empty_steps(tmp_path):
    path = tmp_path / 'p.yaml'
    path.write_text('name: x\n')
    assert _error(path) == f'{path}: steps: missing'
    path.write_text('steps: []\n')
    assert _error(path) == f'{path}: steps must be a non-empty list of steps'


def test_read_only_parameter(tmp_path):
    path = _write(tmp_path, [{'kind': 'set_magnets', 'magnet_distance_m': 0.05}])
    assert _error(path) == (f'{path}: step 1 (set_magnets): magnet_distance_m is read-only (a '
                            'start-up parameter of magnet_driver)')


def test_yaml_off_unquoted_is_named(tmp_path):
    """YAML 1.1 reads an unquoted off as false: the line says what it got."""
    path = tmp_path / 'p.yaml'
    path.write_text('steps:\n  - kind: set_controller\n    control_mode: off\n')
    assert _error(path) == (f'{path}: step 1 (set_controller): control_mode must be a string, '
                            'got False')


def test_a_controller_state_reference_names_a_state_key(tmp_path):
    path = _write(tmp_path, [{'kind': 'set_magnets',
                              'frequency_hz': {'controller_state': 'optimum'}}])
    assert _error(path).startswith(f'{path}: step 1 (set_magnets): frequency_hz: '
                                   '{controller_state: KEY} takes one KEY of /controller/state')


def test_a_step_that_is_not_a_mapping_and_a_missing_file(tmp_path):
    path = _write(tmp_path, ['wait 10 s'])
    assert _error(path) == f"{path}: step 1: expected a mapping with a kind, got 'wait 10 s'"
    with pytest.raises(ConfigError, match='no such protocol file'):
        load_protocol(tmp_path / 'absent.yaml')
    with pytest.raises(ConfigError, match='nor a shipped protocol of that name'):
        load_protocol('rubbing_36hz')


def test_a_shipped_protocol_is_found_by_its_name():
    shipped = ROOT / 'config' / 'protocols' / 'rubbing_35hz.yaml'
    assert load_protocol('rubbing_35hz').path == str(shipped)
    assert load_protocol('rubbing_35hz.yaml') == load_protocol(shipped)


def test_wait_steps_are_typed(tmp_path):
    path = _write(tmp_path, [{'kind': 'wait_volume_ratio', 'volume_ratio': 0.9,
                              'timeout_s': 60}])
    action = load_protocol(path).steps[0].action
    assert action == WaitVolumeRatio(volume_ratio=0.9, timeout_s=60.0, on_timeout='fail')


def test_checked_against_what_the_running_node_declares(tmp_path):
    path = _write(tmp_path, [{'kind': 'set_magnets', 'name': 'rub', 'frequency_hz': 35,
                              'enabled': True}])
    protocol = load_protocol(path)
    driver = {'frequency_hz': Declared('double', low=-100.0, high=100.0),
              'enabled': Declared('bool')}
    check_declared(protocol, lambda node, key: driver[key])  # an int for a double is fine
    for changed, expected in (
            ({'frequency_hz': Declared('double', low=0.0, high=30.0)},
             'frequency_hz = 35.0 is out of range [0, 30] of /magnet_driver'),
            ({'enabled': Declared('string')},
             'enabled is a string on /magnet_driver, got True'),
            ({'enabled': Declared('')}, 'enabled: /magnet_driver has no such parameter'),
            ({'frequency_hz': Declared('double', read_only=True)},
             'frequency_hz is read-only on /magnet_driver')):
        with pytest.raises(ConfigError) as info:
            check_declared(protocol, lambda node, key, d={**driver, **changed}: d[key])
        assert str(info.value) == f'{path}: step 1 (rub): {expected}'
