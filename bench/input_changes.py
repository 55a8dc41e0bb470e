"""What an input the calibration never saw does to the experiment model's removal curve.

For each change (the magnets' distance, the medium's viscosity, the pump's flow, the head's
size) the nominal clot's removal rate over a trial at each frequency, and from it the onset
(the lowest frequency removing at least ONSET_FRACTION of the curve's peak), the measured
rubbing step-out (the lowest frequency at which the rubbing robot ends the trial stepped
out), the analytic estimate m|B| / (2π (D_free + D_film)) and the peak (docs/model.md,
"Physics v3: inputs the calibration never saw"). Averaged integration, nominal clot.

    python bench/input_changes.py                          # config/rig.yaml (the default), 10 min
    python bench/input_changes.py --duration-s 2400 --freqs 15:50:2.5
"""

import argparse
import math
import sys
import time

from clot_ros.physics import experiments, model
from clot_ros.physics.config import RigConfig, load_rig_config

DEFAULT_CONFIG = 'config/rig.yaml'
ONSET_FRACTION = 0.1
# (label, config changes, flow ml/h or None for the validation's)
CHANGES: tuple[tuple[str, dict[str, float], float | None], ...] = (
    ('as calibrated', {}, None),
    ('magnets 10 % further apart (weaker field)', {'magnets.distance_m': 1.1}, None),
    ('magnets 5 % closer (stronger field)', {'magnets.distance_m': 0.95}, None),
    ('viscosity x 2', {'fluid.viscosity_pa_s': 2.0}, None),
    ('viscosity x 0.5', {'fluid.viscosity_pa_s': 0.5}, None),
    ('no flow', {}, 0.0),
    ('flow x 3 (30 ml/h)', {}, 30.0),
    ('head diameter x 0.9', {'robot.head_diameter_m': 0.9}, None),
)


def _value(config: RigConfig, key: str) -> float:
    section, name = key.split('.', 1)
    return float(getattr(getattr(config, section), name))


def frequencies(text: str) -> list[float]:
    start, stop, step = (float(v) for v in text.split(':'))
    count = int(math.floor((stop - start) / step + 1e-9)) + 1
    return [start + i * step for i in range(count)]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--config', default=DEFAULT_CONFIG)
    parser.add_argument('--duration-s', type=float, default=600.0)
    parser.add_argument('--freqs', default='15:50:2.5', help='START:STOP:STEP (Hz)')
    args = parser.parse_args()
    base = load_rig_config(args.config)
    freqs = frequencies(args.freqs)
    print(f'{args.config}: nominal clot, {args.duration_s:g}-s averaged trials, '
          f'{freqs[0]:g}-{freqs[-1]:g} Hz; onset = lowest frequency removing >= '
          f'{ONSET_FRACTION:g} of the peak')
    print('| change | onset (Hz) | rubbing step-out, trials (Hz) | estimate (Hz) | '
          'peak (Hz) | peak rate (mm3/min) |')
    print('|---|---|---|---|---|---|')
    for label, factors, flow in CHANGES:
        start = time.perf_counter()
        values = {key: factor * _value(base, key) for key, factor in factors.items()}
        config = base.replace_values(values) if values else base
        q = config.validation.flow_rate_ml_per_h if flow is None else flow
        results = [experiments.run_trial(config, f, args.duration_s, 0, q,
                                         clot_sample=model.ClotSample(),
                                         integration='averaged') for f in freqs]
        rates = [r.removal_rate_mm3_per_min for r in results]
        peak_index = min(range(len(freqs)), key=lambda i: rates[i])
        peak = rates[peak_index]
        onset = next((f for f, r in zip(freqs, rates) if peak < 0.0
                      and r <= ONSET_FRACTION * peak), math.nan)
        step_out = next((f for f, r in zip(freqs, results) if r.stepped_out), math.nan)
        estimate = experiments.rubbing_step_out_estimate_hz(config)
        print(f'| {label} | {onset:g} | {step_out:g} | {estimate:.1f} | '
              f'{freqs[peak_index]:g} | {peak:.3f} |   ({time.perf_counter() - start:.0f} s)',
              flush=True)
        print('    ' + ' '.join(f'{f:g}:{r:.3f}' for f, r in zip(freqs, rates)), flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
