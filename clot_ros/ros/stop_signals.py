"""SIGINT and SIGTERM as a flag: the rig executables' own handlers (no rclpy imported here).

:func:`catch` routes both signals to :data:`received`; :func:`clot_ros.ros.runner.spin_until`
checks it and ends the run normally. A signal that arrives while a node shuts down is only
recorded (the process still exits 0). Installed first thing by the entry points
(:mod:`clot_ros.ros.entry`), so a Ctrl-C during the imports is one too.
"""

import signal
from types import FrameType

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)
received: list[int] = []


def _on_signal(signum: int, frame: FrameType | None) -> None:
    received.append(signum)


def caught() -> bool:
    """Whether our handler is the one installed for the stop signals."""
    return all(signal.getsignal(s) is _on_signal for s in STOP_SIGNALS)


def catch() -> None:
    """Route SIGINT and SIGTERM to :data:`received`, keeping any signal already recorded."""
    for signum in STOP_SIGNALS:
        signal.signal(signum, _on_signal)


def requested() -> bool:
    """Whether a stop signal arrived."""
    return bool(received)
