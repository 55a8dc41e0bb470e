"""The protocol sequencer without ROS: schedule, conditions, timeouts, refusals."""

import pytest

from clot_ros.protocol.parse import parse_protocol
from clot_ros.protocol.sequencer import (
    DONE,
    FAILED,
    FINISHED,
    STARTED,
    TIMED_OUT,
    Apply,
    Record,
    Sequencer,
)

S = 1_000_000_000  # ns


def _sequencer(*steps) -> Sequencer:
    return Sequencer(parse_protocol({'name': 'test', 'steps': list(steps)}))


def _applies(outputs):
    return [o for o in outputs if isinstance(o, Apply)]


def _events(outputs):
    return [(o.step.index if o.step else None, o.event, o.t_ns) for o in outputs
            if isinstance(o, Record)]


def test_sets_run_in_order_and_waits_count_from_the_previous_wait():
    seq = _sequencer({'kind': 'set_magnets', 'frequency_hz': 30.0},
                     {'kind': 'wait', 'duration_s': 2.0},
                     {'kind': 'set_pump', 'flow_rate_ml_per_h': 20.0},
                     {'kind': 'wait', 'duration_s': 1.5})
    out = seq.begin(0)
    assert _applies(out) == [Apply(seq.protocol.steps[0], 'magnet_driver',
                                   {'frequency_hz': 30.0})]
    assert not seq.waiting_for_time  # the clock may not start before the first set
    out = seq.on_applied(20_000_000)
    assert _events(out) == [(1, DONE, 20_000_000), (2, STARTED, 20_000_000)]
    assert seq.waiting_for_time and seq.deadline_ns == 2 * S  # from the start, not the answer
    assert seq.on_time(2 * S - 1) == []
    out = seq.on_time(2 * S + 5_000_000)
    assert _applies(out)[0].values == {'flow_rate_ml_per_h': 20.0}
    out = seq.on_applied(2 * S + 60_000_000)  # a slow service does not shift the schedule
    assert seq.deadline_ns == 3 * S + S // 2
    out = seq.on_time(3 * S + S // 2)
    assert _events(out) == [(4, DONE, 3 * S + S // 2), (None, FINISHED, 3 * S + S // 2)]
    assert seq.outcome == FINISHED and seq.over and seq.deadline_ns is None


def test_the_schedule_starts_at_begin():
    seq = _sequencer({'kind': 'wait', 'duration_s': 10.0})
    seq.begin(100 * S)
    assert seq.deadline_ns == 110 * S


def test_volume_ratio_is_relative_to_the_first_estimate():
    seq = _sequencer({'kind': 'wait_volume_ratio', 'volume_ratio': 0.9, 'timeout_s': 600.0})
    assert seq.on_volume(0, 90.0) == []  # before the start: v0 is remembered
    seq.begin(S)
    assert seq.on_volume(2 * S, 82.0) == []  # 0.911
    out = seq.on_volume(3 * S, 81.0)  # 0.9
    assert _events(out) == [(1, DONE, 3 * S), (None, FINISHED, 3 * S)]
    assert seq.volume_ratio == pytest.approx(0.9)


def test_a_condition_that_holds_ends_the_wait_and_the_schedule_goes_on_from_there():
    seq = _sequencer({'kind': 'wait_volume_ratio', 'volume_ratio': 0.95, 'timeout_s': 600.0},
                     {'kind': 'wait', 'duration_s': 5.0})
    seq.on_volume(0, 100.0)
    seq.begin(0)
    seq.on_volume(40 * S, 94.0)
    assert seq.deadline_ns == 45 * S


def test_timeout_fails_the_protocol_by_default():
    seq = _sequencer({'kind': 'wait_converged', 'name': 'converge', 'timeout_s': 60.0},
                     {'kind': 'wait', 'duration_s': 5.0})
    seq.begin(0)
    assert seq.deadline_ns == 60 * S
    seq.on_controller_state(30 * S, {'converged': 'false'})
    out = seq.on_time(60 * S)
    assert _events(out) == [(1, TIMED_OUT, 60 * S), (1, FAILED, 60 * S), (None, FAILED, 60 * S)]
    assert seq.outcome == FAILED
    assert seq.failure == 'step 1 (converge): wait_converged timed out after 60 s'


def test_timeout_can_continue():
    seq = _sequencer({'kind': 'wait_converged', 'timeout_s': 60.0, 'on_timeout': 'continue'},
                     {'kind': 'wait', 'duration_s': 5.0})
    seq.begin(0)
    out = seq.on_time(60 * S + 20_000_000)
    assert _events(out) == [(1, TIMED_OUT, 60 * S + 20_000_000), (2, STARTED, 60 * S + 20_000_000)]
    assert seq.deadline_ns == 65 * S


def test_converged_counts_only_during_the_wait():
    seq = _sequencer({'kind': 'wait', 'duration_s': 5.0},
                     {'kind': 'wait_converged', 'timeout_s': 60.0})
    seq.begin(0)
    seq.on_controller_state(S, {'converged': 'true'})  # before the wait: not counted
    seq.on_time(5 * S)
    assert seq.current.index == 2
    seq.on_controller_state(6 * S, {'converged': 'false'})
    out = seq.on_controller_state(7 * S, {'converged': 'true', 'estimated_optimum_hz': '34.5'})
    assert _events(out)[-2:] == [(2, DONE, 7 * S), (None, FINISHED, 7 * S)]
    assert 'estimated optimum 34.5 Hz' in out[0].detail


def test_a_refused_set_fails_the_protocol_naming_the_step():
    seq = _sequencer({'kind': 'set_controller', 'name': 'seek', 'control_mode': 'seek'})
    seq.begin(0)
    out = seq.on_applied(0, 'min_frequency_hz = 10.0 is out of range [15, 60]')
    assert seq.outcome == FAILED
    assert seq.failure == ('step 1 (seek): rate_controller refused: min_frequency_hz = 10.0 '
                           'is out of range [15, 60]')
    assert _events(out) == [(1, FAILED, 0), (None, FAILED, 0)]


def test_a_controller_state_value_is_taken_when_the_step_runs_and_range_checked():
    hold = {'kind': 'set_magnets', 'frequency_hz': {'controller_state': 'estimated_optimum_hz'}}
    seq = _sequencer(hold)
    seq.on_controller_state(0, {'estimated_optimum_hz': '34.25'})
    assert _applies(seq.begin(S))[0].values == {'frequency_hz': 34.25}

    seq = _sequencer(hold)
    seq.on_controller_state(0, {'estimated_optimum_hz': '250.0'})
    seq.begin(S)
    assert seq.outcome == FAILED and 'frequency_hz = 250.0 is out of range' in seq.failure

    seq = _sequencer(hold)
    seq.begin(S)
    assert seq.failure == ('step 1 (set_magnets): frequency_hz: no estimated_optimum_hz on '
                           '/controller/state yet')


def test_an_unknown_state_value_after_the_controller_is_switched_off_keeps_the_last_known():
    """Switched off, the controller reports nan: the hold step still takes the found optimum."""
    seq = _sequencer({'kind': 'set_magnets',
                      'frequency_hz': {'controller_state': 'estimated_optimum_hz'}})
    seq.on_controller_state(0, {'estimated_optimum_hz': '35.75', 'converged': 'true'})
    seq.on_controller_state(S // 2, {'estimated_optimum_hz': 'nan', 'converged': 'false'})
    assert _applies(seq.begin(S))[0].values == {'frequency_hz': 35.75}
    assert seq.controller_state['converged'] == 'false'
