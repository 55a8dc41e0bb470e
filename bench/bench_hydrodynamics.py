"""Hydrodynamics of the helix under each method: propulsion bounds, A/B/D, model speeds.

Prints (stdout) the tables of docs/model.md, "Propulsion bounds" and "Tail drag:
regularized Stokeslets":

- the force-free swimming speed of the helix alone as a fraction of pitch x frequency, over
  wire diameters 20-100 um with the paper's 346 um read as the outer or the mean diameter,
  for Gray-Hancock, Lighthill and regularized Stokeslets, and the c_t/c_n RFT would need
  for the paper's 15 mm/s (0.74 of lambda f);
- A, B, D and the stall thrust at 35 Hz of the configured (50 um) wire under each method;
- the Stokeslet discretisation's convergence and cost;
- (without --quick) the rig model's settled swimming speed at 35 Hz (robot resting on the
  catheter wall, as gravity puts it) and free step-out frequency for each tail method, and
  the change the gap-dependent axial wall factor makes.

Run: ``python bench/bench_hydrodynamics.py [--quick]``.
"""

import argparse
import math
import time

import numpy as np

from clot_ros.physics import experiments, model, propulsion, stokeslet
from clot_ros.physics.config import RigConfig, load_rig_config
from clot_ros.physics.paper import SWIM_FREQUENCY_HZ as PAPER_SWIM_FREQUENCY_HZ
from clot_ros.physics.paper import SWIM_SPEED_M_PER_S as PAPER_SWIM_SPEED_M_PER_S
from clot_ros.physics.simulation import RigInputs, RigSimulation

WIRE_DIAMETERS_M = (20e-6, 30e-6, 50e-6, 70e-6, 100e-6)
FREQUENCY_HZ = PAPER_SWIM_FREQUENCY_HZ
SETTLE_S = 3.0
MEASURE_S = 1.0
TAIL_METHODS = ('lighthill', 'gray_hancock', 'stokeslet', 'stokeslet_with_head')


def bounds(config: RigConfig) -> None:
    template = model.helix(config)
    diameter = config.robot.tail_outer_diameter_m
    mu = config.fluid.viscosity_pa_s
    fraction_needed = PAPER_SWIM_SPEED_M_PER_S / (template.pitch_m * FREQUENCY_HZ)
    print(f'helix alone, U/(lambda f) (speed at {FREQUENCY_HZ:g} Hz, mm/s); '
          f'paper: {fraction_needed:.2f}')
    header = 'wire um  reading ' + ''.join(f'{m:>22}' for m in propulsion.METHODS)
    print(header + f'{"rho for paper":>16}')
    spans: dict[str, list[float]] = {m: [] for m in propulsion.METHODS}
    for wire in WIRE_DIAMETERS_M:
        for outer in (True, False):
            geometry = propulsion.tail_geometry(template, diameter, wire, outer)
            row = f'{wire * 1e6:7.0f}  {"outer" if outer else "mean ":7} '
            for method in propulsion.METHODS:
                p = propulsion.helix_propulsion(geometry, mu, method)
                frac = p.speed_fraction_of_pitch()
                spans[method].append(frac)
                speed = frac * geometry.pitch_m * FREQUENCY_HZ
                row += f'{frac:14.3f} ({speed * 1e3:4.2f})'
            rho = propulsion.ratio_needed(geometry.pitch_angle_rad, fraction_needed)
            print(row + f'{rho:16.3f}')
    for method, values in spans.items():
        lam_f = template.pitch_m * FREQUENCY_HZ
        print(f'  {method:13} {min(values):.2f}-{max(values):.2f} of lambda f '
              f'({min(values) * lam_f * 1e3:.1f}-{max(values) * lam_f * 1e3:.1f} mm/s)')


def coefficients(config: RigConfig) -> None:
    geometry = model.helix(config)
    print(f'\nconfigured wire {2e6 * geometry.wire_radius_m:.0f} um, R = '
          f'{geometry.helix_radius_m * 1e6:.0f} um, theta = '
          f'{math.degrees(geometry.pitch_angle_rad):.1f} deg')
    print(f'{"method":20}{"A N s/m":>11}{"B N s":>11}{"D N m s":>11}{"U/(lf)":>8}'
          f'{"stall uN":>10}')
    for method in TAIL_METHODS:
        cfg = config.replace_values({'hydrodynamics.tail_coefficients': method})
        k = model.tail_resistance_matrix(cfg)
        p = propulsion.Propulsion(float(k[0, 0]), float(abs(k[0, 3])), float(k[3, 3]),
                                  geometry.pitch_m)
        print(f'{method:20}{p.drag_n_s_per_m:11.3e}{p.coupling_n_s:11.3e}'
              f'{p.rotational_drag_n_m_s:11.3e}{p.speed_fraction_of_pitch():8.3f}'
              f'{p.stall_thrust_n(FREQUENCY_HZ) * 1e6:10.1f}')
    print('  (stokeslet_with_head: the tail share K_pair - K_head of head + tail; its U/(lf)\n'
          "   leaves out the head's own drag and is not a swimming speed)")


