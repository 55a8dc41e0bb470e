"""Two-timescale integration of long trials: the robot's orbit, then large steps of the clot.

The robot locks onto a periodic orbit within a few turns of the magnets, while the clot
changes over minutes. :func:`advance_averaged` alternates

1. full integration (:meth:`RigSimulation.advance`, the reference dynamics) over
   ``averaging.settle_turns`` turns, to reach the orbit of the current clot, and then over
   ``averaging.measure_turns`` turns, over which it measures the orbit averages: eq. 17's
   removal integral per quadrant of the tip (which sets where on the front the rubbing
   acts), the robot's axial drift (it follows the receding front) and the fastest move of a
   front cell;
2. a jump (:meth:`RigSimulation.jump`) of a whole number of turns that applies those
   averages (and the lysis of the inputs) to the clot in one front update, as long as no
   front cell moves more than ``averaging.max_front_step_m``, the robot drifts less than
   ``averaging.max_drift_m`` and the jump lasts at most ``averaging.max_jump_s``;

and integrates the last stretch (shorter than two solves) in full, so that the final state
is a real orbit. The first ``averaging.full_start_s`` seconds of a trial (the approach and
the first impact on the clot, a transient with no orbit to average; 8 s, the length of the
validation and calibration trials, which are therefore the same under both schemes) are
integrated in full too. Every call re-solves the orbit first, so a change of the inputs
(frequency, flow, agent) between calls is always followed by full integration. The fully
integrated turns are simulated time like any other (the clot changes during them as usual).
With the magnets at rest there is no orbit: ``averaging.still_period_s`` stands in for the
turn (the lysis front recedes at a constant speed, so the jumps are exact there).

Results depend only on (config, seed, inputs, duration), as with full integration; the
benchmark (bench/bench_physics.py) and test/physics/test_averaging.py compare the two.
"""

from typing import Literal

import numpy as np

from clot_ros.physics.simulation import RigInputs, RigSimulation, RigState

Integration = Literal['full', 'averaged']
INTEGRATIONS: tuple[Integration, ...] = ('full', 'averaged')
# Full integration of a long trial runs in calls of at most this many simulated seconds, so
# that Ctrl-C (which takes effect between compiled calls) is never more than ~1 s away.
FULL_CHUNK_S = 30.0


def period_s(sim: RigSimulation, inputs: RigInputs) -> float:
    """One turn of the magnets (s); ``averaging.still_period_s`` when they are at rest."""
    omega = abs(inputs.magnet_angular_velocity_rad_per_s)
    if omega > 0.0:
        return 2.0 * np.pi / omega
    return sim.config.averaging.still_period_s


def advance_full(sim: RigSimulation, duration_s: float, inputs: RigInputs) -> RigState:
    """:meth:`RigSimulation.advance` in calls of at most FULL_CHUNK_S (one call up to it)."""
    remaining = duration_s
    while remaining > FULL_CHUNK_S:
        sim.advance(FULL_CHUNK_S, inputs)
        remaining -= FULL_CHUNK_S
    return sim.advance(remaining, inputs)


def advance_averaged(sim: RigSimulation, duration_s: float, inputs: RigInputs) -> RigState:
    """Advance ``duration_s`` seconds with the two-timescale scheme (module docstring)."""
    if not (np.isfinite(duration_s) and duration_s >= 0.0):
        raise ValueError(f'duration_s must be finite and >= 0, got {duration_s!r}')
    a = sim.config.averaging
    turn = period_s(sim, inputs)
    solve_s = (a.settle_turns + a.measure_turns) * turn
    # the time left is counted down by the durations advanced (not read back from the
    # simulation's clock, whose sum of steps differs in the last digits)
    start_s = min(max(a.full_start_s - sim.state.time_s, 0.0), duration_s)
    if start_s > 0.0:  # the approach and the first impact: no orbit to average yet
        advance_full(sim, start_s, inputs)
    remaining_s = duration_s - start_s
    while remaining_s > 2.0 * solve_s:
        sim.advance(a.settle_turns * turn, inputs)
        t0, x0, integral0 = sim.orbit_totals()
        front0 = sim.clot_shape().x_front_m
        # a phase-slipping robot (past its step-out) has no one-turn orbit: its slips recur
        # every f / sqrt(f^2 - f_s^2) turns (Adler), so it is measured over more turns
        # (while the time left holds two such solves; else the usual window)
        measure = a.measure_turns
        slip_solve_s = (a.settle_turns + a.slip_measure_turns) * turn
        slipping = sim.state.stepped_out
        if slipping and remaining_s - a.settle_turns * turn > 2.0 * slip_solve_s:
            measure = a.slip_measure_turns
        sim.advance(measure * turn, inputs)
        t1, x1, integral1 = sim.orbit_totals()
        remaining_s -= (a.settle_turns + measure) * turn
        if sim.state.stepped_out != slipping:
            # at the cliff's edge: it slipped or re-locked within the window, so there was
            # no orbit to extrapolate; these turns stay fully integrated, no jump
            continue
        measured_s = t1 - t0
        shape = sim.clot_shape()
        speeds = (shape.x_front_m - front0) / measured_s
        front_speed = float(np.max(speeds))
        drift_speed = abs(x1 - x0) / measured_s
        longest = a.max_jump_s
        if front_speed > 0.0:
            longest = min(longest, a.max_front_step_m / front_speed)
        if drift_speed > 0.0:
            longest = min(longest, a.max_drift_m / drift_speed)
        # leave room for one more solve and the final full stretch
        longest = min(longest, remaining_s - 2.0 * solve_s)
        turns = int(longest / turn)
        if turns < 1:
            continue
        jump_s = turns * turn
        sim.jump(jump_s, (integral1 - integral0) * (jump_s / measured_s),
                 (x1 - x0) * (jump_s / measured_s), inputs)
        remaining_s -= jump_s
    return advance_full(sim, max(remaining_s, 0.0), inputs)


def advance(sim: RigSimulation, duration_s: float, inputs: RigInputs,
            integration: Integration) -> RigState:
    """Advance with full integration (the reference) or the averaged scheme."""
    if integration == 'averaged':
        return advance_averaged(sim, duration_s, inputs)
    if integration == 'full':
        return advance_full(sim, duration_s, inputs)
    raise ValueError(f'integration must be one of {", ".join(INTEGRATIONS)}, got '
                     f'{integration!r}')
