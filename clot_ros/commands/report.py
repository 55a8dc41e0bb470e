"""``clot-ros report LOG.mcap -o DIR``: lab-notebook plots and a summary of one run log.

Writes into DIR (created if missing):

- ``volume_ratio.png``: clot volume ratio v/v0 over time, true (``/clot/volume_mm3``) and
  camera-estimated (``/camera/volume_mm3``), each with its least-squares line; the legend gives
  the fitted removal rate in mm³/min (the paper's Fig. 7).
- ``removal_rate.png``: removal rate over time (``/clot/removal_rate_mm3_per_min``,
  ``/camera/removal_rate_mm3_per_min``) and the fitted mean rate.
- ``speed_frequency.png``: robot speed |v| (``/robot/twist``, mm/s) and magnet rotation
  frequency (``/magnets/frequency_hz``, Hz) over time.
- ``summary.txt`` (and ``summary.json``): settings, volumes, fitted rates, mean speed.

Works on damaged logs too (with what could be read); a plot whose topics are missing says so.
DIR is checked before the log is read: ``-o ''`` and a non-empty DIR are refused (``--force``
writes into it, replacing an earlier report's files). A file that cannot be written after all
does not stop the others; the summary is still printed, then one error line (exit 2).
"""

import argparse
from collections.abc import Callable
import json
import math
from pathlib import Path
import sys
from typing import TYPE_CHECKING, Any

from clot_ros.cli import UserError
from clot_ros.commands import _outputs as outputs
from clot_ros.commands.info import contract_json, float64_value, read_log, settings

if TYPE_CHECKING:  # numpy and matplotlib are imported when the command runs
    from matplotlib.axes import Axes
    import numpy as np
    import numpy.typing as npt

    Series = tuple[npt.NDArray[np.float64], npt.NDArray[np.float64]]

