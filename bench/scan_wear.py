"""Scan the fretting-wear coefficients over their physical ranges: the removal curve's shape.

The mechanisms model of the clot contact (physics v2, config/rig_mechanisms.yaml, the default
``--config`` here).

For each (E, μ, σ) of the grid, the nominal clot's removal rates at the calibration's target
frequencies (8-s trials at 10 ml/h), scaled by the best ε_r inside its range (the rates are
proportional to 1/ε_r), and the calibration's objective (weighted squares + "negligible"
penalty). This is the evidence behind docs/model.md's "Where the paper's mechanisms cannot
reach its numbers": no point of the box has the paper's narrow peak.

Run: ``python bench/scan_wear.py --moduli 1.5e3,3e3,6e3,1e4 --friction 0.15,0.25,0.35,0.5
--roughness 10e-6,15e-6,20e-6,30e-6,50e-6`` (one line per point; ~1.5 s each).
"""

import argparse
import itertools
from pathlib import Path

import numpy as np

from clot_ros.physics import calibration as cal
from clot_ros.physics.config import load_rig_config

MECHANISMS = Path(__file__).resolve().parent.parent / 'config' / 'rig_mechanisms.yaml'


def _floats(text: str) -> list[float]:
    return [float(v) for v in text.split(',')]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--moduli', type=_floats, default=[1.5e3, 3e3, 6e3, 1e4])
    parser.add_argument('--friction', type=_floats, default=[0.15, 0.25, 0.35, 0.5])
    parser.add_argument('--roughness', type=_floats, default=[10e-6, 15e-6, 20e-6, 30e-6, 50e-6])
    parser.add_argument('--config', default=str(MECHANISMS), metavar='RIG_YAML',
                        help='a configuration of the mechanisms model (default: %(default)s)')
    args = parser.parse_args()
    base = load_rig_config(args.config)
    if base.clot.contact_model != 'mechanisms':
        parser.error(f'{args.config}: clot.contact_model is {base.clot.contact_model}, '
                     'not mechanisms')
    targets = cal.CalibrationTargets.from_config(base)
    t = np.asarray(targets.removal_rate_mm3_per_min)
    w = np.asarray(targets.weights)
    coords = cal.fit_coordinates(base)
    low, high = coords.energy_bounds
    print('E (Pa), mu, sigma (m), eps_r (J/m3), objective; rates (mm3/min) at',
          ', '.join(f'{f:g}' for f in targets.frequencies_hz), 'Hz')
    for modulus, mu, sigma in itertools.product(args.moduli, args.friction, args.roughness):
        config = base.replace_values({'clot.young_modulus_pa': modulus,
                                      'clot.friction_coefficient': mu,
                                      'clot.surface_roughness_m': sigma,
                                      cal.ENERGY_KEY: low})
        rates, scale = cal._scaled_rates(config, targets, base.calibration.duration_s)
        scale = coords.clip(scale, low)
        scaled = scale * rates
        objective = float(np.sum(w * (scaled - t) ** 2)) + cal.negligible_penalty(targets, scaled)
        print(f'{modulus:g} {mu:g} {sigma:g} {low / scale:.3g} {objective:.3f};',
              ' '.join(f'{r:.3f}' for r in scaled), flush=True)


if __name__ == '__main__':
    main()
