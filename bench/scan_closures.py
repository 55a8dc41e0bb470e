"""The rubbing-film closure of the mechanisms model: its rubbing step-out and removal curve.

For each effective film gap h_eff (``clot.rubbing_film_gap_m``; 0 = off, the pure mechanisms
prediction) and each frequency: the nominal clot's removal rate over a trial and the robot's
mean rotation rate while it rubs, as a fraction of the field's (1 = synchronous; below 1 it
phase-slips: past its rubbing step-out the mean rate is ω - √(ω² - ω_s²), Adler). The
analytic rubbing step-out m|B| / (2π (D_free + π μ a⁴ / (2 h))) is printed beside it.

    python bench/scan_closures.py                          # config/rig_mechanisms.yaml
    python bench/scan_closures.py --gaps-um 0,16.7,10 --freqs 25,30,35,40,45 --duration-s 20
    python bench/scan_closures.py --set fluid.viscosity_pa_s=1.7764   # an input change
"""

import argparse
import math
import sys
import time

import numpy as np

from clot_ros.physics import experiments, model
from clot_ros.physics import kernels as kn
from clot_ros.physics.config import RigConfig, load_rig_config
from clot_ros.physics.simulation import RigInputs, RigSimulation
from clot_ros.units import SECONDS_PER_MINUTE

DEFAULT_CONFIG = 'config/rig_mechanisms.yaml'
# the rotation rate is read this many times per turn over the trial's second half
SAMPLES_PER_TURN = 7.3


def rubbing_trial(config: RigConfig, frequency_hz: float, duration_s: float,
                  flow_rate_ml_per_h: float) -> tuple[float, float]:
    """Return (removal rate mm³/min, mean body rotation rate / field rate in the 2nd half)."""
    sim = RigSimulation(config, clot_sample=model.ClotSample())
    start = sim.state.clot_volume_mm3
    inputs = RigInputs.constant(frequency_hz, flow_rate_ml_per_h)
    sim.advance(0.5 * duration_s, inputs)
    step = 1.0 / (SAMPLES_PER_TURN * frequency_hz)
    rates = []
    while sim.state.time_s < duration_s - 1e-9:
        state = sim.advance(min(step, duration_s - sim.state.time_s), inputs)
        q = state.orientation_xyzw
        rot = np.empty((3, 3))
        kn.quat_to_matrix(np.asarray(q, dtype=np.float64), rot)
        rates.append(float(np.dot(rot[:, 0], state.angular_velocity_rad_per_s)))
    removal = (sim.state.clot_volume_mm3 - start) / duration_s * SECONDS_PER_MINUTE
    return removal, abs(float(np.mean(rates))) / (2.0 * math.pi * frequency_hz)


def analytic_rubbing_step_out_hz(config: RigConfig) -> float:
    """Return m |B|_mean / (2π (D_free + D_film)), D_free from the free step-out (mean |B|)."""
    free_hz = experiments.step_out_frequency_hz(config.replace_values(
        {'clot.rubbing_film_gap_m': 0.0}))
    drag_free = 1.0 / (2.0 * math.pi * free_hz)       # per unit m|B|
    torque = (model.robot_properties(config).moment_a_m2
              * experiments.mean_field_at_origin_t(config))
    film = model.rubbing_film_drag_n_m_s(config) / torque
    return 1.0 / (2.0 * math.pi * (drag_free + film))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--config', default=DEFAULT_CONFIG)
    parser.add_argument('--gaps-um', default='0,16.7,10')
    parser.add_argument('--freqs', default='25,30,35,40,45')
    parser.add_argument('--duration-s', type=float, default=8.0)
    parser.add_argument('--set', action='append', default=[], metavar='KEY=VALUE',
                        help='an input change, e.g. fluid.viscosity_pa_s=1.7764')
    args = parser.parse_args()
    base = load_rig_config(args.config)
    changes = {k: float(v) for k, v in (item.split('=', 1) for item in args.set)}
    if changes:
        base = base.replace_values(changes)
    flow = base.validation.flow_rate_ml_per_h
    freqs = [float(f) for f in args.freqs.split(',')]
    print(f'{args.config} {changes or ""}: nominal clot, {args.duration_s:g}-s trials, '
          f'flow {flow:g} ml/h')
    for gap_um in (float(g) for g in args.gaps_um.split(',')):
        config = base.replace_values({'clot.rubbing_film_gap_m': gap_um * 1e-6})
        drag = model.rubbing_film_drag_n_m_s(config)
        analytic = analytic_rubbing_step_out_hz(config)
        print(f'h_eff {gap_um:g} um: film drag {drag:.3g} N m s, analytic rubbing step-out '
              f'{analytic:.1f} Hz')
        for f in freqs:
            start = time.perf_counter()
            removal, sync = rubbing_trial(config, f, args.duration_s, flow)
            print(f'  {f:5.1f} Hz  removal {removal:8.4f} mm3/min  rotation/field {sync:.3f}'
                  f'  ({time.perf_counter() - start:.0f} s)', flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
