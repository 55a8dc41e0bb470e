"""The held-out removal curve that test/physics/test_heldout_curve.py pins.

Runs the held-out clots of config validation (``validation.heldout_seed``, 24 clots) at the
pinned frequencies (clot_ros.physics.validation.PINNED_CURVE_FREQUENCIES_HZ) and their lysis
trials, and compares the trial-mean curve and the clot-dependent checks with the stored file.

    python bench/heldout_curve.py            # the default (experiment) model, 40-min trials:
                                             # compare with heldout_curve_experiment.json
    python bench/heldout_curve.py --write    # regenerate it
    python bench/heldout_curve.py --config config/rig_paper.yaml [--write]
                                             # the paper model, 8-s trials: heldout_curve.json
    python bench/heldout_curve.py --config config/rig_mechanisms.yaml [--write]
                                             # the mechanisms model: heldout_curve_mechanisms.json

Regenerate after a change of the physics or of the calibration that moves the curve on
purpose (docs/model.md, "Validation"), and commit the file with the change: its diff shows
what moved, and a check that stops passing shows as ``"ok": false``.
"""

import argparse
import json
from pathlib import Path
import sys
import time

from clot_ros.physics.config import RigConfig, load_rig_config
from clot_ros.physics.validation import PINNED_CURVE_DURATION_S, heldout_curve_record

DATA = Path(__file__).resolve().parent.parent / 'test' / 'physics' / 'data'
# the stored curve of each shipped model (test/physics/test_heldout_curve.py)
STORED = {'experiment': DATA / 'heldout_curve_experiment.json',
          'paper': DATA / 'heldout_curve.json',
          'mechanisms': DATA / 'heldout_curve_mechanisms.json'}


def model_name(config: RigConfig) -> str:
    """Return the shipped model a config is: its contact model, for the mechanisms the closure."""
    if config.clot.contact_model == 'paper':
        return 'paper'
    return 'experiment' if config.clot.rubbing_film_gap_m > 0.0 else 'mechanisms'


def trial_duration_s(config: RigConfig) -> float:
    """Return the pinned trials' length: the experiment's (40 min), or the paper's 8 s."""
    return config.validation.duration_s if model_name(config) == 'experiment' \
        else PINNED_CURVE_DURATION_S


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--config', default=None, metavar='RIG_YAML',
                        help='configuration (default: config/rig.yaml, the experiment model)')
    parser.add_argument('--write', action='store_true',
                        help="write the model's file (" + ', '.join(
                            f'{k}: {v.name}' for k, v in STORED.items()) + ')')
    args = parser.parse_args()
    config = load_rig_config(args.config)
    path = STORED[model_name(config)]
    start = time.perf_counter()
    record = heldout_curve_record(config, duration_s=trial_duration_s(config))
    elapsed = time.perf_counter() - start
    stored = json.loads(path.read_text()) if path.exists() else None
    print(f'held-out clots {record["heldout_clots"]}, {elapsed:.1f} s in process')
    old = {p['frequency_hz']: p['removal_rate_mm3_per_min'] for p in stored['curve']} \
        if stored else {}
    for point in record['curve']:
        f, rate = point['frequency_hz'], point['removal_rate_mm3_per_min']
        before = f'  stored {old[f]:8.4f}' if f in old else ''
        print(f'{f:6.1f} Hz  {rate:8.4f} mm3/min (sd {point["removal_rate_sd"]:.4f}){before}')
    for name, check in record['checks'].items():
        before = f'  stored {stored["checks"][name]["model"]:.4g}' \
            if stored and name in stored['checks'] else ''
        print(f'{"ok  " if check["ok"] else "FAIL"} {name:40s} {check["model"]:.4g}{before}')
    if args.write:
        path.write_text(json.dumps(record, indent=1) + '\n')
        print(f'wrote {path}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
