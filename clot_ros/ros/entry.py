"""The console entry points of the rig executables: Ctrl-C handled from their first line.

A rig executable imports rclpy, numpy, scipy and numba before its ``main()`` runs (seconds on
a busy machine, longer than ``ros2 launch`` waits). Python's default SIGINT handler would
raise ``KeyboardInterrupt`` inside whichever import is running: a traceback, and the process
dies of the signal (launch: ``process has died [exit code -2]``). A terminal's Ctrl-C reaches
the whole process group and ``ros2 launch`` sends its own SIGINT after it, so every node sees
two. Here SIGINT and SIGTERM are caught before anything heavy is imported
(:func:`clot_ros.ros.stop_signals.catch`); the runner honours a signal that came during the
imports (the node exits 0 without starting) and ignores any later one while it shuts down.

``<executable> = clot_ros.ros.entry:<module>`` (setup.py) runs ``clot_ros.nodes.<module>``'s
``main()``: the attribute is looked up on demand (PEP 562).
"""

from collections.abc import Callable
import importlib
import sys

from clot_ros.ros import stop_signals

NODES_PACKAGE = 'clot_ros.nodes'


def run(module: str) -> None:
    """Catch the stop signals, then import ``module`` and exit with its ``main()``'s status."""
    stop_signals.catch()
    main: Callable[[], int | None] = importlib.import_module(module).main
    sys.exit(main())


def __getattr__(name: str) -> Callable[[], None]:
    if name.startswith('_'):
        raise AttributeError(name)
    return lambda: run(f'{NODES_PACKAGE}.{name}')
