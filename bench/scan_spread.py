r"""The 35 Hz clot-to-clot spread (SD / |mean|) against the variability's CVs.

Table I's 35 Hz spread (0.27 / 0.56 = 0.48, n = 6) is a calibration target: the CV that sets
it (``variability.stiffness_cv``, E from clot to clot) is chosen on the calibration clots
(config ``validation.seed``, ``trials``: seeds 0-5) alone; the held-out clots' column
(``heldout_seed``, ``heldout_trials``) is printed beside it for the report. Each setting is a
set of config changes; 40-minute averaged trials at 10 ml/h (docs/model.md, "Physics v3:
calibration").

    python bench/scan_spread.py                                 # E's CV 0.03-0.10
    python bench/scan_spread.py --set variability.stiffness_cv=0.05 \
        --set clot.removal_energy_j_per_m3=1058                 # one setting
    python bench/scan_spread.py --one-at-a-time                 # each CV alone (the others 0)
"""

import argparse
from concurrent.futures import ProcessPoolExecutor
import os
import statistics
import sys
import time
from typing import Any

from clot_ros.physics import experiments
from clot_ros.physics.config import RigConfig, load_rig_config

DEFAULT_STIFFNESS_CVS = (0.03, 0.05, 0.07, 0.10)
CV_KEYS = ('stiffness_cv', 'damping_cv', 'removal_cv', 'strength_cv', 'surface_roughness_cv')


def _trial(job: tuple[str | None, dict[str, Any], int, float, float]) -> float:
    path, changes, seed, frequency_hz, duration_s = job
    config = load_rig_config(path, changes)
    return experiments.trial_removal_rate(config, frequency_hz, duration_s, seed,
                                          config.validation.flow_rate_ml_per_h,
                                          integration='averaged')


def _mean_spread(rates: list[float]) -> tuple[float, float]:
    mean = statistics.mean(rates)
    return mean, statistics.stdev(rates) / abs(mean) if mean else float('nan')


def _settings(args: argparse.Namespace, config: RigConfig) -> list[tuple[str, dict[str, Any]]]:
    if args.set:
        changes = {k: float(v) for k, v in (item.split('=', 1) for item in args.set)}
        return [(' '.join(args.set), changes)]
    if args.one_at_a_time:
        off = {f'variability.{k}': 0.0 for k in CV_KEYS}
        rows = [('all CVs 0', off)]
        for key in CV_KEYS:
            value = getattr(config.variability, key)
            rows.append((f'only {key} {value:g}', {**off, f'variability.{key}': value}))
        return rows
    return [(f'stiffness_cv {cv:g}', {'variability.stiffness_cv': cv})
            for cv in DEFAULT_STIFFNESS_CVS]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--config', default=None, metavar='RIG_YAML',
                        help='configuration (default: config/rig.yaml)')
    parser.add_argument('--frequency-hz', type=float, default=35.0)
    parser.add_argument('--duration-s', type=float, default=None,
                        help='trial length (default: config validation.duration_s, 40 min)')
    parser.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                        help='one setting of these changes (repeatable)')
    parser.add_argument('--one-at-a-time', action='store_true',
                        help='each CV alone, the others 0: what each contributes')
    parser.add_argument('--workers', type=int, default=os.cpu_count() or 1)
    args = parser.parse_args()
    config = load_rig_config(args.config)
    v = config.validation
    duration = v.duration_s if args.duration_s is None else args.duration_s
    calibration = list(range(v.seed, v.seed + v.trials))
    heldout = list(range(v.heldout_seed, v.heldout_seed + v.heldout_trials))
    print(f'{args.config or "config/rig.yaml"}: {args.frequency_hz:g} Hz, {duration:g}-s '
          f'averaged trials; calibration clots {calibration[0]}-{calibration[-1]}, held out '
          f'{heldout[0]}-{heldout[-1]} (Table I: mean -0.56, spread 0.48)')
    print(f'{"setting":40s} {"calibration":>20s} {"held out":>20s}')
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        for label, changes in _settings(args, config):
            start = time.perf_counter()
            rates = list(pool.map(_trial, [(args.config, changes, seed, args.frequency_hz,
                                            duration) for seed in calibration + heldout]))
            cal_mean, cal_spread = _mean_spread(rates[:len(calibration)])
            held_mean, held_spread = _mean_spread(rates[len(calibration):])
            print(f'{label:40s} {cal_mean:8.3f} {100 * cal_spread:6.0f} %      '
                  f'{held_mean:8.3f} {100 * held_spread:6.0f} %', flush=True)
            print(f'  {time.perf_counter() - start:.0f} s', file=sys.stderr)
    return 0


if __name__ == '__main__':
    sys.exit(main())
