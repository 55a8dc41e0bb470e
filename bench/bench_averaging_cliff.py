"""Averaged against full integration near the rubbing step-out (the cliff of physics v3).

Past its rubbing step-out the robot phase-slips and the averaged integrator measures its
orbit over ``averaging.slip_measure_turns`` turns (docs/model.md, "Long trials near the
cliff"). Nominal clot, one trial per frequency under each scheme: the removal rates, their
difference and the wall times.

    python bench/bench_averaging_cliff.py                       # config/rig.yaml (the default)
    python bench/bench_averaging_cliff.py --duration-s 600 --freqs 36,38,40,45
"""

import argparse
import sys
import time

from clot_ros.physics import experiments, model
from clot_ros.physics.config import load_rig_config

DEFAULT_CONFIG = 'config/rig.yaml'
DEFAULT_FREQS = '25,30,33,35,36,37,38,39,40,41,42,43,44,45'


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--config', default=DEFAULT_CONFIG)
    parser.add_argument('--duration-s', type=float, default=2400.0)
    parser.add_argument('--freqs', default=DEFAULT_FREQS)
    args = parser.parse_args()
    config = load_rig_config(args.config)
    flow = config.validation.flow_rate_ml_per_h
    print(f'{args.config}: nominal clot, {args.duration_s:g}-s trials, {flow:g} ml/h')
    print('| f (Hz) | full (mm3/min) | averaged | difference | stepped out | wall full (s) | '
          'wall averaged (s) |')
    print('|---|---|---|---|---|---|---|')
    for f in (float(v) for v in args.freqs.split(',')):
        rates, walls, slipped = [], [], False
        for integration in ('full', 'averaged'):
            start = time.perf_counter()
            result = experiments.run_trial(config, f, args.duration_s, 0, flow,
                                           clot_sample=model.ClotSample(),
                                           integration=integration)
            walls.append(time.perf_counter() - start)
            rates.append(result.removal_rate_mm3_per_min)
            slipped = slipped or result.stepped_out
        full, averaged = rates
        relative = f'{100.0 * (averaged - full) / full:+.2f} %' if full else 'n/a'
        print(f'| {f:g} | {full:.4f} | {averaged:.4f} | {relative} ({averaged - full:+.4f}) | '
              f'{"yes" if slipped else "no"} | {walls[0]:.0f} | {walls[1]:.1f} |', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
