"""The paper's explanations of its two cut-offs, checked against its own numbers and the model.

The paper (Section III, Fig. 8 and the conclusion) attributes the negligible removal below
~20 Hz to "the flow against the helical robot" (the robot "does not generate sufficient thrust
to come into contact with the clot") and the negligible removal at and above 45 Hz to "the
increased damping during rubbing at relatively high frequencies", below the measured free
step-out of 67.3 Hz. This script prints (stdout) the numbers behind docs/model.md, "Why no
mechanism narrows the curve":

1. **Flow, from the paper's numbers alone.** The Poiseuille flow of 10 ml/h in the 4 mm
   catheter (mean and axis speed) against the paper's own swimming speed (15 mm/s at 35 Hz,
   linear in frequency up to step-out): the frequency below which that flow could hold the
   robot off the clot, and the flow rate that would put the cut-off at 20 Hz.
2. **Flow, in the rig model.** The settled robot's axial speed at 35 Hz in still fluid and
   against 10 ml/h (:func:`experiments.swimming_speed_m_per_s`) for each tail method; the
   system is linear in the drive and the flow (Stokes flow), so the speed is a f - b Q: the
   frequency where it vanishes (the robot no longer reaches the clot) is b Q / a.
3. **Damping, as a torque budget.** For the robot to fall out of step at 45 Hz while rubbing,
   the clot must load it with 1 - 45 / 67.3 = 33 % of the largest magnetic torque m |B|
   (the drag torque grows linearly with the rate and reaches m |B| at the free step-out).
   The largest torque that frictional contact can apply is mu x (normal load) x (helix
   radius), with mu at the calibration's upper bound and the normal load at most the helix's
   stall thrust at 45 Hz (its whole thrust pressed on the clot), for each hydrodynamic method.
   The other bound: the whole tail buried in clot that flows like a liquid of viscosity
   eta_c adds (eta_c / eta) x the tail's rotational drag D; the eta_c that gives the needed
   damping (the needed torque / 45 Hz's rate).

Run: ``python bench/cutoff_mechanisms.py`` (~5 s).
"""

import argparse
import math

from clot_ros.physics import experiments, model, paper, propulsion
from clot_ros.physics.config import RigConfig, load_rig_config

PAPER_STEP_OUT_HZ = paper.STEP_OUT_HZ
PAPER_SWIM_FREQUENCY_HZ = paper.SWIM_FREQUENCY_HZ
PAPER_SWIM_SPEED_M_PER_S = paper.SWIM_SPEED_M_PER_S
PAPER_LOW_CUTOFF_HZ = paper.NEGLIGIBLE_AT_OR_BELOW_HZ    # paper III: negligible at and below
PAPER_HIGH_CUTOFF_HZ = paper.NEGLIGIBLE_AT_OR_ABOVE_HZ   # ... and at and above
TAIL_METHODS = ('lighthill', 'gray_hancock', 'stokeslet', 'stokeslet_with_head')
MODEL_FREQUENCY_HZ = 35.0


def flow_from_paper(config: RigConfig) -> None:
    flow_rate = config.validation.flow_rate_ml_per_h
    mean = model.poiseuille_mean_speed_m_per_s(config, flow_rate)
    axis = 2.0 * mean                                   # Poiseuille: axis speed = 2 x mean
    per_hz = PAPER_SWIM_SPEED_M_PER_S / PAPER_SWIM_FREQUENCY_HZ
    print("1. Flow against the robot, from the paper's numbers")
    print(f'   {flow_rate:g} ml/h in a {2e3 * config.catheter.radius_m:.1f} mm bore: mean '
          f'{1e3 * mean:.3f} mm/s, on the axis {1e3 * axis:.3f} mm/s')
    print(f"   paper's robot: {1e3 * per_hz:.3f} mm/s per Hz; at {PAPER_LOW_CUTOFF_HZ:g} Hz "
          f'{1e3 * per_hz * PAPER_LOW_CUTOFF_HZ:.2f} mm/s = '
          f'{per_hz * PAPER_LOW_CUTOFF_HZ / axis:.0f} x the fastest flow')
    print(f'   the flow on the axis outruns it only below {axis / per_hz:.2f} Hz; a cut-off at '
          f'{PAPER_LOW_CUTOFF_HZ:g} Hz needs '
          f'{flow_rate * per_hz * PAPER_LOW_CUTOFF_HZ / axis:.0f} ml/h')


