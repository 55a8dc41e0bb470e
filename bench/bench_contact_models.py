"""Speed of one clot-contact model: the integration step while rubbing and the 26-frequency sweep.

Per step: the minimum (and median) of six 3-s stretches of rubbing at 35 Hz, each after a 1-s
approach; sweep: the 26 frequencies 20-45 Hz at 8 s each (one clot), the minimum of two.
Compilation is excluded (a warm-up call loads the cached kernels).

    python bench/bench_contact_models.py                                  # the paper model
    python bench/bench_contact_models.py --config config/rig_mechanisms.yaml

To compare with another tree (e.g. main before a change), run this file from each tree in turn,
interleaved, with that tree first on PYTHONPATH (docs/model.md, "Physics v2: performance").
"""

import argparse
import statistics
import time

from clot_ros.physics import experiments
from clot_ros.physics.config import load_rig_config
from clot_ros.physics.simulation import RigInputs, RigSimulation

FREQUENCY_HZ = 35.0
APPROACH_S = 1.0
STRETCH_S = 3.0
STRETCHES = 6
SWEEP = (20.0, 45.0, 1.0)
SWEEP_DURATION_S = 8.0
SWEEPS = 2


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--config', default=None, metavar='RIG_YAML',
                        help='rig model file (default: config/rig.yaml)')
    args = parser.parse_args()
    config = load_rig_config(args.config)
    flow = config.validation.flow_rate_ml_per_h
    inputs = RigInputs.constant(FREQUENCY_HZ, flow)
    RigSimulation(config).advance(0.01, inputs)  # load the compiled kernels
    per_step = []
    for _ in range(STRETCHES):
        sim = RigSimulation(config)
        sim.advance(APPROACH_S, inputs)
        steps = round(STRETCH_S / sim.time_step_s(inputs.magnet_angular_velocity_rad_per_s))
        start = time.perf_counter()
        sim.advance(STRETCH_S, inputs)
        per_step.append((time.perf_counter() - start) / steps * 1e6)
    frequencies = experiments.frequency_grid(*SWEEP)
    walls = []
    for _ in range(SWEEPS):
        start = time.perf_counter()
        experiments.sweep(config, frequencies, SWEEP_DURATION_S, 1, 0, flow)
        walls.append(time.perf_counter() - start)
    print(f'{config.clot.contact_model}: step {min(per_step):.3f} us (min of {STRETCHES}; '
          f'median {statistics.median(per_step):.3f}), {len(frequencies)}-frequency sweep '
          f'{min(walls):.2f} s (min of {SWEEPS})')


if __name__ == '__main__':
    main()
