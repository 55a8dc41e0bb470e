"""The Jazzy-correct ``main()`` of every rig executable: start, spin, shut down cleanly.

- SIGINT (Ctrl-C) and SIGTERM end the run normally: nodes are closed (``close()`` when they
  have one, e.g. the recorder finalising its MCAP file), destroyed, and the process exits 0
  without a traceback. rclpy's own handlers are off (``SignalHandlerOptions.NO``): they
  raise ``KeyboardInterrupt`` inside whatever callback runs, which the EventsExecutor reports
  as a FATAL log with a stack. Ours (:mod:`clot_ros.ros.stop_signals`, installed by the entry
  points before the imports) stop a start-up where it is, then only set a flag that the spin
  loop checks; a second signal while finalising is ignored.
- A bad start-up parameter (:class:`~clot_ros.ros.parameters.ParameterError`, or one of
  rclpy's parameter exceptions) or a bad configuration prints one line and exits 2.
- Executor: ``rclpy.experimental.EventsExecutor`` (5x cheaper per message than the
  SingleThreadedExecutor here, and it handles simulated-time timers). Its ``spin()`` does not
  return when a signal shuts the context down, so we spin in a loop that checks the context,
  which reacts to both signals within ``SPIN_PERIOD_S``.
- Every executable, replay included, runs through :func:`run_nodes`: same signals, exit codes
  (0 done or stopped, 1 a run that failed on its way, 2 bad start-up input), one-line errors.
"""

from collections.abc import Callable, Sequence
import sys
import time

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.context import Context
from rclpy.exceptions import ParameterException
from rclpy.executors import Executor, ExternalShutdownException
from rclpy.experimental import EventsExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future

from clot_ros.ros import rclpy_internals, stop_signals
from clot_ros.ros.parameters import ParameterError
from clot_ros.ros.stop_signals import StopRequested
from clot_ros.schema import ConfigError

SPIN_PERIOD_S = 0.1
DRAIN_IDLE_S = 0.02
DRAIN_LIMIT_S = 3.0
# ... and at most this for the messages a run knows it published last (``delivered``): on a
# busy machine DDS takes longer than one idle period to hand them over
DELIVERY_LIMIT_S = 30.0


class StartupError(Exception):
    """The node cannot start (bad configuration); the message is one line for the user."""


def make_executor(context: Context | None = None) -> Executor:
    """Return the executor the rig runs on: rclpy's EventsExecutor."""
    # rclpy types its EventsExecutor (a factory function) as returning an Executor.
    return EventsExecutor(context=context)


def install_signal_handlers() -> None:
    """Route SIGINT and SIGTERM to a flag that :func:`spin_until` checks.

    A signal recorded since the entry point caught them (during the imports) is kept.
    """
    if not stop_signals.caught():
        stop_signals.received.clear()
        stop_signals.catch()


def stop_requested() -> bool:
    return stop_signals.requested()


def spin_until(executor: Executor, context: Context, done: Future | None = None) -> None:
    """Spin ``executor`` until ``done`` completes, a stop signal, or ``context`` shutdown.

    ``spin_until_future_complete`` keeps the loop in the executor (C++ for the
    EventsExecutor; a third cheaper per message than ``spin_once`` from Python). Its timeout
    does not bring it back while callbacks keep coming (a rig at real_time_factor 0 never
    idles), so a steady-clock timer of the first node looks at the stop flag every
    ``SPIN_PERIOD_S`` and completes the future the executor waits on.
    """
    waiter = Future()

    def wake(_future: Future | None = None) -> None:
        if not waiter.done():
            waiter.set_result(None)

    if done is not None:
        done.add_done_callback(wake)
    nodes = executor.get_nodes()
    watch = nodes[0].create_timer(
        SPIN_PERIOD_S, lambda: wake() if stop_requested() else None,
        clock=Clock(clock_type=ClockType.STEADY_TIME)) if nodes else None
    try:
        while context.ok() and not (done is not None and done.done()):
            if stop_requested():
                raise StopRequested()
            executor.spin_until_future_complete(waiter, timeout_sec=SPIN_PERIOD_S)
    finally:
        if watch is not None:
            nodes[0].destroy_timer(watch)
    if not context.ok():
        raise ExternalShutdownException()