def flow_in_model(config: RigConfig) -> None:
    flow_rate = config.validation.flow_rate_ml_per_h
    print(f'2. Flow against the settled robot in the rig model ({MODEL_FREQUENCY_HZ:g} Hz, '
          f'{flow_rate:g} ml/h)')
    print('   tail method           still (mm/s)  vs flow (mm/s)  stops below (Hz)  '
          f'flow for {PAPER_LOW_CUTOFF_HZ:g} Hz (ml/h)')
    for method in TAIL_METHODS:
        cfg = config.replace_values({'hydrodynamics.tail_coefficients': method})
        still = experiments.swimming_speed_m_per_s(cfg, MODEL_FREQUENCY_HZ)
        against = experiments.swimming_speed_m_per_s(cfg, MODEL_FREQUENCY_HZ, flow_rate)
        per_hz = still / MODEL_FREQUENCY_HZ                   # a
        per_ml_per_h = (still - against) / flow_rate          # b
        stops = flow_rate * per_ml_per_h / per_hz
        needed = PAPER_LOW_CUTOFF_HZ * per_hz / per_ml_per_h
        print(f'   {method:<22}{1e3 * still:>12.3f}{1e3 * against:>16.3f}{stops:>18.2f}'
              f'{needed:>24.0f}', flush=True)


def damping_budget(config: RigConfig) -> None:
    props = model.robot_properties(config)
    torque_max = props.moment_a_m2 * config.magnets.target_mean_field_t
    needed = 1.0 - PAPER_HIGH_CUTOFF_HZ / PAPER_STEP_OUT_HZ
    mu_max = max(config.calibration.friction_bounds)  # the mechanisms' physical range
    radius = 0.5 * config.robot.tail_outer_diameter_m
    helix = model.helix(config)
    print(f'3. Torque budget of a step-out at {PAPER_HIGH_CUTOFF_HZ:g} Hz while rubbing '
          f'(free step-out {PAPER_STEP_OUT_HZ:g} Hz)')
    print(f'   m |B| = {torque_max:.3g} N m at {1e3 * config.magnets.target_mean_field_t:g} mT; '
          f'the clot must take {100 * needed:.0f} % of it: {needed * torque_max:.3g} N m')
    print(f'   friction torque bound: mu = {mu_max:g} x stall thrust at '
          f'{PAPER_HIGH_CUTOFF_HZ:g} Hz x helix radius {1e6 * radius:.0f} um')
    print('   method          stall thrust (uN)  friction torque (N m)  share of the need  '
          'buried-tail eta_c (Pa s)')
    eta = config.fluid.viscosity_pa_s
    damping_needed = needed * torque_max / (2.0 * math.pi * PAPER_HIGH_CUTOFF_HZ)
    for method in propulsion.METHODS:
        prop = propulsion.helix_propulsion(helix, eta, method)
        thrust = prop.stall_thrust_n(PAPER_HIGH_CUTOFF_HZ)
        friction = mu_max * thrust * radius
        eta_clot = eta * damping_needed / prop.rotational_drag_n_m_s
        print(f'   {method:<16}{1e6 * thrust:>17.1f}{friction:>23.3g}'
              f'{friction / (needed * torque_max):>19.2%}{eta_clot:>26.1f}', flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.parse_args()
    config = load_rig_config()
    flow_from_paper(config)
    flow_in_model(config)
    damping_budget(config)


if __name__ == '__main__':
    main()
