"""The settings schema: one validator and one loader for config files and node parameters."""

from dataclasses import dataclass
import math

import pytest

from clot_ros.schema import ConfigError, Setting, as_mapping, build, check_value, setting


@dataclass(frozen=True, kw_only=True)
class Inner:
    length_m: float = setting('a length', unit='m', low=0.0, low_open=True)
    weights: tuple[float, ...] = setting('weights', low=0.0)


@dataclass(frozen=True, kw_only=True)
class Outer:
    inner: Inner = setting('nested')
    mode: str = setting('a choice', choices=('a', 'b'))
    count: int = setting('a count', default=3, low=1, high=10)


def test_values_are_converted_where_nothing_is_lost():
    meta = Setting(low=0.0)
    assert check_value('x', float, 2, meta) == (2.0, None)
    assert check_value('x', float, '1e3', meta) == (1000.0, None)  # YAML 1.1 reads 1e3 as str
    assert check_value('w', tuple[float, ...], [1, 2], meta) == ((1.0, 2.0), None)


@pytest.mark.parametrize('hint, value, meta, reason', [
    (float, math.nan, Setting(), 'x must be a finite number, got nan'),
    (float, True, Setting(), 'x must be a number, got True'),
    (int, 2.5, Setting(), 'x must be an integer, got 2.5'),
    (bool, 1, Setting(), 'x must be true or false, got 1'),
    (float, 0.0, Setting(low=0.0, low_open=True), 'x = 0.0 is out of range (0, inf]'),
    (int, 11, Setting(low=1, high=10), 'x = 11 is out of range [1, 10]'),
    (str, 'c', Setting(choices=('a', 'b')), 'x must be one of a, b, got '),
    (tuple[float, ...], [], Setting(), 'x must not be empty'),
    (tuple[float, float], [1.0], Setting(), 'x must have 2 values, got 1'),
    (tuple[float, ...], [1.0, -1.0], Setting(low=0.0), 'x[1] = -1.0 is out of range'),
])
def test_bad_values_get_one_line_naming_the_setting(hint, value, meta, reason):
    _, why = check_value('x', hint, value, meta)
    assert why is not None and why.startswith(reason) and '\n' not in why


def test_build_makes_the_nested_dataclasses_and_keeps_defaults():
    built = build(Outer, {'inner': {'length_m': 1, 'weights': [0.5]}, 'mode': 'a'})
    assert built == Outer(inner=Inner(length_m=1.0, weights=(0.5,)), mode='a', count=3)
    assert as_mapping(built) == {'inner': {'length_m': 1.0, 'weights': (0.5,)}, 'mode': 'a',
                                 'count': 3}


@pytest.mark.parametrize('raw, message', [
    ({'inner': {'length_m': 1.0, 'weights': [1.0]}}, 'f.yaml: mode: missing'),
    ({'inner': {'length_m': 1.0}, 'mode': 'a'}, 'f.yaml: inner.weights: missing'),
    ({'inner': {'length_m': 1.0, 'weights': [1.0], 'colour': 1}, 'mode': 'a'},
     'f.yaml: inner.colour: unknown key'),
    ({'inner': {'length_m': -1.0, 'weights': [1.0]}, 'mode': 'a'},
     'f.yaml: inner.length_m = -1.0 is out of range (0, inf]'),
    ({'inner': 3, 'mode': 'a'}, 'f.yaml: inner: expected a mapping'),
])
def test_build_refuses_a_bad_file_naming_the_key(raw, message):
    with pytest.raises(ConfigError) as info:
        build(Outer, raw, where='f.yaml')
    assert str(info.value) == message
