"""robot_sim's lock-step loop without ROS: a fake wall clock and recorded callbacks."""

import pytest

from clot_ros.rig.lockstep import TICK_NS, LockstepScheduler

JOINTS, FLOW = '/magnets/joint_states', '/pump/flow_rate_ml_per_h'


class FakeRig:
    """The node's side of the scheduler: what it integrated, published and armed."""

    def __init__(self, connected=(JOINTS, FLOW), real_time_factor=0.0, duration_ticks=0):
        self.now_s = 100.0
        self.queued: list[tuple[str, int | None]] = []  # received, not delivered yet
        self.connected = set(connected)
        self.advanced: list[int] = []
        self.published: list[int] = []
        self.pacing: list[bool] = []
        self.late: list[tuple[list[str], int]] = []
        self.finished: list[int] = []
        self.scheduler = LockstepScheduler(
            (JOINTS,), (FLOW,), wall_clock_s=lambda: self.now_s,
            connected_inputs=lambda: self.connected, advance=self.advanced.append,
            publish=self.published.append, set_pacing=self.pacing.append,
            on_late=lambda missing, tick: self.late.append((missing, tick)),
            on_finish=self.finished.append, drain_inputs=self._drain,
            duration_ns=duration_ticks * TICK_NS,
            real_time_factor=real_time_factor, input_timeout_s=2.0, startup_timeout_s=3.0)

    def _drain(self) -> None:
        queued, self.queued = self.queued, []
        for topic, stamp_ns in queued:
            self.scheduler.offer(topic, stamp_ns)

    def feed(self, tick: int) -> None:
        """Send the inputs of ``tick``: a joint state stamped at it, one pump value."""
        self.scheduler.offer(JOINTS, tick * TICK_NS)
        self.scheduler.offer(FLOW)


def test_waits_for_ready_then_publishes_tick_zero():
    rig = FakeRig()
    ready = [False]
    rig.scheduler.request_start(lambda: ready[0])
    rig.scheduler.poll()
    assert not rig.scheduler.started and rig.published == []
    ready[0] = True
    rig.scheduler.poll()
    assert rig.scheduler.started and rig.published == [0]


def test_start_goes_ahead_after_the_start_up_timeout():
    rig = FakeRig()
    rig.scheduler.request_start(lambda: False)
    rig.now_s += 3.1
    rig.scheduler.poll()
    assert rig.published == [0]


def test_each_tick_waits_for_every_connected_input():
    rig = FakeRig()
    rig.scheduler.request_start()
    rig.scheduler.poll()
    # Tick 0 waits for nothing (the inputs first come at t_1): as fast as possible, it steps.
    rig.scheduler.on_pacing_tick()
    assert rig.advanced == [0] and rig.published == [0, 1]
    rig.scheduler.on_pacing_tick()
    assert rig.advanced == [0]  # tick 1's inputs have not arrived
    rig.scheduler.offer(JOINTS, TICK_NS)
    assert rig.advanced == [0]  # the pump's is still missing
    rig.scheduler.offer(FLOW)
    assert rig.advanced == [0, 1] and rig.published == [0, 1, 2]
    rig.feed(2)
    assert rig.advanced == [0, 1, 2]


def test_a_missing_input_times_out_and_is_counted_late():
    rig = FakeRig()
    rig.scheduler.request_start()
    rig.scheduler.poll()
    rig.scheduler.on_pacing_tick()
    rig.scheduler.offer(JOINTS, TICK_NS)
    rig.now_s += 1.0
    rig.scheduler.poll()
    assert rig.advanced == [0] and rig.late == []
    rig.now_s += 1.5
    rig.scheduler.poll()
    assert rig.advanced == [0, 1] and rig.late == [([FLOW], 1)]
    assert rig.scheduler.late_inputs == 1


def test_an_input_without_publisher_is_not_waited_for():
    rig = FakeRig(connected=(JOINTS,))
    rig.scheduler.request_start()
    rig.scheduler.poll()
    rig.scheduler.on_pacing_tick()
    rig.scheduler.offer(JOINTS, TICK_NS)
    assert rig.advanced == [0, 1]


def test_paced_run_steps_only_when_due_and_finishes_at_the_duration():
    rig = FakeRig(real_time_factor=1.0, duration_ticks=3)
    rig.scheduler.request_start()
    rig.scheduler.poll()
    assert rig.pacing == [True]  # armed at once: the pacing timer drives a paced run
    for tick in (1, 2, 3):
        rig.scheduler.on_pacing_tick()  # due: integrate the tick before
        rig.feed(tick)
        assert rig.advanced[-1] == tick - 1
    assert rig.scheduler.finished and rig.finished == [3]
    assert rig.pacing[-1] is False
    assert rig.scheduler.sim_time_s == pytest.approx(0.06)
    rig.scheduler.on_pacing_tick()
    rig.feed(4)
    assert rig.advanced == [0, 1, 2]  # nothing after the end


def test_inputs_arriving_early_count_for_their_tick():
    rig = FakeRig()
    rig.scheduler.request_start()
    rig.scheduler.poll()
    rig.scheduler.offer(JOINTS, 3 * TICK_NS)  # a replay ahead of the clock
    assert rig.advanced == [0]  # tick 0 waits for nothing
    for _ in range(3):
        rig.scheduler.offer(FLOW)  # only the pump's value is missing for ticks 1 to 3
    assert rig.advanced == [0, 1, 2, 3]
    rig.scheduler.offer(FLOW)
    assert rig.advanced == [0, 1, 2, 3]  # tick 4's joint state has not come


def test_inputs_queued_behind_the_watchdog_are_not_late():
    rig = FakeRig()
    rig.scheduler.request_start()
    rig.scheduler.poll()
    rig.scheduler.on_pacing_tick()
    rig.queued = [(JOINTS, TICK_NS), (FLOW, None)]
    rig.now_s += 2.5  # the wall time is up while both sit queued
    rig.scheduler.poll()
    assert rig.advanced == [0, 1] and rig.late == []
    assert rig.scheduler.late_inputs == 0
