"""Issue 13's targets, a smaller version of bench/bench_control.py: one held-out clot.

The clot of seed 200 (held out: the calibration never saw it) is swept for its own optimum,
then the controller runs closed loop on the physics and the camera (what ``clot-ros control``
runs): seek from 25 Hz reaches the optimum within ±2.5 Hz and says converged within 10
simulated minutes; track at half the optimum's rate holds the true rate within ±20 % over
the last 10 of 20 minutes.
"""

from dataclasses import replace

import numpy as np
import pytest

from clot_ros.camera.config import load_camera_config
from clot_ros.physics.config import load_rig_config
from clot_ros.physics.experiments import trial_removal_rate
from clot_ros.rig.offline import run_closed_loop
from clot_ros.rig.parameters import RateControllerParameters

SEED = 200
START_HZ = 25.0


@pytest.fixture(scope='module')
def rig():
    return load_rig_config()


@pytest.fixture(scope='module')
def clot_optimum(rig):
    rates = {float(f): trial_removal_rate(rig, float(f), 60.0, SEED, 10.0)
             for f in np.arange(30.0, 42.01, 0.5)}
    best = min(rates, key=lambda f: rates[f])
    return best, rates[best]


def _run(rig, mode, duration_s, **params):
    camera, estimator = load_camera_config(rig=rig)
    return run_closed_loop(rig, replace(camera, seed=SEED), estimator,
                           RateControllerParameters(control_mode=mode, **params), SEED,
                           duration_s, START_HZ)


@pytest.mark.slow
def test_seek_from_25_hz_finds_this_clots_optimum_within_ten_minutes(rig, clot_optimum):
    run = _run(rig, 'seek', 600.0)
    assert run.converged_at_s is not None, run.final_state
    assert run.final_state['converged'] == 'true'
    assert float(run.final_state['set_point_hz']) == pytest.approx(clot_optimum[0], abs=2.5)


@pytest.mark.slow
def test_track_holds_half_the_best_rate_over_the_last_ten_of_twenty_minutes(rig,
                                                                             clot_optimum):
    target = 0.5 * clot_optimum[1]
    run = _run(rig, 'track', 1200.0, target_rate_mm3_per_min=target)
    times = np.asarray(run.times_s)
    volumes = np.asarray(run.true_volume_mm3)
    last = times >= 600.0
    achieved = np.polyfit(times[last] / 60.0, volumes[last], 1)[0]
    assert achieved == pytest.approx(target, rel=0.2)
