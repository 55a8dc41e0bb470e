"""``clot-ros validate``: compare the default model with the paper's figures, in and out of sample.

``clot-ros validate --json`` prints ``{"checks": [{"name", "paper", "model", "tolerance",
"ok", "heldout": {"model", "ok"}, "clot_independent", "prediction", "source"}, ...],
"volume_ratios": {...}, "calibration_clots": {...}, "heldout_clots": {...}, "integration",
"duration_s"}``. The checks are clot_ros.physics.validation's: each a simulation measured as
the paper measured it (docs/model.md, "Validation"), on trials of ``validation.duration_s``
(the experiment's 40 minutes); ``ok`` is ``|model - paper| <= tolerance``; ``prediction``
marks the checks against numbers the calibration never fits (30 and 40 Hz); a value the
trials cannot measure is null. ``model``/``ok``
are measured on the calibration clots (seeds ``validation.seed`` ... + trials - 1, the clots
``clot-ros calibrate --trials N`` fits), ``heldout`` on clots the calibration never saw
(seeds ``validation.heldout_seed`` ... + ``validation.heldout_trials`` - 1, or ``--seed`` /
``--heldout-trials``). The clot-independent checks (field at the rig centre, step-out,
swimming, zero input) are computed once and reported in both columns.

Exit status 0 whenever the checks ran (a failed check is a finding about the model, reported
in the JSON), 2 on bad input, including a broken configuration file: rig.yaml (``--config``)
and camera.yaml (``--camera-config``) are both read and checked before the checks start, and a
held-out set that overlaps the calibration clots. Ctrl-C exits 130.
"""

import argparse
import json
import sys
from typing import TYPE_CHECKING, Any

from clot_ros.cli import UserError
from clot_ros.commands import _limits as limits
from clot_ros.commands import _parallel as parallel

if TYPE_CHECKING:  # imported when the command runs (the CLI starts without them)
    from clot_ros.physics.config import RigConfig
    from clot_ros.physics.validation import ClotSet


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        'Run every check of the paper on the calibration clots and on held-out clots, side by '
        "side, on trials of validation.duration_s (the experiment's 40 minutes). "
        'Clot-independent checks (field at the rig centre, step-out, swimming, zero input) '
        'are computed once and shown in both columns; P marks predictions (30 and 40 Hz, '
        'never fitted).')
    parser.add_argument('--json', action='store_true', help='print one JSON object')
    parser.add_argument('--config', default=None, metavar='RIG_YAML',
                        help='rig model file (default: config/rig.yaml)')
    parser.add_argument('--camera-config', default=None, metavar='CAMERA_YAML',
                        help='camera model file, checked too (default: config/camera.yaml)')
    parser.add_argument('--trials', type=int, default=None, metavar='N',
                        help='calibration clots per removal point: seeds validation.seed ... '
                             '+ N - 1 (default: config validation.trials; at most '
                             f'{limits.MAX_TRIALS})')
    parser.add_argument('--seed', type=int, default=None, metavar='S',
                        help='first seed of the held-out clots: seeds S ... S + N - 1 '
                             '(default: config validation.heldout_seed); refused if they '
                             'overlap the calibration clots')
    parser.add_argument('--heldout-trials', type=int, default=None, metavar='N',
                        help='held-out clots (default: config validation.heldout_trials, at '
                             'least 24; fewer is a quick look, not the validation; at most '
                             f'{limits.MAX_TRIALS})')
    parser.add_argument('--quiet', action='store_true', help='no progress bar')
    from clot_ros.commands.sweep import add_integration_argument
    add_integration_argument(parser)
    parallel.add_arguments(parser)


def _stderr_line(line: str) -> None:
    sys.stderr.write(line + '\n')
    sys.stderr.flush()


