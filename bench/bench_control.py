"""Benchmark: issue 13's targets for the rate controller, on held-out clots (seeds >= 200).

For each clot (seed S):

1. *its own optimum*: a sweep of that clot (the trials of ``clot-ros sweep``: a fresh clot
   per frequency, ``SWEEP_TRIAL_S`` each, 1 Hz from 25 to 45 Hz, then 0.25 Hz around the
   best);
2. *seek* from 25 Hz for 30 simulated minutes, closed loop with the camera
   (:func:`clot_ros.rig.offline.run_closed_loop`, what ``clot-ros control`` runs): target
   met when the set point at 10 minutes is within ±2.5 Hz of the optimum and the state says
   converged by then; and the clot removed over 30 minutes is within 10 % of rubbing at the
   optimum all along (physics alone at that frequency);
3. *track* half the optimum's rate for 20 minutes: the true removal over the last 10 within
   ±20 % of the target.

Targets: seek on at least 8 of 10 clots, removal and track on each clot reported. Progress on
stderr, a table at the end, ``--json`` for one JSON object on stdout.

    python bench/bench_control.py                 # 10 clots, seeds 200..209 (~15-30 min)
    python bench/bench_control.py --clots 3 --json
    python bench/bench_control.py --config config/rig_paper.yaml        # another rig file
"""

import argparse
from dataclasses import replace
import json
import sys
import time

import numpy as np

from clot_ros.camera.config import load_camera_config
from clot_ros.physics.config import RigConfig, load_rig_config
from clot_ros.physics.experiments import trial_removal_rate
from clot_ros.physics.simulation import RigInputs, RigSimulation
from clot_ros.rig.offline import ClosedLoopRun, run_closed_loop
from clot_ros.rig.parameters import RateControllerParameters
from clot_ros.units import SECONDS_PER_MINUTE

FIRST_HELD_OUT_SEED = 200
START_HZ = 25.0
FLOW_ML_PER_H = 10.0
SWEEP_TRIAL_S = 60.0
COARSE_HZ = np.arange(25.0, 45.01, 1.0)
FINE_STEP_HZ = 0.25
SEEK_S, SEEK_BY_S, SEEK_TOLERANCE_HZ, MIN_SEEK_PASSES = 1800.0, 600.0, 2.5, 8
REMOVAL_FRACTION = 0.90
TRACK_S, TRACK_LAST_S, TRACK_TOLERANCE = 1200.0, 600.0, 0.20


def optimum(rig: RigConfig, seed: int) -> tuple[float, float]:
    """Return (frequency Hz, rate mm³/min) of the clot's fastest removal (sweep trials)."""
    def rate(f: float) -> float:
        return trial_removal_rate(rig, float(f), SWEEP_TRIAL_S, seed, FLOW_ML_PER_H)
    coarse = {float(f): rate(f) for f in COARSE_HZ}
    best = min(coarse, key=lambda f: coarse[f])
    fine = {f: rate(f) for f in np.arange(best - 1.0, best + 1.01, FINE_STEP_HZ)
            if float(f) not in coarse}
    points = {**coarse, **{float(f): r for f, r in fine.items()}}
    best = min(points, key=lambda f: points[f])
    return best, points[best]


def removed_at(rig: RigConfig, seed: int, frequency_hz: float, duration_s: float) -> float:
    """mm³ removed by rubbing at ``frequency_hz`` all along (physics alone)."""
    sim = RigSimulation(rig, seed=seed)
    start = sim.state.clot_volume_mm3
    sim.advance(duration_s, RigInputs.constant(frequency_hz, FLOW_ML_PER_H))
    return start - sim.state.clot_volume_mm3


def set_point_at(run: ClosedLoopRun, time_s: float) -> float:
    value = float('nan')
    for t, f in run.set_points:
        if t <= time_s:
            value = f
    return value


def volume_at(run: ClosedLoopRun, time_s: float) -> float:
    return run.true_volume_mm3[int(np.searchsorted(run.times_s, time_s))]


