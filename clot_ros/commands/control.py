"""``clot-ros control``: the rate controller against the model, offline (no DDS).

``clot-ros control --mode seek --seed S --duration-s 1800 [--json] [--plot seek.png]`` runs
:class:`clot_ros.control.RateController` — the class the ``rate_controller`` node runs — in a
closed loop with the rig physics and the virtual camera, tick by tick as sim_node does
(:func:`clot_ros.rig.offline.run_closed_loop`), so the same seed and inputs give the node's
set points. The magnets start from rest toward ``--start-frequency-hz`` (magnet_driver's
default); the controller starts from where they settle. ``--param NAME=VALUE`` sets any other
rate_controller parameter (docs/nodes.md: rate_controller). Text output: one line per set-point
change, then a summary; ``--json`` one object (``set_points``, ``converged_at_s``,
``removed_mm3``, ``final_state``, ...). Progress on stderr (``--quiet``: none).
"""

import argparse
import json
import sys
from typing import TYPE_CHECKING, Any

from clot_ros.cli import UserError
from clot_ros.commands import _limits as limits
from clot_ros.commands import _outputs as outputs

if TYPE_CHECKING:
    from pathlib import Path

    from clot_ros.rig.offline import ClosedLoopRun

MAX_CONTROL_DURATION_S = 86_400.0  # one simulated day (~20 min of CPU)
PLOT_DPI = 150


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--mode', required=True, choices=('seek', 'track'),
                        help='seek: find and hold the fastest removal; track: hold --target-rate')
    parser.add_argument('--seed', type=int, default=0, metavar='S',
                        help="the clot's seed (robot_sim's and the camera's), default 0")
    parser.add_argument('--duration-s', type=float, required=True, metavar='T',
                        help=f'simulated seconds (at most {MAX_CONTROL_DURATION_S:g})')
    parser.add_argument('--target-rate', type=float, default=None, metavar='R',
                        help='track: target removal rate in mm3/min, negative = shrinking '
                             '(default: the parameter target_rate_mm3_per_min)')
    parser.add_argument('--start-frequency-hz', type=float, default=None, metavar='F',
                        help="magnet_driver's set point before the controller acts "
                             '(default: its frequency_hz default)')
    parser.add_argument('--flow-rate-ml-per-h', type=float, default=None, metavar='Q',
                        help="saline flow (default: syringe_pump's flow_rate_ml_per_h)")
    parser.add_argument('--param', action='append', default=[], metavar='NAME=VALUE',
                        help='another rate_controller parameter (repeatable)')
    parser.add_argument('--config', default=None, metavar='RIG_YAML',
                        help='rig model file (default: config/rig.yaml)')
    parser.add_argument('--json', action='store_true', help='print one JSON object')
    parser.add_argument('--plot', default=None, metavar='PNG',
                        help='plot set point, actual frequency and volumes (png, pdf, svg)')
    parser.add_argument('--force', action='store_true', help='replace an existing --plot file')
    parser.add_argument('--quiet', action='store_true', help='no progress bar')


def _controller_settings(args: argparse.Namespace) -> Any:
    from dataclasses import fields

    from clot_ros.control.controller import check_config
    from clot_ros.input_files import load_yaml
    from clot_ros.rig.parameters import RateControllerParameters
    from clot_ros.schema import ConfigError, check_value, settings_of

    values: dict[str, Any] = {'control_mode': args.mode}
    if args.target_rate is not None:
        values['target_rate_mm3_per_min'] = args.target_rate
    known = settings_of(RateControllerParameters)
    for item in args.param:
        name, sep, text = item.partition('=')
        if not sep or name not in known:
            raise UserError(f'--param {item!r}: expected NAME=VALUE with NAME one of '
                            + ', '.join(f.name for f in fields(RateControllerParameters)))
        if name == 'control_mode':
            raise UserError('--param control_mode: use --mode')
        try:
            values[name] = load_yaml(text, f'--param {name}')
        except ConfigError as exc:
            raise UserError(str(exc)) from None
    checked = {}
    for name, value in values.items():
        hint, _field, meta = known[name]
        option = '--target-rate' if name == 'target_rate_mm3_per_min' and \
            args.target_rate is not None else '--param'
        value, reason = check_value(name, hint, value, meta)
        if reason is not None:
            raise UserError(f'{option}: {reason}')
        checked[name] = value
    config = RateControllerParameters(**checked)
    reason = check_config(config)
    if reason is not None:
        raise UserError(f'--param: {reason}')
    return config