def heldout_set(args: argparse.Namespace, config: 'RigConfig', trials: int) -> 'ClotSet':
    """Return the held-out clots of the options/config, refused if they overlap calibration's."""
    from clot_ros.physics.validation import ClotSet

    v = config.validation
    seed_option = '--seed' if args.seed is not None else 'validation.heldout_seed (config)'
    trials_option = ('--heldout-trials' if args.heldout_trials is not None
                     else 'validation.heldout_trials (config)')
    heldout = ClotSet(v.heldout_seed if args.seed is None else args.seed,
                      v.heldout_trials if args.heldout_trials is None else args.heldout_trials)
    limits.check_trials(trials_option, heldout.trials)
    limits.check_seed(seed_option, heldout.seed, heldout.trials)
    # the clots calibrate fits (validation.trials of them) and those of this run's column
    fitted = ClotSet(v.seed, max(trials, v.trials))
    if heldout.overlaps(fitted):
        raise UserError(f'{seed_option} {heldout.seed}: the held-out clots ({heldout.text()}) '
                        f'overlap the calibration clots ({fitted.text()}, validation.seed); '
                        f'choose a seed of at least {fitted.last_seed + 1}')
    return heldout


def _config_error(path: object, exc: Exception) -> UserError:
    """One line naming the file (validate reads two)."""
    message = str(exc)
    return UserError(message if str(path) in message else f'{path}: {message}')


def run(args: argparse.Namespace) -> int:
    from clot_ros.camera.config import default_camera_config_path, load_camera_config
    from clot_ros.physics.config import default_config_path, load_rig_config
    from clot_ros.physics.validation import ClotSet, run_checks
    from clot_ros.schema import ConfigError

    # Every configuration file the rig uses is read and checked, not only the model's.
    rig_path = args.config or default_config_path()
    try:
        config = load_rig_config(rig_path)
    except ConfigError as exc:
        raise _config_error(rig_path, exc) from exc
    camera_path = args.camera_config or default_camera_config_path()
    try:
        load_camera_config(camera_path, rig=config)
    except ConfigError as exc:
        raise _config_error(camera_path, exc) from exc
    trials = config.validation.trials if args.trials is None else args.trials
    limits.check_trials('--trials' if args.trials is not None else 'validation.trials (config)',
                        trials)
    limits.check_seed('validation.seed (config)', config.validation.seed, trials)
    heldout = heldout_set(args, config, trials)
    calibration = ClotSet(config.validation.seed, trials)
    notify = None if args.quiet else _stderr_line
    if notify is not None:
        notify(f'validate: calibration clots {calibration.text()}, held-out clots '
               f'{heldout.text()}')
    # Ctrl-C takes effect when the simulation under way returns (about a second at most)
    with parallel.pool_from_args(args, 'validate') as pool:
        result = run_checks(config, trials, runner=pool.trial_runner(),
                            integration=args.integration, heldout=heldout, notify=notify)
    if args.json:
        print(json.dumps({'checks': result.checks, 'volume_ratios': result.volume_ratios,
                          'calibration_clots': calibration.as_json(),
                          'heldout_clots': heldout.as_json(),
                          'integration': args.integration,
                          'duration_s': config.validation.duration_s}))
        return 0
    print(f'calibration clots: {calibration.text()}; held-out clots: {heldout.text()}; '
          f'trials of {config.validation.duration_s:g} s; * = clot-independent (computed '
          'once), P = prediction (never fitted)')
    print(f'{"":4} {"check":40s} {"paper":>10} {"tolerance":>10}  {"calibration":>11}      '
          f'{"held-out":>11}')
    for c in result.checks:
        h = c['heldout']
        mark = ' *' if c['clot_independent'] else ' P' if c['prediction'] else ''
        status = 'ok  ' if c['ok'] and h['ok'] else 'FAIL'
        print(f'{status} {c["name"] + mark:40s} {c["paper"]:>10.4g} {c["tolerance"]:>10.3g}  '
              f'{_number(c["model"])} {_word(c["ok"])}  {_number(h["model"])} '
              f'{_word(h["ok"])}')
    print('volume ratio v(t_f) / v0 (Table I; its ratios do not follow from its rates):')
    for key, r in result.volume_ratios.items():
        print(f'     {key:14s} paper {r["paper"]:.3f} +- {r["paper_sd"]:.3f} (from its rate '
              f'{r["from_paper_rate"]:.3f})  calibration {r["model"]:.3f}  held-out '
              f'{r["heldout"]:.3f}')
    return 0


def _number(value: Any) -> str:
    return f'{value:>11.4g}' if value is not None else f'{"n/a":>11}'


def _word(ok: bool) -> str:
    return 'ok  ' if ok else 'FAIL'
