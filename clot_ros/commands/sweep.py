"""``clot-ros sweep``: removal rate vs actuation frequency (the paper's Fig. 9).

``clot-ros sweep --freqs 20:45:1 --duration-s 8 --trials 6 --json`` prints one JSON object
``{"points": [{"frequency_hz", "removal_rate_mm3_per_min", "removal_rate_sd"}, ...], ...}``
(rate negative = clot shrinking; sd over the trials, 0 for one trial). Trial k of every
frequency uses the clot drawn from seed S + k. ``--plot PNG`` draws the curve with error bars
(``--force`` to replace an existing file). Inputs are bounded (clot_ros.commands._limits) and
outputs checked (clot_ros.commands._outputs) before the first simulation; Ctrl-C prints the
finished frequencies and exits 130; a plot that cannot be written still prints the sweep, then
exits 2. ``--integration averaged`` (default) or ``full`` (clot_ros.physics.averaging);
trials run in this process or on Dask (``--workers``, ``--scheduler``:
clot_ros.commands._parallel), with the same results whatever the number of workers.
"""

import argparse
import json
import math
import sys
from typing import TYPE_CHECKING, Any

from clot_ros.cli import UserError
from clot_ros.commands import _limits as limits
from clot_ros.commands import _outputs as outputs
from clot_ros.commands import _parallel as parallel

if TYPE_CHECKING:  # imported when the command runs (the CLI starts without them)
    from pathlib import Path

    from clot_ros.physics.experiments import SweepPoint

PLOT_DPI = 150


def parse_frequencies(text: str) -> list[float]:
    """``A:B:STEP`` (inclusive) or a comma-separated list of frequencies in Hz (bounded)."""
    try:
        if ':' in text:
            parts = [float(p) for p in text.split(':')]
            if len(parts) != 3:
                raise ValueError
            start, stop, step = parts
            if not (step > 0 and stop >= start and all(math.isfinite(v) for v in parts)):
                raise UserError(f'--freqs {text!r}: need START <= STOP and STEP > 0')
            count = limits.grid_size(start, stop, step)
            if count > limits.MAX_FREQUENCY_POINTS:  # before the grid is built in memory
                raise UserError(f'--freqs {text!r}: {limits.count_text(count)} frequencies, '
                                f'above the limit of {limits.MAX_FREQUENCY_POINTS}')
            from clot_ros.physics.experiments import frequency_grid
            values = frequency_grid(start, stop, step)
        else:
            values = [float(p) for p in text.split(',') if p.strip()]
    except ValueError as exc:
        raise UserError(f'--freqs {text!r}: expected A:B:STEP or f1,f2,... (Hz)') from exc
    if not values or not all(math.isfinite(v) for v in values):
        raise UserError(f'--freqs {text!r}: no valid frequencies')
    limits.check_frequencies('--freqs', text, values)
    return values


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--freqs', required=True, metavar='A:B:STEP',
                        help='frequencies in Hz: START:STOP:STEP (inclusive) or f1,f2,... '
                             f'(at most {limits.MAX_FREQUENCY_POINTS}, |f| <= '
                             f'{limits.MAX_FREQUENCY_HZ:g} Hz)')
    parser.add_argument('--duration-s', type=float, required=True, metavar='T',
                        help=f'simulated seconds per trial (at most {limits.MAX_DURATION_S:g})')
    parser.add_argument('--trials', type=int, default=1, metavar='N',
                        help=f'trials (clots) per frequency (default 1, at most '
                             f'{limits.MAX_TRIALS})')
    parser.add_argument('--seed', type=int, default=0, metavar='S',
                        help='seed of the first trial (default 0; 0 <= S + trials - 1 < 2**32)')
    parser.add_argument('--flow-rate-ml-per-h', type=float, default=None, metavar='Q',
                        help="pump flow (default: the paper's, config validation)")
    parser.add_argument('--lytic-concentration-iu-per-ml', type=float, default=0.0,
                        metavar='C', help='streptokinase in the flow (default 0: saline)')
    parser.add_argument('--config', default=None, metavar='RIG_YAML',
                        help='rig model file (default: config/rig.yaml)')
    parser.add_argument('--json', action='store_true', help='print one JSON object')
    parser.add_argument('--plot', default=None, metavar='PNG',
                        help='write a Fig. 9-like plot (format from the extension: png, pdf, '
                             'svg, ...)')
    parser.add_argument('--force', action='store_true', help='replace an existing --plot file')
    parser.add_argument('--quiet', action='store_true', help='no progress bar')
    add_integration_argument(parser)
    parallel.add_arguments(parser)


def add_integration_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--integration', choices=('averaged', 'full'), default='averaged',
                        help='averaged: orbit averages advance the clot in large steps '
                             '(default, docs/model.md); full: every step integrated')


