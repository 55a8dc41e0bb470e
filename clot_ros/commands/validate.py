"""``clot-ros validate``: compare the default model with the paper's figures.

``clot-ros validate --json`` prints ``{"checks": [{"name", "paper", "model", "tolerance",
"ok"}, ...]}``. Each check is a simulation measured as the paper measured it (docs/model.md,
"Validation"); ``ok`` is ``|model - paper| <= tolerance``. Exit status 0 whenever the checks
ran (a failed check is a finding about the model, reported in the JSON), 2 on bad input,
including a broken configuration file: rig.yaml (``--config``) and camera.yaml
(``--camera-config``) are both read and checked before the checks start. Ctrl-C exits 130.
"""

import argparse
import json
from typing import TYPE_CHECKING, Any

from clot_ros.cli import UserError
from clot_ros.commands import _limits as limits
from clot_ros.commands import _parallel as parallel

if TYPE_CHECKING:  # imported when the command runs (the CLI starts without them)
    from clot_ros.physics.averaging import Integration
    from clot_ros.physics.config import RigConfig
    from clot_ros.physics.experiments import Progress, TrialRunner

PAPER_MEAN_FIELD_T = 5.5e-3
PAPER_STEP_OUT_HZ = 67.3
PAPER_SWIM_FREQUENCY_HZ = 35.0
PAPER_SWIM_SPEED_M_PER_S = 15e-3
PAPER_REMOVAL_MM3_PER_MIN = {30.0: -0.230, 35.0: -0.834, 40.0: -0.315}
PAPER_PEAK_HZ = 35.0
PAPER_LYSIS_MM3_PER_MIN = -0.17
# Frequencies at which the paper reports negligible removal ("at and below 20 Hz", "at and
# above 45 Hz"); the model is checked at each and the largest |rate| is reported.
LOW_FREQUENCIES_HZ = (10.0, 15.0, 20.0)
HIGH_FREQUENCIES_HZ = (45.0, 50.0, 55.0)
ZERO_INPUT_DURATION_S = 10.0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--json', action='store_true', help='print one JSON object')
    parser.add_argument('--config', default=None, metavar='RIG_YAML',
                        help='rig model file (default: config/rig.yaml)')
    parser.add_argument('--camera-config', default=None, metavar='CAMERA_YAML',
                        help='camera model file, checked too (default: config/camera.yaml)')
    parser.add_argument('--trials', type=int, default=None, metavar='N',
                        help='trials per removal point (default: config validation.trials; at '
                             f'most {limits.MAX_TRIALS})')
    parser.add_argument('--quiet', action='store_true', help='no progress bar')
    from clot_ros.commands.sweep import add_integration_argument
    add_integration_argument(parser)
    parallel.add_arguments(parser)


def _check(name: str, paper: float, model: float, tolerance: float) -> dict[str, Any]:
    return {'name': name, 'paper': paper, 'model': model, 'tolerance': tolerance,
            'ok': bool(abs(model - paper) <= tolerance)}


def run_checks(config: 'RigConfig', trials: int, progress: 'Progress | None' = None,
               runner: 'TrialRunner | None' = None,
               integration: 'Integration' = 'full') -> list[dict[str, Any]]:
    """All checks of the default model (list of JSON-ready dicts).

    The removal and lysis trials go through ``runner`` (default: in process, reporting to
    ``progress``); the field, step-out and swimming checks run here.
    """
    from clot_ros.physics import experiments
    from clot_ros.physics.simulation import RigInputs, RigSimulation

    v = config.validation
    flow = v.flow_rate_ml_per_h
    grid = experiments.frequency_grid(v.sweep_start_hz, v.sweep_stop_hz, v.sweep_step_hz)
    extra = [f for f in (*LOW_FREQUENCIES_HZ, *HIGH_FREQUENCIES_HZ, *PAPER_REMOVAL_MM3_PER_MIN)
             if f not in grid]
    frequencies = sorted(set(grid) | set(extra))
    points = experiments.sweep(config, frequencies, v.duration_s, trials, v.seed, flow,
                               progress=progress, integration=integration, runner=runner)
    by_frequency = {p.frequency_hz: p.removal_rate_mm3_per_min for p in points}
    checks = [
        _check('mean_field_at_robot_t', PAPER_MEAN_FIELD_T,
               experiments.mean_field_at_origin_t(config), v.field_tolerance_t),
        _check('step_out_frequency_hz', PAPER_STEP_OUT_HZ,
               experiments.step_out_frequency_hz(config), v.step_out_tolerance_hz),
        _check('swimming_speed_35hz_m_per_s', PAPER_SWIM_SPEED_M_PER_S,
               experiments.swimming_speed_m_per_s(config, PAPER_SWIM_FREQUENCY_HZ),
               v.swim_speed_tolerance_m_per_s),
    ]
    for frequency, paper in PAPER_REMOVAL_MM3_PER_MIN.items():
        checks.append(_check(f'removal_rate_{frequency:g}hz_mm3_per_min', paper,
                             by_frequency[frequency], v.removal_tolerance_mm3_per_min))
    in_grid = [p for p in points if p.frequency_hz in grid]
    peak = min(in_grid, key=lambda p: p.removal_rate_mm3_per_min).frequency_hz
    checks.append(_check('peak_removal_frequency_hz', PAPER_PEAK_HZ, peak, v.peak_tolerance_hz))
    low = max(abs(by_frequency[f]) for f in LOW_FREQUENCIES_HZ)
    high = max(abs(by_frequency[f]) for f in HIGH_FREQUENCIES_HZ)
    checks.append(_check('removal_at_or_below_20hz_mm3_per_min', 0.0, low,
                         v.negligible_removal_mm3_per_min))
    checks.append(_check('removal_at_or_above_45hz_mm3_per_min', 0.0, high,
                         v.negligible_removal_mm3_per_min))
    lysis = experiments.lysis_rates(config, trials, v.seed, v.lysis_duration_s, integration,
                                    runner)
    lysis_mean = sum(lysis) / len(lysis)
    checks.append(_check('lysis_rate_mm3_per_min', PAPER_LYSIS_MM3_PER_MIN, lysis_mean,
                         v.lysis_tolerance_mm3_per_min))
    sim = RigSimulation(config, seed=v.seed)
    start = sim.state.clot_volume_mm3
    sim.advance(ZERO_INPUT_DURATION_S, RigInputs.constant(0.0))
    checks.append(_check('zero_input_volume_change_mm3', 0.0,
                         sim.state.clot_volume_mm3 - start, 0.0))
    return checks


def _config_error(path: object, exc: Exception) -> UserError:
    """One line naming the file (validate reads two)."""
    message = str(exc)
    return UserError(message if str(path) in message else f'{path}: {message}')


def run(args: argparse.Namespace) -> int:
    from clot_ros.camera.config import default_camera_config_path, load_camera_config
    from clot_ros.physics.config import default_config_path, load_rig_config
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
    # Ctrl-C takes effect when the simulation under way returns (about a second at most)
    with parallel.pool_from_args(args, 'validate') as pool:
        checks = run_checks(config, trials, runner=pool.trial_runner(),
                            integration=args.integration)
    if args.json:
        print(json.dumps({'checks': checks}))
    else:
        for c in checks:
            status = 'ok  ' if c['ok'] else 'FAIL'
            print(f'{status} {c["name"]:42s} paper {c["paper"]:<10.4g} model {c["model"]:<10.4g}'
                  f' tolerance {c["tolerance"]:.3g}')
    return 0
