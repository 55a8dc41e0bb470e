"""``clot-ros info LOG.mcap [--json]``: what a run log holds, also for damaged files.

The JSON form is the contract's (../shared/INTERFACE.md): ``topics`` (topic, type, count),
``start_s``, ``end_s``, ``duration_s`` (simulated seconds), ``complete`` and ``parameters``
(per node), and ``damaged``: one entry per damaged region (``start_byte``, ``end_byte``,
``topics``, ``start_s``, ``end_s``, ``messages_lost``, ``reason``; null where the file does not
tell), empty for an intact file. The human form lists the damaged regions too and adds the
frequency and flow settings and the initial and final clot volume. Exit status 0 whenever
anything could be read, 2 when nothing could.
"""

import argparse
from collections.abc import Iterable
import json
import math
import struct
import sys
from typing import TYPE_CHECKING, Any

from clot_ros.cli import UserError

if TYPE_CHECKING:  # imported when a command runs (the CLI starts without it)
    from clot_ros.log.reader import LogReader

CLOT_VOLUME = '/clot/volume_mm3'
CAMERA_VOLUME = '/camera/volume_mm3'
DIAGNOSTICS = '/diagnostics'
SIMULATION_STATUS = 'robot_sim: simulation'


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('log', metavar='LOG.mcap', help='run log written by the recorder')
    parser.add_argument('--json', action='store_true', help='print one JSON object')


def float64_value(data: bytes) -> float | None:
    """Decode a std_msgs/Float64 CDR payload (encapsulation header + one double)."""
    if len(data) < 12:
        return None
    return struct.unpack_from('<d' if data[1] == 1 else '>d', data, 4)[0]


def read_log(path: str,
             keep_topics: Iterable[str] = ()) -> tuple['LogReader', dict[str, Any]]:
    """Scan ``path`` with the tolerant reader; UserError if nothing is readable."""
    from clot_ros.log.reader import LogError, LogReader

    try:
        log = LogReader(path)
        summary = log.scan(keep_topics=keep_topics)
    except LogError as exc:
        raise UserError(str(exc)) from None
    return log, summary


def contract_json(summary: dict) -> dict:
    """Select the INTERFACE.md JSON object (exactly its keys)."""
    return {key: summary[key] for key in
            ('topics', 'start_s', 'end_s', 'duration_s', 'complete', 'parameters', 'damaged')}


def _param(params: dict, node: str, name: str) -> Any:
    value = params.get(node, {}).get(name)
    if value is None:  # nodes may live in a namespace: match on the last path element
        for fqn, values in params.items():
            if fqn.rsplit('/', 1)[-1] == node.lstrip('/') and name in values:
                return values[name]
    return value


def settings(params: dict) -> dict:
    """Pick the run's main settings (None where the log does not say)."""
    return {
        'frequency_hz': _param(params, '/magnet_driver', 'frequency_hz'),
        'flow_rate_ml_per_h': _param(params, '/syringe_pump', 'flow_rate_ml_per_h'),
        'agent': _param(params, '/syringe_pump', 'agent'),
        'magnet_distance_m': _param(params, '/magnet_driver', 'magnet_distance_m'),
        'seed': _param(params, '/robot_sim', 'seed'),
        'duration_s': _param(params, '/robot_sim', 'duration_s'),
    }


def volumes(summary: dict, topic: str) -> tuple[float | None, float | None]:
    values = [v for v in (float64_value(m.data) for m in summary['kept'].get(topic, []))
              if v is not None and math.isfinite(v)]
    return (values[0], values[-1]) if values else (None, None)


def late_inputs(summary: dict) -> tuple[int, str] | None:
    """Return (ticks robot_sim went on without an input, when and which), else None.

    From the last ``robot_sim: simulation`` status on /diagnostics (None: the log has none).
    """
    try:
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.serialization import deserialize_message
    except ImportError:  # a machine without ROS: the log's diagnostics cannot be decoded
        return None
    for message in reversed(summary['kept'].get(DIAGNOSTICS, [])):
        try:
            array = deserialize_message(message.data, DiagnosticArray)
        except Exception:  # noqa: BLE001 - a damaged message: look at an earlier one
            continue
        for status in array.status:
            if status.name == SIMULATION_STATUS:
                values = {v.key: v.value for v in status.values}
                try:
                    return int(values.get('late_inputs', '0')), values.get('late_inputs_at', '')
                except ValueError:
                    return None
    return None