def run(args: argparse.Namespace) -> int:
    from clot_ros.physics import experiments
    from clot_ros.physics.config import load_rig_config
    from clot_ros.schema import ConfigError

    # Every input and output is checked before the first simulation.
    frequencies = parse_frequencies(args.freqs)
    limits.check_duration('--duration-s', args.duration_s)
    limits.check_trials('--trials', args.trials)
    simulations = len(frequencies) * args.trials
    if simulations > limits.MAX_SIMULATIONS:
        raise UserError(f'--freqs {args.freqs!r} x --trials {args.trials}: {simulations} '
                        f'simulations, above the limit of {limits.MAX_SIMULATIONS}')
    limits.check_seed('--seed', args.seed, args.trials)
    plot = None
    if args.plot is not None:
        plot = outputs.check_output_file('--plot', args.plot, args.force, outputs.plot_formats())
    try:
        config = load_rig_config(args.config)
    except ConfigError as exc:
        raise UserError(str(exc)) from exc
    flow = (config.validation.flow_rate_ml_per_h if args.flow_rate_ml_per_h is None
            else args.flow_rate_ml_per_h)
    if not (math.isfinite(flow) and flow >= 0):
        raise UserError('--flow-rate-ml-per-h must be >= 0')
    if not (math.isfinite(args.lytic_concentration_iu_per_ml)
            and args.lytic_concentration_iu_per_ml >= 0):
        raise UserError('--lytic-concentration-iu-per-ml must be >= 0')
    trials = experiments.sweep_trials(frequencies, args.duration_s, args.trials, args.seed,
                                      flow, args.lytic_concentration_iu_per_ml,
                                      args.integration)
    results: list[Any] = [None] * len(trials)
    points: list[SweepPoint] = []

    def finished() -> list['SweepPoint']:
        """Return the points whose trials have all finished (in sweep order)."""
        n = args.trials
        done = [f for i, f in enumerate(frequencies)
                if all(r is not None for r in results[i * n:(i + 1) * n])]
        return experiments.sweep_points(
            done, n, [results[frequencies.index(f) * n + k] for f in done for k in range(n)])

    # Trials are independent (trial k uses seed + k): a Ctrl-C or a lost cluster keeps and
    # prints the finished frequencies; a Ctrl-C takes effect between compiled calls.
    try:
        with parallel.pool_from_args(args, 'sweep') as pool:
            for index, trial_result in pool.run(experiments.run_trial_of,
                                                [(config, t) for t in trials]):
                results[index] = trial_result
    except (KeyboardInterrupt, parallel.ClusterLost) as exc:
        points = finished()
        _print(_result(points, args, flow, interrupted=True), points, args)
        if isinstance(exc, parallel.ClusterLost):
            raise
        raise KeyboardInterrupt(f'{len(points)} of {len(frequencies)} frequencies done'
                                + (', their results printed' if points else '')) from None
    points = experiments.sweep_points(frequencies, args.trials, results)
    result = _result(points, args, flow)
    error = None
    if plot is not None:
        try:
            _plot(points, args, flow, plot)
            result['plot'] = args.plot
        except OSError as exc:
            error = outputs.write_error(plot, exc)
        except KeyboardInterrupt:
            _print(result, points, args)
            raise KeyboardInterrupt(f'{args.plot} not written, the sweep printed') from None
    _print(result, points, args)
    if error is not None:
        raise UserError(f'{error} (the sweep is printed above)')
    return 0


def _result(points: list['SweepPoint'], args: argparse.Namespace, flow: float,
            interrupted: bool = False) -> dict[str, Any]:
    result: dict[str, Any] = {
        'points': [p.as_json() for p in points], 'duration_s': args.duration_s,
        'trials': args.trials, 'seed': args.seed, 'flow_rate_ml_per_h': flow,
        'lytic_concentration_iu_per_ml': args.lytic_concentration_iu_per_ml,
        'integration': args.integration}
    if interrupted:
        result['interrupted'] = True
    return result


def _print(result: dict[str, Any], points: list['SweepPoint'], args: argparse.Namespace) -> None:
    if args.json:
        print(json.dumps(result), flush=True)
        return
    print(f'{"frequency_hz":>12} {"removal_mm3_per_min":>20} {"sd":>8}')
    for p in points:
        print(f'{p.frequency_hz:12.2f} {p.removal_rate_mm3_per_min:20.4f} '
              f'{p.removal_rate_sd:8.4f}')
    sys.stdout.flush()
    if 'plot' in result:
        print(f'plot: {result["plot"]}', file=sys.stderr)


def _plot(points: list['SweepPoint'], args: argparse.Namespace, flow: float,
          path: 'Path') -> None:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    ax.errorbar([p.frequency_hz for p in points], [p.removal_rate_mm3_per_min for p in points],
                yerr=[p.removal_rate_sd for p in points], fmt='o-', capsize=3,
                label=f'model ({args.trials} trial{"s" if args.trials > 1 else ""}, '
                      f'{args.duration_s:g} s each)')
    from clot_ros.physics import paper
    trials = paper.REPRESENTATIVE_TRIALS_MM3_PER_MIN
    ax.plot(list(trials), list(trials.values()), 's', color='tab:red',
            label='paper, representative trials (Figs. 6-8)')
    ax.errorbar([paper.RUBBING_FREQUENCY_HZ], [paper.RUBBING_MEAN_MM3_PER_MIN],
                yerr=[paper.RUBBING_SD_MM3_PER_MIN], fmt='D', color='tab:purple', capsize=4,
                label=f'paper, Table I (n = {paper.TABLE_I_TRIALS})')
    ax.plot([paper.SIMULATION_PEAK_HZ], [paper.SIMULATION_PEAK_MM3_PER_MIN], '*',
            markersize=12, color='tab:green', label='paper, simulation peak (Fig. 4)')
    ax.axhline(0.0, color='0.6', linewidth=0.8)
    ax.set_xlabel('actuation frequency (Hz)')
    ax.set_ylabel('removal rate (mm³/min)')
    ax.set_title(f'Removal rate vs frequency, flow {flow:g} ml/h')
    ax.legend(fontsize=8)
    fig.tight_layout()
    fmt = path.suffix[1:].lower()
    try:
        outputs.write_atomically(
            path, lambda temporary: fig.savefig(temporary, dpi=PLOT_DPI, format=fmt),
            args.force)
    finally:
        plt.close(fig)
