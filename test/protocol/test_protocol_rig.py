"""Protocols run by the rig, as a user runs them: sim_node and the protocol executable.

Real DDS (a ROS domain of this module's own), real executables (``ros2 run``), and the MCAP
log read back with the ``mcap`` reader: the steps happened at their simulated times and the
rig's parameters and outputs changed with them.
"""

import json
from pathlib import Path
import signal
import subprocess
import sys
import time

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import pytest
from ros_domains import reserve_domain
import yaml

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'nodes'))
import node_procs as procs  # noqa: E402

pytestmark = pytest.mark.ros
DOMAIN = reserve_domain()
S = 1_000_000_000
TICK_NS = 20_000_000
LATE_NS = 3 * TICK_NS  # a timer on the simulated clock fires at the first tick it sees past
STEPS = [
    {'kind': 'set_pump', 'flow_rate_ml_per_h': 5.0},
    {'kind': 'set_magnets', 'frequency_hz': 30.0},
    {'kind': 'wait', 'duration_s': 2.0},
    {'kind': 'set_magnets', 'name': 'faster', 'frequency_hz': 40.0},
    {'kind': 'set_pump', 'name': 'lytic', 'agent': 'streptokinase', 'flow_rate_ml_per_h': 20.0},
    {'kind': 'wait', 'duration_s': 1.5},
    {'kind': 'set_magnets', 'name': 'magnets off', 'enabled': False},
    {'kind': 'wait_volume_ratio', 'volume_ratio': 0.5, 'timeout_s': 1.0,
     'on_timeout': 'continue'},
]


def _protocol_file(tmp_path: Path, steps, name: str = 'short') -> Path:
    path = tmp_path / f'{name}.yaml'
    path.write_text(yaml.safe_dump({'name': name, 'steps': steps}, sort_keys=False))
    return path


def _ros2_run(executable: str, *params: str) -> list[str]:
    args = procs.ros2() + ['run', 'clot_ros', executable, '--ros-args']
    for param in params:
        args += ['-p', param]
    return args