def convergence(config: RigConfig) -> None:
    geometry = model.helix(config)
    mu = config.fluid.viscosity_pa_s
    head = model.head_cylinder(config)
    print('\nStokeslet convergence (configured helix; cold compute, one process)')
    print(f'{"points/blob":>12}{"A":>11}{"B":>11}{"D":>11}{"U/(lf)":>8}{"cost s":>8}')
    for ppb in (1.0, 2.0, 4.0, 8.0):
        disc = stokeslet.StokesletDiscretisation(points_per_blob=ppb)
        start = time.perf_counter()
        k = stokeslet.compute_tail_resistance(geometry, mu, disc, None)
        cost = time.perf_counter() - start
        print(f'{ppb:12.1f}{k[0, 0]:11.4e}{abs(k[0, 3]):11.4e}{k[3, 3]:11.4e}'
              f'{2 * math.pi * abs(k[0, 3]) / (k[0, 0] * geometry.pitch_m):8.4f}{cost:8.2f}')
    print(f'{"head points":>12}{"A":>11}{"B":>11}{"D":>11}{"sphere err":>11}{"cost s":>8}')
    for n in (300, 600, 1200):
        disc = stokeslet.StokesletDiscretisation(head_points=n)
        start = time.perf_counter()
        k = stokeslet.compute_tail_resistance(geometry, mu, disc, head)
        cost = time.perf_counter() - start
        sphere = stokeslet.sphere_resistance(1.0, 1.0, disc)[0, 0] / (6 * math.pi) - 1.0
        print(f'{n:12d}{k[0, 0]:11.4e}{abs(k[0, 3]):11.4e}{k[3, 3]:11.4e}'
              f'{sphere:+11.4f}{cost:8.2f}')


def settled_speed_m_per_s(config: RigConfig, frequency_hz: float) -> tuple[float, float]:
    """Axial speed of the free robot resting on the catheter's floor, and its mean height."""
    sim = RigSimulation(config, clot_enabled=False, clot_sample=model.ClotSample())
    floor = -(config.catheter.radius_m - 0.5 * config.robot.head_diameter_m)
    sim.place_robot((0.0, 0.0, floor))
    inputs = RigInputs.constant(frequency_hz)
    sim.advance(SETTLE_S, inputs)
    start = sim.state.position_m.copy()
    sim.advance(MEASURE_S, inputs)
    end = sim.state.position_m
    return float((end[0] - start[0]) / MEASURE_S), float(0.5 * (start[2] + end[2]))


def model_speeds(config: RigConfig) -> None:
    print(f'\nrig model, free robot (no clot), {FREQUENCY_HZ:g} Hz')
    print(f'{"tail":20}{"axial wall":>11}{"settled mm/s":>13}{"head z mm":>10}'
          f'{"sinking mm/s":>13}{"step-out Hz":>12}')
    for method in TAIL_METHODS:
        for wall in ('centred', 'gap'):
            cfg = config.replace_values({'hydrodynamics.tail_coefficients': method,
                                         'hydrodynamics.head_axial_wall_factor': wall})
            settled, z = settled_speed_m_per_s(cfg, FREQUENCY_HZ)
            sinking = experiments.swimming_speed_m_per_s(cfg, FREQUENCY_HZ)
            step_out = experiments.step_out_frequency_hz(cfg) if wall == 'centred' else math.nan
            print(f'{method:20}{wall:>11}{settled * 1e3:13.3f}{z * 1e3:10.3f}'
                  f'{sinking * 1e3:13.3f}{step_out:12.2f}')
    print('  (settled: placed on the floor, 3 s to settle, measured over 1 s; sinking: '
          'experiments.swimming_speed_m_per_s, from the rig centre; step-out: '
          'experiments.step_out_frequency_hz, zeta_x as calibrated for Lighthill)')


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--quick', action='store_true', help='skip the rig-model runs')
    args = parser.parse_args()
    np.set_printoptions(precision=4)
    config = load_rig_config()
    bounds(config)
    coefficients(config)
    convergence(config)
    if not args.quick:
        model_speeds(config)


if __name__ == '__main__':
    main()
