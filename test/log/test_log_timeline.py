"""The recorder's clock mapping (clot_ros.log.timeline), without ROS."""

from clot_ros.log.timeline import CLOCK_HISTORY, UNSTAMPED_AFTER_NS, SimTimeline


def test_unstamped_messages_take_the_latest_clock_or_the_one_before_their_source_time():
    timeline = SimTimeline()
    assert timeline.sim_time_of(0) == 0
    for k in range(1, 4):  # /clock k * 20 ms, published at source times 1000 k ns
        timeline.on_clock(k * 20_000_000, 1000 * k)
    assert timeline.sim_time_of(0) == 60_000_000  # unknown source time: the latest
    assert timeline.sim_time_of(2500) == 40_000_000  # published after the second /clock
    assert timeline.sim_time_of(500) == 20_000_000  # before any: the first
    assert timeline.newer_than_clock(3001) and not timeline.newer_than_clock(3000)


def test_a_zero_stamp_late_in_a_run_means_no_stamp():
    timeline = SimTimeline()
    assert not timeline.is_unstamped(0)  # t = 0 at the start is a real stamp
    timeline.on_clock(UNSTAMPED_AFTER_NS + 1)
    assert timeline.is_unstamped(0) and not timeline.is_unstamped(5)


def test_history_is_bounded_and_keeps_the_newest():
    timeline = SimTimeline()
    for k in range(1, 3 * CLOCK_HISTORY):
        timeline.on_clock(k, k)
    assert timeline.sim_time_of(3 * CLOCK_HISTORY - 1) == 3 * CLOCK_HISTORY - 1
    assert timeline.sim_time_of(1) == timeline.sim_time_of(CLOCK_HISTORY)  # older: forgotten
