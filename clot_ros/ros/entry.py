"""The console entry points of the rig executables: Ctrl-C handled from their first line.

A rig executable imports rclpy, numpy, scipy and numba before its ``main()`` runs (seconds on
a busy machine, longer than ``ros2 launch`` waits). Python's default SIGINT handler would
raise ``KeyboardInterrupt`` inside whichever import is running: a traceback, and the process
dies of the signal (launch: ``process has died [exit code -2]``). A terminal's Ctrl-C reaches
the whole process group and ``ros2 launch`` sends its own SIGINT after it, so every node sees
two. Here SIGINT and SIGTERM are caught before anything heavy is imported
(:func:`clot_ros.ros.stop_signals.catch`): one during the imports or the start-up ends the
process at once with status 0; the runner ignores any later one while the nodes shut down.
Once ``main()`` has returned, both signals are ignored
(:func:`~clot_ros.ros.stop_signals.ignore`): Python's finalisation puts back the default
handlers of the signals it handled, so a second SIGINT during the interpreter's last moments
(joining threads, unloading modules) would still kill a process that had finished cleanly
(launch's SIGINT right after the terminal's). Then the process flushes its output and exits at
once (``os._exit``): the nodes are closed and destroyed by then (the recorder's log finalised),
and the interpreter's own teardown of numba, LLVM and the DDS participant took 1-2 s more
(measured: magnet_driver, SIGINT to ``main()`` returning 0.13 s, to the exit 1.8 s), which on
a busy machine pushed a node past ``ros2 launch``'s 5-s SIGTERM escalation.

``<executable> = clot_ros.ros.entry:<module>`` (setup.py) runs ``clot_ros.nodes.<module>``'s
``main()``: the attribute is looked up on demand (PEP 562).
"""

from collections.abc import Callable
import importlib
import logging
import os
import sys

from clot_ros.ros import stop_signals

NODES_PACKAGE = 'clot_ros.nodes'


def run(module: str) -> None:
    """Catch the stop signals, then import ``module`` and exit with its ``main()``'s status."""
    stop_signals.catch()
    code: int | None = 0
    try:
        try:
            with stop_signals.interrupting():
                main: Callable[[], int | None] = importlib.import_module(module).main
        except stop_signals.StopRequested:
            code = 0  # Ctrl-C while importing: nothing had started
        else:
            code = main()
    finally:
        stop_signals.ignore()  # what is left is the interpreter's own shutdown
    exit_now(0 if code is None else code)


def exit_now(code: int) -> None:
    """Flush the output and end the process with ``code``, skipping Python's teardown."""
    logging.shutdown()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass  # a closed or broken pipe: nothing more to say
    os._exit(code)


def __getattr__(name: str) -> Callable[[], None]:
    if name.startswith('_'):
        raise AttributeError(name)
    return lambda: run(f'{NODES_PACKAGE}.{name}')
