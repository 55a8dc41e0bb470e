"""Benchmark: cost of the magnet-pair field per simulation step, and exact-vs-dipole error.

Prints (stdout) a table of the dipole model's relative error against the exact cylinder
model at the rig's distances, and the cost of one field + gradient + force + torque
evaluation at the robot, called inside a compiled loop (as the dynamics kernel does) and
from Python. Run: ``python bench/bench_magnets.py``.
"""

import math
import time

from numba import njit
import numpy as np

from clot_ros.physics import magnets

DIAMETER_M = 0.019
LENGTH_M = 0.019
REMANENCE_T = magnets.remanence_from_pole_face_field(0.552, DIAMETER_M, LENGTH_M)
LOOP_STEPS = 200_000
PYTHON_CALLS = 20_000


@njit(cache=True)
def _step_loop(n_steps: int, distance_m: float, use_dipole: bool) -> float:
    moment = np.array([0.0, 8e-4, 0.0])
    total = 0.0
    for step in range(n_steps):
        phi = 1e-3 * step
        field, gradient = magnets.pair_field_and_gradient(
            1e-4 * math.sin(phi), 2e-4, -1e-4, phi, distance_m, 0.5 * DIAMETER_M, LENGTH_M,
            REMANENCE_T, use_dipole)
        force, torque = magnets.force_and_torque_on_dipole(moment, gradient, field)
        total += force[0] + torque[0]
    return total


def main() -> None:
    base = magnets.MagnetPairConfig(DIAMETER_M, LENGTH_M, REMANENCE_T, 0.0667)
    distance_m = magnets.magnet_distance_for_mean_field(base, 5.5e-3)
    print(f'default magnet distance d = {distance_m * 1e3:.3f} mm (mean |B| = 5.5 mT at origin)')
    print('\ndipole vs exact cylinder, relative error over one turn, robot offsets in catheter')
    print(f'{"d (mm)":>8} {"offset":>18} {"max |dB|/|B|":>14} {"max |dG|/|G|":>14}')
    for d_mm in (30.0, 50.0, distance_m * 1e3, 100.0):
        exact = magnets.MagnetPairConfig(DIAMETER_M, LENGTH_M, REMANENCE_T, d_mm * 1e-3)
        dipole = magnets.MagnetPairConfig(DIAMETER_M, LENGTH_M, REMANENCE_T, d_mm * 1e-3,
                                          magnets.MODEL_DIPOLE)
        for offset in ((0.0, 0.0, 0.0), (0.004, 0.0, 0.0), (0.0, 0.0015, 0.0015)):
            errors_b, errors_g = [], []
            for phi in np.linspace(0.0, 2 * np.pi, 36, endpoint=False):
                b_e, g_e = magnets.field_and_gradient(offset, phi, exact)
                b_d, g_d = magnets.field_and_gradient(offset, phi, dipole)
                errors_b.append(np.linalg.norm(b_d - b_e) / np.linalg.norm(b_e))
                if np.linalg.norm(g_e) > 1e-9:
                    errors_g.append(np.linalg.norm(g_d - g_e) / np.linalg.norm(g_e))
            g_text = f'{max(errors_g):14.2e}' if errors_g else f'{"(G = 0)":>14}'
            print(f'{d_mm:8.1f} {str(offset):>18} {max(errors_b):14.2e} {g_text}')

    print('\ncost of B, grad B, force and torque at the robot (two magnets)')
    for model in magnets.FIELD_MODELS:
        use_dipole = model == magnets.MODEL_DIPOLE
        _step_loop(10, distance_m, use_dipole)  # compile / load cache
        start = time.perf_counter()
        _step_loop(LOOP_STEPS, distance_m, use_dipole)
        per_step_us = (time.perf_counter() - start) / LOOP_STEPS * 1e6
        config = magnets.MagnetPairConfig(DIAMETER_M, LENGTH_M, REMANENCE_T, distance_m, model)
        start = time.perf_counter()
        for n in range(PYTHON_CALLS):
            magnets.field_and_gradient((1e-4, 2e-4, -1e-4), 1e-3 * n, config)
        per_call_us = (time.perf_counter() - start) / PYTHON_CALLS * 1e6
        print(f'{model:>9}: {per_step_us:6.2f} us/step in a compiled loop, '
              f'{per_call_us:6.2f} us/call from Python')


if __name__ == '__main__':
    main()
