"""The recorder's clock: the simulated time at which a message was published.

A message whose first field is a Header or a Time carries its own stamp. One without (a
std_msgs/Float64) is placed at the latest ``/clock`` handled before it: exact when messages
are handled in publication order (rclpy's EventsExecutor) and the rig publishes ``/clock``
first in each step. Messages taken out of order (a wait-set executor draining a queue) carry
their DDS source timestamp (ns, the host clock), which :meth:`SimTimeline.sim_time_of` maps to
the ``/clock`` published last before it. Plain Python, no rclpy.
"""

import bisect

CLOCK_HISTORY = 10000  # /clock samples kept for the mapping (the newest, 2x this at most)
UNSTAMPED_AFTER_NS = 1_000_000_000  # a zero stamp later than this means "not stamped"


class SimTimeline:
    """Simulated time (ns) of the latest ``/clock``, and source timestamp -> simulated time."""

    def __init__(self) -> None:
        self.sim_ns = 0
        self._source_ns: list[int] = []
        self._sim_ns: list[int] = []

    def on_clock(self, sim_ns: int, source_ns: int = 0) -> None:
        """Take a ``/clock`` of ``sim_ns`` (``source_ns``: its source timestamp, 0 = unknown)."""
        if sim_ns > self.sim_ns:
            self.sim_ns = sim_ns
        if source_ns and (not self._source_ns or source_ns >= self._source_ns[-1]):
            self._source_ns.append(source_ns)
            self._sim_ns.append(sim_ns)
            if len(self._source_ns) > 2 * CLOCK_HISTORY:
                del self._source_ns[:CLOCK_HISTORY]
                del self._sim_ns[:CLOCK_HISTORY]

    def is_unstamped(self, stamp_ns: int) -> bool:
        """Tell whether a message's ``stamp_ns`` means no stamp (zero, well into a run)."""
        return stamp_ns == 0 and self.sim_ns > UNSTAMPED_AFTER_NS

    def newer_than_clock(self, source_ns: int) -> bool:
        """Tell whether ``source_ns`` is later than every ``/clock`` handled (one may wait)."""
        return bool(source_ns) and (not self._source_ns or source_ns > self._source_ns[-1])

    def sim_time_of(self, source_ns: int) -> int:
        """Return the simulated time of an unstamped message published at ``source_ns``.

        0 (unknown) gives the latest ``/clock``.
        """
        if not source_ns or not self._source_ns:
            return self.sim_ns
        i = bisect.bisect_right(self._source_ns, source_ns) - 1
        return self._sim_ns[i] if i >= 0 else self._sim_ns[0]
