"""``clot-ros calibrate``: fit the model's free coefficients to measured data.

Fits ζ_x to a step-out frequency and the clot-contact coefficients to removal rates at several
frequencies (clot_ros.physics.calibration): under the default ``clot.contact_model: paper``
the placement, k_bc, χ0, χ1 and κ; under ``mechanisms`` (``--config
config/rig_mechanisms.yaml``) the clot's E, μ, σ and ε_r inside their physical ranges
(``calibration.*_bounds``). Targets default to
the paper's (config ``calibration``); ``--targets FILE`` (YAML or JSON) gives a lab's own:

    frequencies_hz: [20, 25, 30, 35, 40, 45]
    removal_rate_mm3_per_min: [0, 0, -0.23, -0.834, -0.315, 0]
    weights: [1, 1, 1, 1, 1, 1]        # optional
    step_out_hz: 67.3                  # optional (omit to keep zeta_x)
    combined:                          # optional: rubbing + lytic (combined therapy)
      - {frequency_hz: 35, lytic_concentration_iu_per_ml: 15000, removal_rate_mm3_per_min: -1.1}

With ``combined`` targets the synergy γ (``lysis.rubbing_synergy``, docs/model.md) is fitted
after the other coefficients; a file with only ``combined`` fits γ alone.

With ``--trials N`` the fit uses the clots of seeds ``validation.seed`` ... + N - 1 (the shipped
calibration: seeds 0-5), never the held-out clots of ``clot-ros validate``
(``validation.heldout_seed``, refused if they overlap); ``--trials 0`` fits the nominal clot.
The report names them (``seeds``, empty for the nominal clot).

Prints the fitted values (JSON with ``--json``); ``--output RIG_YAML`` writes a copy of the
input configuration with them (comments kept; an existing file only with ``--force``). The
shipped config/rig.yaml is the output of ``clot-ros calibrate --output config/rig.yaml
--force`` on the paper's data; config/rig_mechanisms.yaml's calibrated values are the output
of ``clot-ros calibrate --config config/rig_mechanisms.yaml --targets
config/calibration_targets_measured.yaml --trials 6 --output config/rig_mechanisms.yaml
--force`` (docs/model.md). An overlay input (``extends``) gives an overlay output: fitted keys
it lacks are added, its base stays the same file. Inputs are bounded and the output checked
before the fit starts; if the output cannot be written after all, the fitted values are still
printed and the configuration is saved to a file in the temporary directory (named in the
error, exit 2).
"""

import argparse
import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

from clot_ros.cli import UserError
from clot_ros.commands import _limits as limits
from clot_ros.commands import _outputs as outputs
from clot_ros.commands import _parallel as parallel

if TYPE_CHECKING:  # imported when the command runs (the CLI starts without them)
    from clot_ros.physics.calibration import CalibrationTargets, CombinedTarget
    from clot_ros.physics.config import RigConfig
    from clot_ros.physics.validation import ClotSet


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--config', default=None, metavar='RIG_YAML',
                        help='starting configuration (default: config/rig.yaml)')
    parser.add_argument('--targets', default=None, metavar='FILE',
                        help="target data (YAML/JSON); default: the paper's")
    parser.add_argument('--duration-s', type=float, default=None, metavar='T',
                        help='simulated seconds per removal trial (default: config; at most '
                             f'{limits.MAX_DURATION_S:g})')
    parser.add_argument('--max-evaluations', type=int, default=None, metavar='N',
                        help='objective evaluations of the removal fit (default: config; at '
                             f'most {limits.MAX_EVALUATIONS})')
    parser.add_argument('--trials', type=int, default=0, metavar='N',
                        help='fit the mean of N clots, seeds validation.seed ... + N - 1 (never '
                             'the held-out clots of validate; default 0: the nominal '
                             'clot, no clot-to-clot variability; fast; at most '
                             f'{limits.MAX_TRIALS})')
    parser.add_argument('--search', type=int, default=None, metavar='N',
                        help='global stage: evaluate N Halton starting points before the simplex '
                             '(default: config calibration.search_points; at most '
                             f'{limits.MAX_SEARCH_POINTS})')
    parser.add_argument('--output', default=None, metavar='RIG_YAML',
                        help='write the calibrated configuration here (.yaml/.yml)')
    parser.add_argument('--force', action='store_true',
                        help='replace an existing --output file (e.g. the --config itself)')
    parser.add_argument('--json', action='store_true', help='print one JSON object')
    parser.add_argument('--quiet', action='store_true', help='no progress output')
    from clot_ros.commands.sweep import add_integration_argument
    add_integration_argument(parser)
    parallel.add_arguments(parser)


