"""Benchmark of the rig physics, reported as ratios to simulated time (one core).

Measures (stdout):

- one 40-minute trial at 35 Hz with the default resolution (target: >= 100x real time);
- averaged vs full integration (clot_ros.physics.averaging) of 40-minute trials at 25, 30,
  35, 40 and 45 Hz, lysis alone and 35 Hz with lysis: removal rate and v(t_f)/v0 (target:
  within 2 %), and the speed-up;
- the whole command ``clot-ros sweep --freqs 35 --duration-s 2400`` (averaged, start-up
  included; target: >= 1000x real time, <= 2.4 s);
- the 26-frequency sweep 20-45 Hz at 8 s of simulated time each (target: <= 10 s wall);
- the cost of one integration step and of one 20 ms ``advance`` call (the ROS tick);
- the resolution check behind the defaults: removal rate at 35 Hz for 32/64/128 steps per
  turn and for front updates every step vs every 16 steps (the multi-rate scheme).

Run: ``python bench/bench_physics.py [--quick]`` (``--quick`` skips the 40-minute full
trials). The study-scale figures (26 frequencies x 6 clots, 1 vs 2 Dask workers) are in
bench/bench_study.py.
Compilation is excluded: numba caches the kernels on disk, and a warm-up call loads them.
"""

import argparse
import subprocess
import sys
import time

from clot_ros.physics import experiments
from clot_ros.physics.config import RigConfig, load_rig_config
from clot_ros.physics.simulation import RigInputs, RigSimulation

TRIAL_DURATION_S = 40 * 60.0
TRIAL_FREQUENCY_HZ = 35.0
SWEEP = (20.0, 45.0, 1.0)
SWEEP_DURATION_S = 8.0
TICK_S = 0.02
TICKS = 2000
RESOLUTION_DURATION_S = 8.0
AGREEMENT_FREQUENCIES_HZ = (25.0, 30.0, 35.0, 40.0, 45.0)
AGREEMENT = 0.02
# Differences below this (mm³/min) count as agreement where a rate is near zero (25 Hz)
RATE_FLOOR_MM3_PER_MIN = 0.002
COMMAND_TARGET_S = TRIAL_DURATION_S / 1000.0


def compare_integrations(config: RigConfig, flow: float) -> None:
    """Averaged vs full 40-minute trials: removal rate, v/v0, wall time of each."""
    full_dose = config.lysis.reference_concentration_iu_per_ml
    cases = [(f, 0.0) for f in AGREEMENT_FREQUENCIES_HZ] + [(0.0, full_dose),
                                                           (TRIAL_FREQUENCY_HZ, full_dose)]
    print(f'averaged vs full, 40-min trials (seed 0, flow {flow:g} ml/h; target within '
          f'{AGREEMENT:.0%}):')
    print(f'  {"case":>22} {"rate full":>10} {"averaged":>10} {"diff":>7} {"v/v0 full":>10} '
          f'{"averaged":>9} {"diff":>7} {"t full":>7} {"t avg":>6}')
    for frequency, concentration in cases:
        walls, results = [], []
        for integration in ('full', 'averaged'):
            start = time.perf_counter()
            results.append(experiments.run_trial(config, frequency, TRIAL_DURATION_S, 0, flow,
                                                 concentration, integration=integration))
            walls.append(time.perf_counter() - start)
        full, averaged = results
        rate_diff = abs(averaged.removal_rate_mm3_per_min - full.removal_rate_mm3_per_min)
        rate_rel = rate_diff / max(abs(full.removal_rate_mm3_per_min), 1e-300)
        ratio_rel = abs(averaged.volume_ratio - full.volume_ratio) / full.volume_ratio
        ok = (rate_rel <= AGREEMENT or rate_diff <= RATE_FLOOR_MM3_PER_MIN) and (
            ratio_rel <= AGREEMENT)
        case = f'{frequency:g} Hz' + (f' + {concentration:g} IU/ml' if concentration else '')
        print(f'  {case:>22} {full.removal_rate_mm3_per_min:10.4f} '
              f'{averaged.removal_rate_mm3_per_min:10.4f} {rate_rel:7.2%} '
              f'{full.volume_ratio:10.4f} {averaged.volume_ratio:9.4f} {ratio_rel:7.2%} '
              f'{walls[0]:6.1f}s {walls[1]:5.2f}s {"ok" if ok else "MISS"}', flush=True)