def run(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from clot_ros.camera.config import load_camera_config
    from clot_ros.commands._progress import ProgressBar
    from clot_ros.physics.config import load_rig_config
    from clot_ros.rig.offline import run_closed_loop
    from clot_ros.rig.parameters import (
        SEED_MAX,
        MagnetDriverParameters,
        SyringePumpParameters,
    )
    from clot_ros.schema import ConfigError, check_value, settings_of

    if not args.duration_s > 0.0:
        raise UserError('--duration-s must be > 0')
    limits.check_at_most('--duration-s', args.duration_s, MAX_CONTROL_DURATION_S, ' s')
    if not 0 <= args.seed <= SEED_MAX:
        raise UserError(f'--seed {args.seed} is out of range [0, {SEED_MAX}]')
    controller = _controller_settings(args)
    plot = None
    if args.plot is not None:
        plot = outputs.check_output_file('--plot', args.plot, args.force, outputs.plot_formats())
    try:
        rig = load_rig_config(args.config)
        camera, estimator = load_camera_config(rig=rig)
    except ConfigError as exc:
        raise UserError(str(exc)) from exc
    driver = MagnetDriverParameters(magnet_distance_m=rig.magnets.distance_m)
    pump = SyringePumpParameters()
    for option, schema, name, value in (
            ('--start-frequency-hz', MagnetDriverParameters, 'frequency_hz',
             args.start_frequency_hz),
            ('--flow-rate-ml-per-h', SyringePumpParameters, 'flow_rate_ml_per_h',
             args.flow_rate_ml_per_h)):
        if value is not None:
            hint, _field, meta = settings_of(schema)[name]
            reason = check_value(name, hint, value, meta)[1]
            if reason is not None:
                raise UserError(f'{option}: {reason}')
    start = driver.frequency_hz if args.start_frequency_hz is None else args.start_frequency_hz
    flow = pump.flow_rate_ml_per_h if args.flow_rate_ml_per_h is None \
        else args.flow_rate_ml_per_h
    camera = replace(camera, seed=args.seed)  # as sim_node's -p seed:=S
    bar = ProgressBar('control', enabled=not args.quiet)
    result = run_closed_loop(rig, camera, estimator, controller, args.seed, args.duration_s,
                             start, driver.ramp_hz_per_s, flow,
                             progress=lambda t, total: bar(int(t), int(total)))
    bar.close()
    error = None
    if plot is not None:
        try:
            plot_run(result, plot, args.force, f'clot-ros control --mode {args.mode} '
                     f'--seed {args.seed}')
        except OSError as exc:
            error = outputs.write_error(plot, exc)
    _print(result, args)
    if error is not None:
        raise UserError(f'{error} (the run is printed above)')
    return 0


def _print(result: 'ClosedLoopRun', args: argparse.Namespace) -> None:
    if args.json:
        out = result.as_json()
        out['mode'] = args.mode
        if args.plot is not None:
            out['plot'] = args.plot
        print(json.dumps(out), flush=True)
        return
    print(f'{"time_s":>8} {"set_point_hz":>12}')
    for t, f in result.set_points:
        print(f'{t:8.1f} {f:12.3f}')
    state = result.final_state
    converged = ('never' if result.converged_at_s is None
                 else f'at {result.converged_at_s:.1f} s')
    print(f'converged {converged}; phase {state.get("phase")}, set point '
          f'{state.get("set_point_hz")} Hz, estimated optimum {state.get("estimated_optimum_hz")}'
          f' Hz; removed {result.removed_mm3:.3f} mm3 of {result.initial_volume_mm3:.3f} in '
          f'{result.duration_s:g} s')
    sys.stdout.flush()


def plot_run(result: 'ClosedLoopRun', path: 'Path', force: bool, title: str) -> None:
    """Plot the set point and actual frequency, and the true and camera volumes."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    import numpy as np

    fig, (top, bottom) = plt.subplots(2, 1, figsize=(7.5, 6.0), sharex=True,
                                      constrained_layout=True)
    t = np.asarray(result.times_s) / 60.0
    steps_t = [0.0] + [s / 60.0 for s, _ in result.set_points] + [t[-1]]
    steps_f = [result.set_points[0][1] if result.set_points else np.nan] + \
        [f for _, f in result.set_points]
    steps_f.append(steps_f[-1])
    top.step(steps_t, steps_f, where='post', color='C3', label='set point')
    top.plot(t, result.frequency_hz, color='C0', lw=0.8, label='actual')
    top.set_ylabel('frequency (Hz)')
    top.legend(fontsize=8)
    top.set_title(title)
    bottom.plot(t, result.true_volume_mm3, color='C0', label='true volume')
    bottom.plot(t, result.camera_volume_mm3, '.', color='C1', ms=2, label='camera estimate')
    bottom.set_xlabel('simulated time (min)')
    bottom.set_ylabel('clot volume (mm³)')
    bottom.legend(fontsize=8)
    fmt = path.suffix[1:].lower()
    try:
        outputs.write_atomically(
            path, lambda temporary: fig.savefig(temporary, dpi=PLOT_DPI, format=fmt), force)
    finally:
        plt.close(fig)