def _read(log: Path) -> tuple[dict[str, list[tuple[int, object]]], dict]:
    messages: dict[str, list[tuple[int, object]]] = {}
    with open(log, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        for _schema, channel, message, decoded in reader.iter_decoded_messages():
            messages.setdefault(channel.topic, []).append((message.log_time, decoded))
        parameters = {}
        for record in reader.iter_metadata():
            if record.name == 'parameters':
                parameters = {k: json.loads(v) for k, v in record.metadata.items()}
    return messages, parameters


def _steps(messages) -> list[tuple[int, str, str, dict[str, str]]]:
    """(log time, index, event, key-values) of every /protocol/step record."""
    records = []
    for t_ns, array in messages['/protocol/step']:
        for status in array.status:
            assert status.name == 'protocol: step'
            values = {kv.key: kv.value for kv in status.values}
            records.append((t_ns, values['index'], values['event'], values))
    return records


def _single_log(directory: Path) -> Path:
    logs = list(directory.glob('*.mcap'))
    assert len(logs) == 1, logs
    return logs[0]


def test_sim_node_runs_a_protocol_at_its_simulated_times_and_ends_with_it(tmp_path):
    procs.require_built_package()
    path = _protocol_file(tmp_path, STEPS)
    runs = tmp_path / 'runs'
    result = procs.run(_ros2_run('sim_node', f'protocol:={path}', 'real_time_factor:=0.0',
                                 f'output_dir:={runs}'), DOMAIN, timeout_s=300.0)
    assert result.returncode == 0, result.stderr[-3000:]
    assert 'Traceback' not in result.stderr
    summary = result.stdout.strip().splitlines()
    assert len(summary) == 1 and summary[0].startswith('sim_node: done: '), summary
    messages, parameters = _read(_single_log(runs))

    records = _steps(messages)
    at = {(index, event): t_ns for t_ns, index, event, _values in records}
    # The steps before the first wait are applied before the clock starts: at t = 0.
    assert at[('1', 'done')] == at[('2', 'done')] == 0
    # Waits end at the first tick the node sees at or past their deadline (LATE), counted
    # from the previous wait's deadline, so the schedule does not drift.
    assert 2 * S <= at[('3', 'done')] <= 2 * S + LATE_NS
    assert at[('3', 'done')] <= at[('4', 'done')] <= at[('5', 'done')] <= 2 * S + 5 * TICK_NS
    assert 3 * S + S // 2 <= at[('6', 'done')] <= 3 * S + S // 2 + LATE_NS
    assert 4 * S + S // 2 <= at[('8', 'timed_out')] <= 4 * S + S // 2 + LATE_NS
    assert at[('', 'finished')] == at[('8', 'timed_out')]
    assert [r[2] for r in records if r[1] == '5'] == ['started', 'done']
    lytic = next(values for _t, index, event, values in records if (index, event) == ('5', 'done'))
    assert lytic['agent'] == 'streptokinase' and lytic['flow_rate_ml_per_h'] == '20.0'
    assert lytic['kind'] == 'set_pump' and lytic['name'] == 'lytic' and lytic['steps'] == '8'

    # The run ended with the protocol (the next tick).
    assert max(t for t, _ in messages['/clock']) <= at[('', 'finished')] + 2 * TICK_NS
    # The pump delivered the protocol's flow from the first tick, then the new one.
    flow = messages['/pump/flow_rate_ml_per_h']
    assert flow[0][1].data == 5.0
    assert {m.data for t, m in flow if t < 2 * S} == {5.0}
    assert {m.data for t, m in flow if t > 2 * S + 5 * TICK_NS} == {20.0}
    concentration = messages['/pump/lytic_concentration_iu_per_ml']
    assert {m.data for t, m in concentration if t < 2 * S} == {0.0}
    assert {m.data for t, m in concentration if t > 2 * S + 5 * TICK_NS} == {150_000.0}
    # The magnets ramped (20 Hz/s) to 30 Hz, then to 40 Hz, then down once disabled.
    frequency = messages['/magnets/frequency_hz']
    assert max(m.data for t, m in frequency if t < 2 * S) == pytest.approx(30.0)
    assert max(m.data for t, m in frequency if t < 3 * S + S // 2) == pytest.approx(40.0)
    assert frequency[-1][1].data < 30.0
    # The run's parameters say what the protocol set.
    assert parameters['/magnet_driver']['frequency_hz'] == 40.0
    assert parameters['/magnet_driver']['enabled'] is False
    assert parameters['/syringe_pump']['agent'] == 'streptokinase'
    assert parameters['/protocol']['protocol'] == str(path)


def test_a_volume_ratio_wait_ends_when_the_camera_sees_the_clot_shrink(tmp_path):
    procs.require_built_package()
    path = _protocol_file(tmp_path, [
        {'kind': 'set_magnets', 'frequency_hz': 35.0},
        {'kind': 'wait_volume_ratio', 'name': 'two percent', 'volume_ratio': 0.98,
         'timeout_s': 600.0}])
    runs = tmp_path / 'runs'
    result = procs.run(_ros2_run('sim_node', f'protocol:={path}', 'real_time_factor:=0.0',
                                 f'output_dir:={runs}'), DOMAIN, timeout_s=400.0)
    assert result.returncode == 0, result.stderr[-3000:]
    messages, _parameters = _read(_single_log(runs))
    done = next(t for t, index, event, _v in _steps(messages) if (index, event) == ('2', 'done'))
    camera = messages['/camera/volume_mm3']
    v0 = camera[0][1].data
    # The first estimate at or below 0.99 v0 ended the wait (the same tick, or the next: an
    # unstamped message is logged at the /clock before it reached the recorder).
    first_t = next(t for t, m in camera if m.data / v0 <= 0.98)
    assert abs(first_t - done) <= 2 * TICK_NS, (first_t, done)
    true = [m.data for t, m in messages['/clot/volume_mm3'] if t <= done]
    # The protocol waits on what the camera sees, as a lab would: the true ratio then is
    # within the camera's error (its volume estimates are good to ~1 %, README; a 1 % wait
    # ended on the camera's error alone once, at a true 0.9996).
    assert 0.97 < true[-1] / true[0] < 0.995
    assert 5 * S < done < 450 * S  # well before the timeout: the clot shrank


def test_a_failed_protocol_ends_sim_node_with_exit_1_and_says_why(tmp_path):
    procs.require_built_package()
    path = _protocol_file(tmp_path, [
        {'kind': 'set_magnets', 'frequency_hz': 30.0},
        {'kind': 'wait_volume_ratio', 'name': 'half', 'volume_ratio': 0.5, 'timeout_s': 1.0}])
    runs = tmp_path / 'runs'
    result = procs.run(_ros2_run('sim_node', f'protocol:={path}', 'real_time_factor:=0.0',
                                 f'output_dir:={runs}'), DOMAIN, timeout_s=300.0)
    assert result.returncode == 1, result.stderr[-3000:]
    summary = result.stdout.strip().splitlines()
    assert len(summary) == 1 and summary[0].startswith(
        'sim_node: protocol failed: step 2 (half): wait_volume_ratio timed out after 1 s: '), (
        summary)
    assert 'Traceback' not in result.stderr
    records = _steps(_read(_single_log(runs))[0])
    assert [(index, event) for _t, index, event, _v in records][-3:] == [
        ('2', 'timed_out'), ('2', 'failed'), ('', 'failed')]


def test_a_closed_loop_protocol_seeks_with_the_rate_controller_then_holds_its_optimum(tmp_path):
    """Seek in sim_node's rate_controller, wait until converged, hold the found optimum."""
    procs.require_built_package()
    path = _protocol_file(tmp_path, [
        {'kind': 'set_magnets', 'frequency_hz': 25.0},
        {'kind': 'set_controller', 'name': 'seek', 'control_mode': 'seek',
         'min_frequency_hz': 20.0, 'max_frequency_hz': 45.0},
        {'kind': 'wait_converged', 'name': 'converged', 'timeout_s': 900.0},
        {'kind': 'set_controller', 'name': 'off', 'control_mode': 'off'},
        {'kind': 'set_magnets', 'name': 'hold',
         'frequency_hz': {'controller_state': 'estimated_optimum_hz'}},
        {'kind': 'wait', 'name': 'hold a while', 'duration_s': 20.0}])
    runs = tmp_path / 'runs'
    result = procs.run(_ros2_run('sim_node', f'protocol:={path}', 'real_time_factor:=0.0',
                                 f'output_dir:={runs}'), DOMAIN, timeout_s=480.0)
    assert result.returncode == 0, result.stderr[-3000:]
    messages, _parameters = _read(_single_log(runs))
    records = _steps(messages)
    converged = [t for t, index, event, _v in records if index == '3' and event == 'done']
    assert converged, records
    states = [{kv.key: kv.value for s in a.status for kv in s.values}
              for _t, a in messages['/controller/state']]
    optimum = [float(v['estimated_optimum_hz']) for v in states if v['converged'] == 'true']
    assert optimum and 25.0 < optimum[-1] < 45.0, optimum
    # Held: the driver's set point after the protocol's last set step is that optimum.
    held = [m.data for t, m in messages['/magnets/frequency_hz'] if t > converged[0]]
    assert held[-1] == pytest.approx(optimum[-1], abs=1e-6)


def test_a_bad_protocol_file_stops_sim_node_with_one_line(tmp_path):
    procs.require_built_package()
    path = _protocol_file(tmp_path, [{'kind': 'set_magnets', 'frequency_hz': 35.0},
                                     {'kind': 'wiat', 'duration_s': 10.0}])
    result = procs.run(_ros2_run('sim_node', f'protocol:={path}'), DOMAIN, timeout_s=120.0)
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [
        f"sim_node: error: {path}: step 2 (wiat): kind: unknown kind 'wiat' (one of "
        'set_magnets, set_pump, set_controller, wait, wait_volume_ratio, wait_converged)']


def test_the_protocol_executable_needs_a_file_and_its_nodes(tmp_path):
    procs.require_built_package()
    result = procs.run(_ros2_run('protocol'), DOMAIN, timeout_s=120.0)
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [
        "protocol: error: no protocol file: give one with -p protocol:=FILE "
        "(config/protocols/ ships the paper's)"]
    path = _protocol_file(tmp_path, [{'kind': 'set_magnets', 'name': 'rub',
                                      'frequency_hz': 35.0}])
    result = procs.run(_ros2_run('protocol', f'protocol:={path}'), DOMAIN, timeout_s=120.0)
    assert result.returncode == 2
    assert result.stderr.strip().splitlines()[-1] == (
        f'protocol: error: {path}: step 1 (rub): /magnet_driver is not running (its parameter '
        'services did not answer within 10 s)')


def test_the_protocol_executable_runs_against_a_running_rig(tmp_path):
    """Two processes: sim_node records what the standalone protocol node does to it."""
    procs.require_built_package()
    runs = tmp_path / 'runs'
    path = _protocol_file(tmp_path, [
        {'kind': 'set_magnets', 'frequency_hz': 30.0},
        {'kind': 'wait', 'duration_s': 1.0},
        {'kind': 'set_pump', 'flow_rate_ml_per_h': 20.0},
        {'kind': 'wait', 'duration_s': 0.5}], name='standalone')
    err = tmp_path / 'sim_node.err'
    with open(err, 'w') as stderr, open(tmp_path / 'sim_node.out', 'w') as stdout:
        rig = subprocess.Popen(_ros2_run('sim_node', 'real_time_factor:=1.0', 'duration_s:=600.0',
                                         f'output_dir:={runs}'),
                               env=procs.env(DOMAIN), stdout=stdout, stderr=stderr)
        try:
            assert procs.wait_for_text(err, '[robot_sim]: running', 240.0, rig), (
                err.read_text()[-3000:])
            started = time.monotonic()
            result = procs.run(_ros2_run('protocol', f'protocol:={path}'), DOMAIN,
                               timeout_s=240.0)
            took_s = time.monotonic() - started
            assert result.returncode == 0, result.stderr[-3000:]
            assert 'protocol standalone finished' in result.stderr
        finally:
            rig.send_signal(signal.SIGINT)
            rig.wait(timeout=60.0)
    assert rig.returncode == 0, err.read_text()[-3000:]
    messages, parameters = _read(_single_log(runs))
    records = _steps(messages)
    at = {(index, event): t_ns for t_ns, index, event, _values in records}
    begin = at[('1', 'started')]
    assert begin > 0  # at the first /clock it received, in the middle of the run
    # simulated time, on sim_node's clock
    assert begin + S <= at[('2', 'done')] <= begin + S + LATE_NS
    assert begin + S + S // 2 <= at[('', 'finished')] <= begin + S + S // 2 + LATE_NS
    assert took_s > 1.5  # the rig runs at real time: the waits took wall time
    flow = messages['/pump/flow_rate_ml_per_h']
    assert {m.data for t, m in flow if t < begin} == {10.0}
    assert {m.data for t, m in flow if t > at[('3', 'done')] + 2 * TICK_NS} == {20.0}
    assert parameters['/magnet_driver']['frequency_hz'] == 30.0
    assert parameters['/syringe_pump']['flow_rate_ml_per_h'] == 20.0