def command_wall_s() -> tuple[float, str]:
    """Wall time of the whole 40-minute averaged command, start-up included."""
    command = [sys.executable, '-m', 'clot_ros', 'sweep', '--freqs', f'{TRIAL_FREQUENCY_HZ:g}',
               '--duration-s', f'{TRIAL_DURATION_S:g}', '--quiet', '--workers', '1']
    start = time.perf_counter()
    out = subprocess.run(command, capture_output=True, text=True, check=True)
    return time.perf_counter() - start, out.stdout.splitlines()[-1].split()[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--quick', action='store_true', help='skip the 40-minute trial')
    args = parser.parse_args()
    config = load_rig_config()
    flow = config.validation.flow_rate_ml_per_h
    inputs = RigInputs.constant(TRIAL_FREQUENCY_HZ, flow)
    RigSimulation(config).advance(0.01, inputs)  # load the compiled kernels

    sim = RigSimulation(config)
    dt = sim.time_step_s(inputs.magnet_angular_velocity_rad_per_s)
    steps = int(round(RESOLUTION_DURATION_S / dt))
    start = time.perf_counter()
    sim.advance(RESOLUTION_DURATION_S, inputs)
    per_step_us = (time.perf_counter() - start) / steps * 1e6
    print(f'integration step (rubbing at 35 Hz): {per_step_us:.2f} us/step '
          f'({config.simulation.steps_per_revolution} steps/turn)')

    start = time.perf_counter()
    for _ in range(TICKS):
        sim.advance(TICK_S, inputs)
    per_tick_us = (time.perf_counter() - start) / TICKS * 1e6
    print(f'advance({TICK_S * 1e3:.0f} ms) call: {per_tick_us:.0f} us '
          f'({TICK_S * 1e6 / per_tick_us:.0f}x real time)')

    if not args.quick:
        sim = RigSimulation(config)
        v0 = sim.state.clot_volume_mm3
        start = time.perf_counter()
        sim.advance(TRIAL_DURATION_S, inputs)
        wall = time.perf_counter() - start
        rate = (sim.state.clot_volume_mm3 - v0) / (TRIAL_DURATION_S / 60.0)
        print(f'40-min trial at 35 Hz: {wall:.1f} s wall = {TRIAL_DURATION_S / wall:.0f}x real '
              f'time (target >= 100x); mean removal {rate:.3f} mm3/min, '
              f'v/v0 = {sim.state.clot_volume_mm3 / v0:.3f}')

    walls = []
    for _ in range(3):
        wall, rate = command_wall_s()
        walls.append(wall)
    best = min(walls)
    print(f'whole command, 40-min averaged trial at 35 Hz (clot-ros sweep, start-up '
          f'included, best of 3): {best:.2f} s = {TRIAL_DURATION_S / best:.0f}x real time '
          f'(target <= {COMMAND_TARGET_S:.1f} s, >= 1000x); removal {rate} mm3/min', flush=True)

    if not args.quick:
        compare_integrations(config, flow)

    frequencies = experiments.frequency_grid(*SWEEP)
    start = time.perf_counter()
    experiments.sweep(config, frequencies, SWEEP_DURATION_S, 1, 0, flow)
    wall = time.perf_counter() - start
    print(f'{len(frequencies)}-frequency sweep, {SWEEP_DURATION_S:g} s each: {wall:.2f} s wall '
          f'(target <= 10 s) = {len(frequencies) * SWEEP_DURATION_S / wall:.0f}x real time')

    print('resolution check, nominal clot, 35 Hz, '
          f'{RESOLUTION_DURATION_S:g} s (removal rate mm3/min; cap scaled with the step):')
    default_steps = config.simulation.steps_per_revolution
    for steps_per_turn in (default_steps // 2, default_steps, 2 * default_steps):
        # the step cap scales too, so that the step really is 1 / (f steps_per_turn)
        cap = config.simulation.max_time_step_s * default_steps / steps_per_turn
        cfg = config.replace_values({'simulation.steps_per_revolution': steps_per_turn,
                                     'simulation.max_time_step_s': cap})
        rate = experiments.nominal_removal_rates(cfg, [TRIAL_FREQUENCY_HZ],
                                                 RESOLUTION_DURATION_S, flow)[0]
        print(f'  {steps_per_turn:4d} steps/turn: {rate:.4f}')
    for interval in (1, config.simulation.front_update_interval_steps):
        cfg = config.replace_values({'simulation.front_update_interval_steps': interval})
        rate = experiments.nominal_removal_rates(cfg, [TRIAL_FREQUENCY_HZ],
                                                 RESOLUTION_DURATION_S, flow)[0]
        print(f'  front update every {interval:3d} steps: {rate:.4f}')


if __name__ == '__main__':
    main()