def _load_targets(path: str | None, config: 'RigConfig'
                  ) -> tuple['CalibrationTargets | None', bool, list['CombinedTarget']]:
    """Return (removal targets or None, fit the step-out?, combined-therapy targets)."""
    from clot_ros.physics.calibration import CalibrationTargets
    from clot_ros.schema import ConfigError, read_yaml_mapping

    base = CalibrationTargets.from_config(config)
    if path is None:
        return base, True, []
    try:
        raw = read_yaml_mapping(Path(path))
    except ConfigError as exc:
        raise UserError(str(exc)) from exc
    known = {'frequencies_hz', 'removal_rate_mm3_per_min', 'weights', 'step_out_hz',
             'combined'}
    unknown = set(raw) - known
    if unknown:
        raise UserError(f'{path}: unknown key {sorted(unknown)[0]}')
    combined = _combined_targets(path, raw.get('combined', []))
    if 'combined' in raw and not set(raw) & (known - {'combined'}):
        if not combined:
            raise UserError(f'{path}: combined is empty and nothing else is given: nothing '
                            'to fit')
        return None, False, combined
    try:
        freqs = tuple(float(v) for v in raw['frequencies_hz'])
        rates = tuple(float(v) for v in raw['removal_rate_mm3_per_min'])
        weights = tuple(float(v) for v in raw.get('weights', [1.0] * len(freqs)))
        step_out = raw.get('step_out_hz')
        step_out_hz = base.step_out_hz if step_out is None else float(step_out)
        targets = CalibrationTargets(freqs, rates, weights, step_out_hz,
                                     base.negligible_target, base.negligible_weight,
                                     base.peak_weight, base.peak_window_hz,
                                     base.peak_margin)
    except (KeyError, TypeError, ValueError) as exc:
        raise UserError(f'{path}: {exc}') from exc
    return targets, step_out is not None, combined


def _combined_targets(path: str, raw: object) -> list['CombinedTarget']:
    from clot_ros.physics.calibration import CombinedTarget

    if not isinstance(raw, list):
        raise UserError(f'{path}: combined must be a list of targets')
    known = {'frequency_hz', 'lytic_concentration_iu_per_ml', 'removal_rate_mm3_per_min',
             'weight'}
    targets = []
    for i, entry in enumerate(raw):
        where = f'{path}: combined[{i}]'
        if not isinstance(entry, dict):
            raise UserError(f'{where}: expected a mapping of {", ".join(sorted(known))}')
        unknown = set(entry) - known
        if unknown:
            raise UserError(f'{where}: unknown key {sorted(unknown)[0]}')
        try:
            targets.append(CombinedTarget(
                float(entry['frequency_hz']), float(entry['lytic_concentration_iu_per_ml']),
                float(entry['removal_rate_mm3_per_min']), float(entry.get('weight', 1.0))))
        except KeyError as exc:
            raise UserError(f'{where}: missing {exc.args[0]}') from None
        except (TypeError, ValueError) as exc:
            raise UserError(f'{where}: {exc}') from None
    return targets


def _fitted_clots(config: 'RigConfig', trials: int) -> 'ClotSet | None':
    """Return the clots a fit of ``trials`` trials uses (None: the nominal clot).

    They must not include the held-out clots of ``clot-ros validate`` (config validation).
    """
    from clot_ros.physics.validation import ClotSet

    if trials <= 0:
        return None
    v = config.validation
    clots, heldout = ClotSet(v.seed, trials), ClotSet(v.heldout_seed, v.heldout_trials)
    limits.check_seed('validation.seed (config)', v.seed, trials)
    if clots.overlaps(heldout):
        raise UserError(f'--trials {trials}: the fit would use the clots of {clots.text()}, '
                        f'which include held-out clots ({heldout.text()}, '
                        'validation.heldout_seed): use fewer trials or move the held-out set')
    return clots


