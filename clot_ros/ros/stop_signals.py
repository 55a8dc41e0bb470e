"""SIGINT and SIGTERM: the rig executables' own handlers (no rclpy imported here).

:func:`catch` routes both signals to :data:`received`. While a node is still starting (the
imports, ``rclpy.init``, building the nodes: inside :func:`interrupting`) the first signal
raises :class:`StopRequested` where the program is, so it stops at once instead of finishing
seconds of start-up first (``ros2 launch`` escalates to SIGTERM after 5 s). Once it spins,
:func:`clot_ros.ros.runner.spin_until` checks the flag and ends the run normally; any later
signal, while the nodes shut down, is only recorded (the process still exits 0). Installed
first thing by the entry points (:mod:`clot_ros.ros.entry`).
"""

from collections.abc import Iterator
from contextlib import contextmanager
import signal
from types import FrameType

# SIGHUP: a closed terminal or ssh session ends a run like Ctrl-C (its default action killed the
# process: rc 129, no summary, a truncated log).
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
received: list[int] = []
_interrupt = [False]


class StopRequested(BaseException):  # noqa: N818 - like KeyboardInterrupt
    """SIGINT or SIGTERM arrived: end the run normally.

    A ``BaseException``, as ``KeyboardInterrupt`` is: start-up code that catches ``Exception``
    (a node's import fallback, a config reader) does not swallow it.
    """


def _on_signal(signum: int, frame: FrameType | None) -> None:
    first = not received
    received.append(signum)
    if first and _interrupt[0]:
        _interrupt[0] = False
        raise StopRequested()


def caught() -> bool:
    """Whether our handler is the one installed for the stop signals."""
    return all(signal.getsignal(s) is _on_signal for s in STOP_SIGNALS)


def catch() -> None:
    """Route SIGINT and SIGTERM to :data:`received`, keeping any signal already recorded."""
    for signum in STOP_SIGNALS:
        signal.signal(signum, _on_signal)


def ignore() -> None:
    """Ignore both signals from now on: the process is exiting.

    Python's finalisation resets a signal with a Python handler to its default action (a
    SIGINT then kills the process: exit status -2), but leaves an ignored one ignored.
    """
    for signum in STOP_SIGNALS:
        signal.signal(signum, signal.SIG_IGN)


def requested() -> bool:
    """Whether a stop signal arrived."""
    return bool(received)


@contextmanager
def interrupting() -> Iterator[None]:
    """Within: a first stop signal raises :class:`StopRequested` (at once, if one came)."""
    if received:
        raise StopRequested()
    _interrupt[0] = True
    try:
        yield
    finally:
        _interrupt[0] = False