def drain(executor: Executor, context: Context, limit_s: float = DRAIN_LIMIT_S,
          delivered: Callable[[], bool] | None = None) -> None:
    """Spin until no callback is pending (one idle ``DRAIN_IDLE_S``) or ``limit_s`` passed.

    After the run's end, so that the last messages reach their subscribers (the recorder)
    before the nodes are closed. Nodes with work in progress publish it first (their
    ``flush()``: the camera's frame in its worker process). ``delivered()`` says whether the
    messages the run must not lose have arrived (a protocol's last step record): until it
    does, an idle period does not end the drain (at most DELIVERY_LIMIT_S).
    """
    for node in executor.get_nodes():
        flush = getattr(node, 'flush', None)
        if callable(flush):
            flush()
    if delivered is not None:
        end = time.monotonic() + DELIVERY_LIMIT_S
        while context.ok() and time.monotonic() < end and not delivered():
            executor.spin_once(timeout_sec=DRAIN_IDLE_S)
    end = time.monotonic() + limit_s
    while context.ok() and time.monotonic() < end:
        start = time.monotonic()
        executor.spin_once(timeout_sec=DRAIN_IDLE_S)
        if time.monotonic() - start >= 0.9 * DRAIN_IDLE_S:
            return


def wait_until_ready(nodes: Sequence[Node]) -> None:
    """Let nodes with start-up work in the background finish it (``wait_until_ready()``).

    The camera's worker process imports and loads its kernels meanwhile (~2 s); waiting
    before the clock starts keeps that out of the first frames.
    """
    for node in nodes:
        wait = getattr(node, 'wait_until_ready', None)
        if callable(wait):
            wait()


def run_nodes(program: str, build: Callable[[Context], Sequence[Node]],
              args: Sequence[str] | None = None,
              done: Callable[[Sequence[Node]], Future] | None = None,
              finish: Callable[[Sequence[Node], bool], None] | None = None,
              exit_code: Callable[[Sequence[Node]], int] | None = None,
              delivered: Callable[[Sequence[Node]], bool] | None = None) -> int:
    """Init rclpy, build the nodes, spin them on one executor, shut down; return the exit code.

    The run ends normally when the future ``done(nodes)`` completes (``duration_s``);
    ``finish(nodes, completed)`` runs after the nodes are closed and before they are destroyed
    (the summary line); ``completed`` is False after Ctrl-C / SIGTERM. ``exit_code(nodes)``
    gives the status of a run that ended normally (default 0; ``finish`` runs either way).
    ``delivered(nodes)``: whether the messages the run must not lose reached their
    subscribers (:func:`drain` waits for it after the end).
    """
    context = Context()
    try:
        rclpy.init(args=list(args) if args is not None else None, context=context,
                   signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # noqa: BLE001 - only rclpy's argument errors are one line
        line = rclpy_internals.init_error(exc)
        if line is None:
            raise
        print(f'{program}: error: {line}', file=sys.stderr)
        return 2
    install_signal_handlers()
    nodes: list[Node] = []
    code = 0
    completed = False
    try:
        # A Ctrl-C while the nodes are built stops the start-up where it is (seconds: robot_sim
        # loads its kernels, the camera starts its worker).
        with stop_signals.interrupting():
            nodes = list(build(context))
            wait_until_ready(nodes)
        executor = make_executor(context)
        for node in nodes:
            executor.add_node(node)
        spin_until(executor, context, done(nodes) if done else None)
        drain(executor, context, delivered=(lambda: delivered(nodes)) if delivered else None)
        completed = True
        if exit_code is not None:
            code = exit_code(nodes)
    except (KeyboardInterrupt, ExternalShutdownException, StopRequested):
        pass
    except (ParameterError, StartupError, ConfigError) as exc:
        print(f'{program}: error: {exc}', file=sys.stderr)
        code = 2
    except ParameterException as exc:
        print(f'{program}: error: invalid parameter: {exc}', file=sys.stderr)
        code = 2
    except (OSError, ValueError) as exc:
        if nodes:
            raise  # not a start-up problem: a bug, keep its traceback
        print(f'{program}: error: {exc}', file=sys.stderr)
        code = 2
    finally:
        try:
            for node in reversed(nodes):
                close = getattr(node, 'close', None)
                if callable(close):
                    try:
                        close()
                    except Exception as exc:  # report it, go on with the others
                        print(f'{node.get_name()}: error while closing: {exc}',
                              file=sys.stderr)
            if finish is not None and nodes and (code == 0 or completed):
                finish(nodes, completed)
        except KeyboardInterrupt:
            pass  # a second Ctrl-C while finalising: still exit cleanly
        finally:
            for node in reversed(nodes):
                node.destroy_node()
            rclpy.try_shutdown(context=context)
    return code


def run_single(program: str, node_class: Callable[..., Node],
               args: Sequence[str] | None = None,
               exit_code: Callable[[Sequence[Node]], int] | None = None) -> int:
    """Run the one-node executable ``program`` (its ``main()``); return the exit code."""
    return run_nodes(program, lambda context: [node_class(context=context)], args,
                     exit_code=exit_code)