def run(args: argparse.Namespace) -> int:
    import sys

    from clot_ros.physics import calibration
    from clot_ros.physics.config import EXTENDS_KEY, default_config_path, load_rig_config
    from clot_ros.schema import ConfigError, read_yaml_mapping

    # Every input and output is checked before the first simulation.
    try:
        config = load_rig_config(args.config)
    except ConfigError as exc:
        raise UserError(str(exc)) from exc
    targets, fit_step_out, combined = _load_targets(args.targets, config)
    where = args.targets or 'the targets'
    frequencies = [*(targets.frequencies_hz if targets else ()),
                   *(c.frequency_hz for c in combined)]
    limits.check_frequencies(f'{where}: frequencies_hz', ','.join(
        f'{f:g}' for f in frequencies), frequencies)
    duration = config.calibration.duration_s if args.duration_s is None else args.duration_s
    limits.check_duration('--duration-s' if args.duration_s is not None
                          else 'calibration.duration_s (config)', duration)
    evaluations = (config.calibration.max_evaluations if args.max_evaluations is None
                   else args.max_evaluations)
    if evaluations < 1:
        raise UserError('--max-evaluations must be >= 1')
    limits.check_at_most('--max-evaluations', evaluations, limits.MAX_EVALUATIONS)
    search = config.calibration.search_points if args.search is None else args.search
    if search < 0:
        raise UserError('--search must be >= 0')
    limits.check_at_most('--search', search, limits.MAX_SEARCH_POINTS)
    limits.check_trials('--trials', args.trials, minimum=0)
    clots = _fitted_clots(config, args.trials)
    output, source, source_text, original_text, overlay = None, Path(), '', '', False
    if args.output is not None:
        output = outputs.check_output_file('--output', args.output, args.force,
                                           outputs.YAML_SUFFIXES)
        source = Path(args.config) if args.config else default_config_path()
        source_text = original_text = source.read_text()
        # an overlay (``extends``) holds only the keys that differ: fitted keys it lacks are
        # added, and its base stays the same file from the output's folder
        overlay = EXTENDS_KEY in read_yaml_mapping(source)
        if overlay:
            source_text = calibration.rebase_overlay(source_text, source, output)
        keys = [k for k in calibration.fitted_keys(config)
                if (fit_step_out or k != 'hydrodynamics.zeta_x')
                and (targets is not None or k == calibration.SYNERGY_KEY)
                and (combined or k != calibration.SYNERGY_KEY)]
        try:  # the copy must hold every fitted key: find out now, not after the fit
            calibration.write_values(source_text, dict.fromkeys(keys, 0.0), overlay)
        except KeyError as exc:
            raise UserError(f'--output: {source}: {exc.args[0]}') from None
    total = evaluations + search + 1
    best = [0, math.inf]  # evaluations so far, best objective

    redraw = sys.stderr.isatty()  # else (a file, a pipe): a line per evaluation

    def progress(count: int, value: float) -> None:
        best[0], best[1] = count, min(best[1], value)
        if not args.quiet:
            text = f'calibrate: evaluation {count}/{total}, objective {value:.4g}'
            sys.stderr.write(f'\r{text}   ' if redraw else text + '\n')
            sys.stderr.flush()

    # Ctrl-C takes effect when the simulation under way returns (at most about a second:
    # limits.MAX_DURATION_S); the fit is then lost, but not silently.
    try:
        with parallel.pool_from_args(args, 'calibrate') as pool:
            result = calibration.calibrate(
                config, targets, duration, evaluations, fit_step_out=fit_step_out,
                progress=progress, trials=args.trials, search_points=search,
                runner=pool.trial_runner(progress=False), integration=args.integration,
                combined=combined)
    except KeyboardInterrupt:
        if not args.quiet and redraw:
            sys.stderr.write('\n')
        raise KeyboardInterrupt(f'after {best[0]} evaluations, best objective {best[1]:.4g}; '
                                'nothing fitted' + (', nothing written' if output else '')
                                ) from None
    if not args.quiet and redraw:
        sys.stderr.write('\n')
    report: dict[str, Any] = {
        'seeds': [] if clots is None else list(range(clots.seed, clots.last_seed + 1)),
        'values': result.values,
        'step_out_hz': result.step_out_hz,
        'rates': [{'frequency_hz': f, 'target_mm3_per_min': t, 'model_mm3_per_min': m}
                  for f, t, m in zip(targets.frequencies_hz if targets else (),
                                     targets.removal_rate_mm3_per_min if targets else (),
                                     result.rates_mm3_per_min)],
        'combined': [{'frequency_hz': c.frequency_hz,
                      'lytic_concentration_iu_per_ml': c.lytic_concentration_iu_per_ml,
                      'target_mm3_per_min': c.removal_rate_mm3_per_min,
                      'model_mm3_per_min': m}
                     for c, m in zip(combined, result.combined_rates_mm3_per_min)],
        'integration': args.integration,
        'residual': result.residual,
        'evaluations': result.evaluations,
        'duration_s': duration,
        'trials': args.trials,
        'search_points': search,
    }
    error = None
    if output is not None:
        text = calibration.write_values(source_text, result.values, overlay)
        try:
            outputs.write_text_atomically(output, text, args.force)
            report['output'] = args.output
        except OSError as exc:
            error = outputs.write_error(output, exc)
            if overlay:  # the copy in the temporary directory names its base absolutely
                text = calibration.write_values(
                    calibration.rebase_overlay(original_text, source, None), result.values,
                    overlay)
            fallback = outputs.fallback_file('clot-ros-calibrate-', '.yaml', text)
            if fallback is not None:
                report['fallback_output'] = str(fallback)
                error += f'; the calibrated configuration was saved to {fallback} instead'
    if args.json:
        print(json.dumps(report))
    else:
        for key, value in result.values.items():
            print(f'{key}: {value:.6g}')
        print(f'step-out: {result.step_out_hz:.2f} Hz')
        print('fitted on: ' + ('the nominal clot (--trials 0: no clot-to-clot variability)'
                               if clots is None else f'the mean of the clots of {clots.text()}'))
        for row in report['rates']:
            print(f'{row["frequency_hz"]:6.1f} Hz  target {row["target_mm3_per_min"]:8.3f}  '
                  f'model {row["model_mm3_per_min"]:8.3f} mm3/min')
        for row in report['combined']:
            print(f'{row["frequency_hz"]:6.1f} Hz + {row["lytic_concentration_iu_per_ml"]:g} '
                  f'IU/ml  target {row["target_mm3_per_min"]:8.3f}  '
                  f'model {row["model_mm3_per_min"]:8.3f} mm3/min')
    if error is not None:
        sys.stdout.flush()
        raise UserError(f'{error} (the fitted values are printed above)')
    return 0