TOPICS = {
    'volume': '/clot/volume_mm3',
    'camera_volume': '/camera/volume_mm3',
    'rate': '/clot/removal_rate_mm3_per_min',
    'camera_rate': '/camera/removal_rate_mm3_per_min',
    'twist': '/robot/twist',
    'frequency': '/magnets/frequency_hz',
    'command': '/magnets/cmd_frequency_hz',
    'controller': '/controller/state',
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('log', metavar='LOG.mcap', help='run log written by the recorder')
    parser.add_argument('-o', '--output', metavar='DIR', required=True,
                        help='directory for the PNG plots and summary files (created if '
                             'missing; a non-empty one only with --force)')
    parser.add_argument('--force', action='store_true',
                        help='write into a non-empty directory, replacing an earlier report')


def _series(summary: dict, topic: str) -> 'Series':
    import numpy as np

    msgs = summary['kept'].get(topic, [])
    t = np.array([m.log_time_ns for m in msgs], dtype=np.float64) / 1e9
    v = np.array([float64_value(m.data) for m in msgs], dtype=np.float64)
    order = np.argsort(t, kind='stable')
    return t[order], v[order]


def _speed(summary: dict) -> 'Series':
    from geometry_msgs.msg import TwistStamped
    import numpy as np
    from rclpy.serialization import deserialize_message

    t, v = [], []
    for m in summary['kept'].get(TOPICS['twist'], []):
        lin = deserialize_message(m.data, TwistStamped).twist.linear
        t.append(m.log_time_ns / 1e9)
        v.append(math.sqrt(lin.x ** 2 + lin.y ** 2 + lin.z ** 2) * 1e3)
    order = np.argsort(t, kind='stable')
    return np.asarray(t)[order], np.asarray(v)[order]


def fit_rate(t_s: 'npt.NDArray[np.float64]',
             volume_mm3: 'npt.NDArray[np.float64]') -> tuple[float | None, float | None]:
    """Least-squares slope of volume over time in mm³/min (None with fewer than 2 points)."""
    import numpy as np

    ok = np.isfinite(t_s) & np.isfinite(volume_mm3)
    if ok.sum() < 2 or np.ptp(t_s[ok]) <= 0:
        return None, None
    slope, intercept = np.polyfit(t_s[ok] / 60.0, volume_mm3[ok], 1)
    return float(slope), float(intercept)


def _controller_states(summary: dict) -> list[tuple[float, dict[str, str]]]:
    """(time s, key-values) of each /controller/state message."""
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.serialization import deserialize_message

    states = []
    for m in summary['kept'].get(TOPICS['controller'], []):
        for status in deserialize_message(m.data, DiagnosticArray).status:
            states.append((m.log_time_ns / 1e9, {kv.key: kv.value for kv in status.values}))
    return sorted(states, key=lambda item: item[0])


def _control_plot(title: str, command: 'Series', actual: 'Series', true_rate: 'Series',
                  camera_rate: 'Series', states: list[tuple[float, dict[str, str]]]) -> Any:
    """Plot the rate controller: set point and actual frequency; estimated and true rates."""
    import matplotlib.pyplot as plt
    import numpy as np

    def value(values: dict[str, str], key: str) -> float:
        try:
            return float(values.get(key, 'nan'))
        except ValueError:
            return float('nan')

    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True, constrained_layout=True)
    if command[0].size:
        end = max(float(actual[0][-1]) if actual[0].size else 0.0, float(command[0][-1]))
        ax1.step(np.append(command[0], end) / 60, np.append(command[1], command[1][-1]),
                 where='post', color='C3', lw=1.2, label='set point (/magnets/cmd_frequency_hz)')
    if actual[0].size:
        ax1.plot(actual[0] / 60, actual[1], color='C4', lw=0.8, label='actual frequency')
    t_state = np.array([t for t, _ in states])
    optimum = np.array([value(v, 'estimated_optimum_hz') for _, v in states])
    if states and np.isfinite(optimum).any():
        ax1.plot(t_state / 60, optimum, ':', color='k', lw=1, label='estimated optimum')
    ax1.set_ylabel('frequency (Hz)')
    ax1.set_title(title, fontsize=9)
    ax1.legend(loc='best', fontsize=8)
    ax1.grid(alpha=0.3)
    if true_rate[0].size:
        ax2.plot(true_rate[0] / 60, true_rate[1], color='C0', lw=1, label='true (simulator)')
    if camera_rate[0].size:
        ax2.plot(camera_rate[0] / 60, camera_rate[1], color='C1', lw=1,
                 label='camera estimate (rate_window_s)')
    measured = np.array([value(v, 'measured_rate_mm3_per_min') for _, v in states])
    if states and np.isfinite(measured).any():
        ax2.plot(t_state / 60, measured, '.', color='C2', ms=3,
                 label="controller's estimate (last measured point)")
    if states and states[-1][1].get('control_mode') == 'track':
        ax2.axhline(value(states[-1][1], 'target_rate_mm3_per_min'), color='C3', ls='--',
                    lw=1, label='target')
    ax2.axhline(0.0, color='0.5', lw=0.5)
    ax2.set_xlabel('simulated time (min)')
    ax2.set_ylabel('removal rate (mm³/min)')
    ax2.legend(loc='best', fontsize=8)
    ax2.grid(alpha=0.3)
    return fig


def _no_data(ax: 'Axes', what: str) -> None:
    ax.text(0.5, 0.5, f'no {what} in this log', ha='center', va='center',
            transform=ax.transAxes, color='0.4')


