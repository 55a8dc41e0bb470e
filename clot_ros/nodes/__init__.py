"""The rig's nodes, one module each (their executables: setup.py NODE_EXECUTABLES).

Imported first by every node executable, before the heavy imports of its module (rclpy, numpy,
numba: a second or two): a SIGTERM or SIGHUP that arrives then is kept, not fatal, and the run
ends as after one that arrives later (:func:`clot_ros.ros.runner.install_signal_handlers`
takes them over). Only in an installed executable (``.../lib/clot_ros/NAME``): a process that
imports the nodes (a test, a launch file) keeps its own handlers.
"""

from pathlib import Path
import signal
import sys
from types import FrameType

# Signals that arrived before the runner installed its handlers.
EARLY_SIGNALS: list[int] = []
EARLY_SIGNAL_NUMBERS = (signal.SIGTERM, signal.SIGHUP)


def _keep(signum: int, frame: FrameType | None) -> None:
    EARLY_SIGNALS.append(signum)


def _is_node_executable(argv0: str) -> bool:
    path = Path(argv0)
    return path.parent.name == 'clot_ros' and path.parent.parent.name == 'lib'


if sys.argv and _is_node_executable(sys.argv[0]):
    for _number in EARLY_SIGNAL_NUMBERS:
        signal.signal(_number, _keep)
