"""The pure actuator models and parameter specs (no ROS graph)."""

import math

import pytest

from clot_ros.rig.devices import MagnetDrive, SyringePump
from clot_ros.rig.lockstep import InputGate, JointQueue, JointSample
from clot_ros.ros.parameters import ParamSpec
from clot_ros.schema import Setting


def test_ramp_is_exact_and_independent_of_tick_size():
    coarse, fine = MagnetDrive(), MagnetDrive()
    coarse.advance(1.0, 35.0, 20.0)
    for _ in range(1000):
        fine.advance(0.001, 35.0, 20.0)
    assert coarse.frequency_hz == pytest.approx(20.0)
    assert fine.frequency_hz == pytest.approx(20.0)
    # φ = 2π · ½ a t² = 2π · 10 turns = 0 (mod 2π)
    assert math.remainder(coarse.angle_rad, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)
    difference = math.remainder(coarse.angle_rad - fine.angle_rad, 2 * math.pi)
    assert difference == pytest.approx(0.0, abs=1e-9)


def test_ramp_reaches_target_within_an_interval_and_disable_ramps_down():
    drive = MagnetDrive()
    drive.advance(2.0, 35.0, 20.0)
    assert drive.frequency_hz == 35.0
    drive.advance(1.0, 35.0, 20.0, enabled=False)
    assert drive.frequency_hz == pytest.approx(15.0)
    drive.advance(1.0, -10.0, 0.0)
    assert drive.frequency_hz == -10.0
    assert 0.0 <= drive.angle_rad < 2 * math.pi


def test_syringe_empties_exactly():
    pump = SyringePump(volume_ml=1.0)
    out = pump.advance(3600.0 * 0.5, 1.0, True, 'saline')
    assert out.remaining_ml == pytest.approx(0.5) and out.flow_rate_ml_per_h == 1.0
    out = pump.advance(3600.0, 1.0, True, 'streptokinase')
    assert out.empty and out.flow_rate_ml_per_h == 0.0
    assert out.lytic_concentration_iu_per_ml == 0.0
    pump.refill()
    assert pump.concentration_iu_per_ml('streptokinase') == pytest.approx(1.5e6)


def test_param_spec_reasons():
    spec = ParamSpec('d', float, 0.07, Setting('distance', low=0.0095, high=1.0, low_open=True))
    assert spec.check(0.05) is None
    assert 'out of range (0.0095, 1]' in spec.check(0.0095)
    assert 'finite' in spec.check(float('nan'))
    assert 'number' in spec.check('x')
    choice = ParamSpec('agent', str, 'saline',
                       Setting('agent', choices=('saline', 'streptokinase')))
    assert 'one of saline, streptokinase' in choice.check('tea')


def test_gate_and_joint_queue():
    gate = InputGate(('/j',), ('/f',))
    gate.open(20, wait=True)
    assert gate.missing({'/j', '/f'}) == ['/j', '/f']
    assert gate.missing(set()) == []
    gate.offer('/j', 10)  # a sample of an older tick does not count
    gate.offer('/f')
    assert gate.missing({'/j', '/f'}) == ['/j']
    gate.offer('/j', 40)  # early (replayed ahead): counts for this and the next tick
    assert gate.missing({'/j', '/f'}) == []
    gate.open(40)
    assert gate.missing({'/j', '/f'}) == ['/f']
    queue = JointQueue(JointSample(0, 0.0, 0.0))
    queue.push(JointSample(20, 1.0, 2.0))
    queue.push(JointSample(40, 2.0, 2.0))
    assert queue.at(30).stamp_ns == 20
    assert queue.at(40).stamp_ns == 40