def run(args: argparse.Namespace) -> int:
    out = outputs.check_output_directory('-o', args.output, args.force)
    log, summary = read_log(args.log, keep_topics=TOPICS.values())
    failures: list[str] = []  # writes that failed after the checks (disk full, removed, ...)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        failures.append(f'cannot create {out}: {exc.strerror or exc}')

    def save(name: str, write: Callable[[Path], object]) -> None:
        if failures and not out.is_dir():
            return  # the directory could not be created: said once
        try:
            outputs.write_atomically(out / name, write, args.force)
        except OSError as exc:
            failures.append(outputs.write_error(out / name, exc))

    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import numpy as np

    s = settings(summary['parameters'])
    freq_set = '?' if s['frequency_hz'] is None else f'{s["frequency_hz"]:g}'
    flow_set = '?' if s['flow_rate_ml_per_h'] is None else f'{s["flow_rate_ml_per_h"]:g}'
    title = (f'{Path(args.log).name}: {freq_set} Hz, {flow_set} ml/h {s["agent"] or ""}'
             + ('' if summary['complete'] else ' (incomplete log)'))
    t_v, vol = _series(summary, TOPICS['volume'])
    t_c, cam = _series(summary, TOPICS['camera_volume'])
    v0 = float(vol[0]) if vol.size else (float(cam[0]) if cam.size else None)
    rate, icpt = fit_rate(t_v, vol)
    cam_rate, cam_icpt = fit_rate(t_c, cam)

    # 1. volume ratio (Fig. 7)
    fig, ax = plt.subplots(figsize=(7, 4.5), constrained_layout=True)
    if v0:
        if vol.size:
            ax.plot(t_v / 60, vol / v0, color='C0', lw=1.2, label='true volume (simulator)')
        if cam.size:
            ax.plot(t_c / 60, cam / v0, '.', color='C1', ms=3, alpha=0.6,
                    label='camera estimate')
        for r, c, color, name in ((rate, icpt, 'C0', 'true'), (cam_rate, cam_icpt, 'C3',
                                                                 'camera')):
            if r is not None and c is not None:  # fit_rate gives both or neither
                tt = np.array([0.0, max(np.max(t_v) if t_v.size else 0,
                                        np.max(t_c) if t_c.size else 0) / 60])
                ax.plot(tt, (c + r * tt) / v0, '--', color=color, lw=1,
                        label=f'fit ({name}): {r:+.3f} mm³/min')
        ax.legend(loc='best', fontsize=8)
    else:
        _no_data(ax, 'clot volume')
    ax.set_xlabel('simulated time (min)')
    ax.set_ylabel('clot volume ratio v/v₀ (–)')
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    save('volume_ratio.png', lambda path: fig.savefig(path, dpi=120, format='png'))
    plt.close(fig)

    # 2. removal rate
    t_r, r_true = _series(summary, TOPICS['rate'])
    t_rc, r_cam = _series(summary, TOPICS['camera_rate'])
    fig, ax = plt.subplots(figsize=(7, 4), constrained_layout=True)
    if r_true.size or r_cam.size or rate is not None:
        if r_true.size:
            ax.plot(t_r / 60, r_true, color='C0', lw=1, label='true (smoothed)')
        if r_cam.size:
            ax.plot(t_rc / 60, r_cam, color='C1', lw=1, label='camera estimate')
        if rate is not None:
            ax.axhline(rate, color='C3', ls='--', lw=1,
                       label=f'fitted mean {rate:+.3f} mm³/min')
        ax.axhline(0.0, color='0.5', lw=0.5)
        ax.legend(loc='best', fontsize=8)
    else:
        _no_data(ax, 'removal rate')
    ax.set_xlabel('simulated time (min)')
    ax.set_ylabel('removal rate (mm³/min, negative = shrinking)')
    ax.set_title(title, fontsize=9)
    ax.grid(alpha=0.3)
    save('removal_rate.png', lambda path: fig.savefig(path, dpi=120, format='png'))
    plt.close(fig)

    # 3. robot speed and magnet frequency
    t_s, speed = _speed(summary)
    t_f, freq = _series(summary, TOPICS['frequency'])
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 5.5), sharex=True, constrained_layout=True)
    if speed.size:
        ax1.plot(t_s, speed, color='C2', lw=0.5, alpha=0.5, label='robot speed |v| (samples)')
        steps_s = np.diff(t_s)
        steps_s = steps_s[steps_s > 0]  # two runs in one file (concatenated) repeat times
        if speed.size > 2 and np.ptp(t_s) > 2.0 and steps_s.size:
            # the head wobbles at the magnet frequency: a 1 s moving average shows the advance
            n = min(speed.size, max(1, int(round(1.0 / float(np.median(steps_s))))))
            avg = np.convolve(speed, np.ones(n) / n, mode='valid')
            ax1.plot(t_s[n - 1:], avg, color='k', lw=1.2, label='1 s moving average')
        ax1.legend(loc='best', fontsize=8)
    else:
        _no_data(ax1, TOPICS['twist'])
    ax1.set_ylabel('robot speed (mm/s)')
    ax1.set_title(title, fontsize=9)
    ax1.grid(alpha=0.3)
    if freq.size:
        ax2.plot(t_f, freq, color='C4', lw=1, label='magnet frequency (actual, ramped)')
        if s['frequency_hz'] is not None:
            ax2.axhline(s['frequency_hz'], color='0.5', ls=':', lw=1,
                        label=f'set point {s["frequency_hz"]:g} Hz')
        ax2.legend(loc='best', fontsize=8)
    else:
        _no_data(ax2, TOPICS['frequency'])
    ax2.set_xlabel('simulated time (s)')
    ax2.set_ylabel('rotation frequency (Hz)')
    ax2.grid(alpha=0.3)
    save('speed_frequency.png', lambda path: fig.savefig(path, dpi=120, format='png'))
    plt.close(fig)

    plots = ['volume_ratio.png', 'removal_rate.png', 'speed_frequency.png']
    t_cmd, cmd = _series(summary, TOPICS['command'])
    control = _controller_states(summary)
    if cmd.size or control:
        fig = _control_plot(title, (t_cmd, cmd), (t_f, freq), (t_r, r_true), (t_rc, r_cam),
                            control)
        save('control.png', lambda path: fig.savefig(path, dpi=120, format='png'))
        plt.close(fig)
        plots.append('control.png')

    result = {
        'log': str(args.log),
        'complete': summary['complete'],
        'start_s': summary['start_s'], 'end_s': summary['end_s'],
        'duration_s': summary['duration_s'],
        'settings': s,
        'initial_volume_mm3': float(vol[0]) if vol.size else None,
        'final_volume_mm3': float(vol[-1]) if vol.size else None,
        'fitted_removal_rate_mm3_per_min': rate,
        'camera_initial_volume_mm3': float(cam[0]) if cam.size else None,
        'camera_final_volume_mm3': float(cam[-1]) if cam.size else None,
        'camera_fitted_removal_rate_mm3_per_min': cam_rate,
        'mean_speed_mm_per_s': float(np.mean(speed)) if speed.size else None,
        'mean_frequency_hz': float(np.mean(freq)) if freq.size else None,
        'plots': plots,
        'topics': contract_json(summary)['topics'],
    }
    save('summary.json', lambda path: path.write_text(json.dumps(result, indent=2) + '\n'))

    def f(value: Any, spec: str = '.3f', unit: str = '') -> str:
        return 'n/a' if value is None else f'{value:{spec}}{unit}'
    text = [
        f'run log          {args.log}' + ('' if summary['complete'] else
                                           '  (INCOMPLETE: ' + '; '.join(log.problems) + ')'),
        f'simulated time   {f(summary["start_s"])} s to {f(summary["end_s"])} s '
        f'({f(summary["duration_s"])} s)',
        f'frequency        {f(s["frequency_hz"], "g", " Hz")} (set point)',
        f'flow             {f(s["flow_rate_ml_per_h"], "g", " ml/h")} {s["agent"] or ""}',
        f'clot volume      {f(result["initial_volume_mm3"])} -> '
        f'{f(result["final_volume_mm3"])} mm3 (true)',
        f'camera volume    {f(result["camera_initial_volume_mm3"])} -> '
        f'{f(result["camera_final_volume_mm3"])} mm3 (estimated)',
        f'removal rate     {f(rate, "+.4f")} mm3/min (fit, true), '
        f'{f(cam_rate, "+.4f")} mm3/min (fit, camera)',
        f'mean speed       {f(result["mean_speed_mm_per_s"])} mm/s',
        f'mean frequency   {f(result["mean_frequency_hz"])} Hz (actual)',
        'plots            ' + ', '.join(result['plots']),
    ]
    save('summary.txt', lambda path: path.write_text('\n'.join(text) + '\n'))
    print('\n'.join(text))
    if failures:
        sys.stdout.flush()
        more = f' (and {len(failures) - 1} more)' if len(failures) > 1 else ''
        raise UserError(f'{failures[0]}{more}; the summary is printed above')
    print(f'report written to {out}/')
    return 0