def _fmt(value: Any, unit: str = '', spec: str = 'g') -> str:
    return 'unknown' if value is None else f'{value:{spec}}{unit}'


def run(args: argparse.Namespace) -> int:
    log, summary = read_log(args.log, keep_topics=(CLOT_VOLUME, CAMERA_VOLUME, DIAGNOSTICS))
    if not summary['complete']:
        lost = [r['messages_lost'] for r in summary['damaged']]
        regions = f'{len(lost)} damaged region{"s" if len(lost) != 1 else ""}, ' + (
            'messages lost unknown' if None in lost else f'{sum(lost)} messages lost') \
            if lost else '; '.join(log.problems) or 'no footer'
        print(f'clot-ros info: warning: {args.log} is incomplete ({regions}); '
              f'showing what could be read', file=sys.stderr)
    if args.json:
        print(json.dumps(contract_json(summary)))
        return 0
    s = settings(summary['parameters'])
    info = log.info()
    described = {region.describe() for region in log.damaged}
    others = [p for p in log.problems if p not in described and 'more damaged regions' not in p]
    state = 'complete' if summary['complete'] else \
        f'INCOMPLETE ({"; ".join(others) or "damaged, see below"})'
    lines = [
        f'file:      {args.log} ({log.path.stat().st_size / 1e6:.2f} MB, {state})',
        f'written:   {info.get("package", "?")} {info.get("version", "?")}, '
        f'profile {log.profile!r}, {info.get("recorded_at", "unknown wall time")}',
    ]
    if summary['start_s'] is None:
        lines.append('time:      no messages')
    else:
        lines.append(f'time:      {summary["start_s"]:.3f} s to {summary["end_s"]:.3f} s '
                     f'(simulated), duration {summary["duration_s"]:.3f} s')
    lines.append(f'settings:  frequency {_fmt(s["frequency_hz"], " Hz")}, flow '
                 f'{_fmt(s["flow_rate_ml_per_h"], " ml/h")} ({s["agent"] or "agent unknown"}), '
                 f'magnet distance {_fmt(s["magnet_distance_m"], " m")}, seed '
                 f'{_fmt(s["seed"])}, duration_s {_fmt(s["duration_s"])}')
    for label, topic in (('clot:', CLOT_VOLUME), ('camera:', CAMERA_VOLUME)):
        v0, v1 = volumes(summary, topic)
        if v0 is None or v1 is None:  # both are None, or neither
            lines.append(f'{label:<10} no {topic} messages')
        else:
            change = (v1 - v0) / v0 * 100 if v0 else float('nan')
            lines.append(f'{label:<10} volume {v0:.3f} mm3 -> {v1:.3f} mm3 '
                         f'({v1 - v0:+.3f} mm3, {change:+.1f} %) [{topic}]')
    late = late_inputs(summary)
    if late is None:
        lines.append(f'inputs:    unknown (no {SIMULATION_STATUS} status on {DIAGNOSTICS})')
    elif late[0]:
        lines.append(f'inputs:    NOT deterministic: robot_sim went on without an input at '
                     f'{late[0]} tick(s) ({late[1] or "times not recorded"})')
    else:
        lines.append('inputs:    every tick had its inputs (deterministic)')
    lines.append(f'topics:    {len(summary["topics"])}, {summary["messages"]} messages')
    width = max([len(t['topic']) for t in summary['topics']] + [5])
    twidth = max([len(t['type']) for t in summary['topics']] + [4])
    for t in summary['topics']:
        lines.append(f'  {t["topic"]:<{width}}  {t["type"]:<{twidth}}  {t["count"]:>8}')
    if summary['damaged']:
        lines.append(f'damaged:   {len(summary["damaged"])} region(s)')
        lines.extend(f'  {region.describe()}' for region in log.damaged)
    print('\n'.join(lines))
    return 0