def check_clot(rig: RigConfig, seed: int) -> dict:
    camera, estimator = load_camera_config(rig=rig)
    camera = replace(camera, seed=seed)
    started = time.monotonic()
    f_opt, r_opt = optimum(rig, seed)
    print(f'  seed {seed}: optimum {f_opt:.2f} Hz, {r_opt:.3f} mm3/min', file=sys.stderr)
    seek = run_closed_loop(rig, camera, estimator,
                           RateControllerParameters(control_mode='seek'), seed, SEEK_S,
                           START_HZ, flow_rate_ml_per_h=FLOW_ML_PER_H)
    f_10 = set_point_at(seek, SEEK_BY_S)
    converged = seek.converged_at_s is not None and seek.converged_at_s <= SEEK_BY_S
    seek_ok = converged and abs(f_10 - f_opt) <= SEEK_TOLERANCE_HZ
    reference = removed_at(rig, seed, f_opt, SEEK_S)
    removal_ratio = seek.removed_mm3 / reference
    target = 0.5 * r_opt
    track = run_closed_loop(rig, camera, estimator,
                            RateControllerParameters(control_mode='track',
                                                     target_rate_mm3_per_min=target),
                            seed, TRACK_S, START_HZ, flow_rate_ml_per_h=FLOW_ML_PER_H)
    last = (volume_at(track, TRACK_S) - volume_at(track, TRACK_S - TRACK_LAST_S)) / (
        TRACK_LAST_S / SECONDS_PER_MINUTE)
    result = {
        'seed': seed, 'optimum_hz': f_opt, 'optimum_rate_mm3_per_min': r_opt,
        'seek_set_point_at_10_min_hz': f_10, 'seek_converged_at_s': seek.converged_at_s,
        'seek_final_set_point_hz': seek.set_points[-1][1] if seek.set_points else None,
        'seek_ok': seek_ok, 'seek_removed_mm3': seek.removed_mm3,
        'optimum_removed_mm3': reference, 'removal_ratio': removal_ratio,
        'removal_ok': removal_ratio >= REMOVAL_FRACTION,
        'track_target_mm3_per_min': target, 'track_last_10_min_mm3_per_min': last,
        'track_ok': abs(last - target) <= TRACK_TOLERANCE * abs(target),
        'track_final_set_point_hz': track.set_points[-1][1] if track.set_points else None,
        'wall_s': round(time.monotonic() - started, 1)}
    print(f"  seed {seed}: seek {f_10:.2f} Hz at 10 min (converged at "
          f"{seek.converged_at_s}), removal {removal_ratio:.3f} of the optimum's; track "
          f"{last:.3f} vs {target:.3f} mm3/min ({result['wall_s']:.0f} s)", file=sys.stderr)
    return result


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--clots', type=int, default=10, help='held-out clots (default 10)')
    parser.add_argument('--first-seed', type=int, default=FIRST_HELD_OUT_SEED)
    parser.add_argument('--json', action='store_true', help='one JSON object on stdout')
    parser.add_argument('--config', default=None,
                        help='rig config or overlay (default: the shipped config/rig.yaml)')
    args = parser.parse_args()
    if args.first_seed < FIRST_HELD_OUT_SEED:
        parser.error(f'--first-seed: held-out clots are seeds >= {FIRST_HELD_OUT_SEED}')
    rig = load_rig_config(args.config)
    results = []
    for index in range(args.clots):
        print(f'clot {index + 1} of {args.clots}', file=sys.stderr)
        results.append(check_clot(rig, args.first_seed + index))
    seek_passes = sum(r['seek_ok'] for r in results)
    needed = int(np.ceil(MIN_SEEK_PASSES / 10 * args.clots))
    summary = {
        'clots': args.clots, 'seek_passes': seek_passes, 'seek_needed': needed,
        'seek_met': seek_passes >= needed,
        'removal_passes': sum(r['removal_ok'] for r in results),
        'removal_ratio_median': float(np.median([r['removal_ratio'] for r in results])),
        'track_passes': sum(r['track_ok'] for r in results)}
    print(f'{"seed":>5} {"opt Hz":>7} {"f@10min":>8} {"conv s":>7} {"removal":>8} '
          f'{"track":>8} {"target":>8}', file=sys.stderr)
    for r in results:
        print(f"{r['seed']:5d} {r['optimum_hz']:7.2f} {r['seek_set_point_at_10_min_hz']:8.2f} "
              f"{r['seek_converged_at_s'] or float('nan'):7.0f} {r['removal_ratio']:8.3f} "
              f"{r['track_last_10_min_mm3_per_min']:8.3f} {r['track_target_mm3_per_min']:8.3f}",
              file=sys.stderr)
    print(f"seek within ±{SEEK_TOLERANCE_HZ} Hz by 10 min: {seek_passes} of {args.clots} "
          f"(target {needed}: {'met' if summary['seek_met'] else 'NOT met'}); removal within "
          f"10 %: {summary['removal_passes']} of {args.clots} (median "
          f"{summary['removal_ratio_median']:.3f}); track within ±20 %: "
          f"{summary['track_passes']} of {args.clots}", file=sys.stderr)
    if args.json:
        print(json.dumps({'benchmark': 'control', 'config': args.config or 'config/rig.yaml',
                          'summary': summary, 'results': results}))
    return 0


if __name__ == '__main__':
    sys.exit(main())
