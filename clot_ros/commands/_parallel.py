"""Independent trials of the offline commands, in process or on a Dask cluster.

``sweep``, ``calibrate``, ``validate`` and ``study`` hand their trials (each a pure function
of its arguments: trial k is seeded by its own clot seed) to :class:`TrialPool`:

- ``--workers 1``: in this process, one after another (dask is not even imported);
- ``--workers N`` (default: the machine's cores): an embedded ``distributed.LocalCluster`` of
  N single-threaded worker processes (the numba kernels hold the GIL);
- ``--scheduler tcp://HOST:PORT``, or ``DASK_SCHEDULER_ADDRESS`` when neither option is
  given: an existing cluster (``dask scheduler`` / ``dask worker``, dask-jobqueue,
  dask-kubernetes; docs/offline.md).

Results are handed back with their index, so a command's output does not depend on the order
in which workers finish: it is bit for bit the same for any number of workers. Progress over
completed trials goes to stderr. A lost cluster (scheduler gone, a worker killed
repeatedly) becomes :class:`ClusterLost`: one line, after the results that did arrive were
handed back (the commands keep them).

Every wait on a cluster is bounded: reaching the scheduler and its handshake
(:data:`CONNECT_TIMEOUT_S`; a port that is not a Dask scheduler is one line too), a cluster with
no worker, at the start or while trials run (:data:`NO_WORKERS_TIMEOUT_S`), a scheduler that
stops answering (the same bound). A scheduler that cannot import clot_ros (the trials' function
is unpickled there too) is one line naming what to install where.
"""

import argparse
from collections.abc import Callable, Iterator, Sequence
import logging
import os
import threading
import time
from types import TracebackType
from typing import TYPE_CHECKING, Any

from clot_ros.cli import UserError
from clot_ros.commands._progress import ProgressBar

if TYPE_CHECKING:
    from clot_ros.physics.config import RigConfig
    from clot_ros.physics.experiments import Trial, TrialResult, TrialRunner

SCHEDULER_VARIABLE = 'DASK_SCHEDULER_ADDRESS'
# Seconds to reach an existing scheduler before giving up with one line.
CONNECT_TIMEOUT_S = 20.0
# Seconds a cluster may have no worker (or its scheduler not answer) before the command gives
# up with one line, keeping the finished trials: at the start (workers still connecting) and
# while trials run (every worker lost).
NO_WORKERS_TIMEOUT_S = 60.0
# Seconds between two looks at the cluster's workers while trials run.
CHECK_INTERVAL_S = 2.0
# Most workers of an embedded cluster (each is a process of ~150 MB).
MAX_WORKERS = 256
# Seconds a client or the embedded cluster gets to close when the work is done.
CLOSE_TIMEOUT_S = 10.0


class ClusterLost(UserError):
    """The Dask cluster went away while trials were running."""


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument('--workers', type=int, default=None, metavar='N',
                        help='worker processes of the embedded Dask cluster (default: the '
                             "machine's cores; 1 = in this process, no cluster)")
    parser.add_argument('--scheduler', default=None, metavar='tcp://HOST:PORT',
                        help='use this running Dask scheduler instead (default: '
                             f'${SCHEDULER_VARIABLE} if set)')


def default_workers() -> int:
    return max(1, len(os.sched_getaffinity(0)) if hasattr(os, 'sched_getaffinity')
               else os.cpu_count() or 1)


class TrialPool:
    """Runs ``fn(*call)`` for each call; see the module docstring. Use as a context manager."""

    def __init__(self, workers: int | None, scheduler: str | None, label: str,
                 quiet: bool = False) -> None:
        if scheduler is None and workers is None:
            scheduler = os.environ.get(SCHEDULER_VARIABLE) or None
        if workers is not None and not 1 <= workers <= MAX_WORKERS:
            raise UserError(f'--workers {workers}: must be between 1 and {MAX_WORKERS}')
        if scheduler is not None and workers is not None:
            raise UserError(f'--workers {workers} and a scheduler ({scheduler}) exclude each '
                            'other: the cluster has its own workers')
        self._scheduler = scheduler
        self._workers = default_workers() if workers is None else workers
        self._label = label
        self._quiet = quiet
        self._client: Any = None
        self._cluster: Any = None

    @property
    def description(self) -> str:
        if self._scheduler is not None:
            return f'Dask scheduler {self._scheduler}'
        if self._workers == 1:
            return 'in process'
        return f'embedded Dask cluster of {self._workers} workers'

    def __enter__(self) -> 'TrialPool':
        return self

    def _connect(self, calls: int) -> None:
        """Reach the cluster, or start the embedded one (at most one worker per trial)."""
        workers = min(self._workers, calls)
        if self._client is not None or (self._scheduler is None and workers <= 1):
            return
        from distributed import Client, LocalCluster

        _quiet_logs()
        if self._scheduler is not None:
            self._client = _connect_to(self._scheduler)
            self._wait_for_a_worker(done=0, total=calls)
        else:
            # No dashboard; the scheduler's HTTP routes (it always serves some) on a free
            # loopback port, not the default 8787: two commands (or test runs) at once on one
            # machine would otherwise collide and print a port warning. The worker processes
            # log at CRITICAL only, as this process does (_quiet_logs): a worker still running
            # when the command stops (a failure, Ctrl-C) printed its closed connection's
            # traceback; a trial's own error comes back through its future.
            try:
                self._cluster = LocalCluster(
                    n_workers=workers, threads_per_worker=1, processes=True,
                    dashboard_address=None,
                    scheduler_kwargs={'dashboard_address': '127.0.0.1:0'},
                    silence_logs=logging.CRITICAL)
                self._client = Client(self._cluster)
            except BaseException:  # a Ctrl-C while it starts: nothing of it is left behind
                from distributed.deploy.spec import SpecCluster
                for cluster in list(SpecCluster._instances):
                    _abandon(cluster)
                raise
            # The embedded scheduler runs in this process and hooks distributed's GC diagnosis
            # into gc.callbacks: a Ctrl-C that lands during a collection is raised inside that
            # callback, where Python prints "Exception ignored" and drops it, so the command
            # would run on. Unhook it (a diagnosis of this process's pauses, nothing else).
            from distributed.gc import disable_gc_diagnosis
            disable_gc_diagnosis(force=True)

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 traceback: TracebackType | None) -> None:
        client, cluster = self._client, self._cluster
        self._client = self._cluster = None
        # After a Ctrl-C or a failure the command exits next: the embedded cluster's workers
        # are killed (0.2 s) rather than closed (a LocalCluster waits seconds for running
        # tasks); whatever finished was handed back already.
        stopping = kind is not None
        if cluster is not None and stopping:
            _abandon(cluster)
        for closable in (client, None if stopping else cluster):
            if closable is not None:
                try:
                    closable.close(timeout=CLOSE_TIMEOUT_S)
                except Exception:  # noqa: BLE001 - a lost cluster may fail to close; nothing to keep
                    pass

    @property
    def client(self) -> Any:
        """The dask.distributed Client (None when running in process)."""
        return self._client

    def trial_runner(self, progress: bool = True) -> 'TrialRunner':
        """Return an ``experiments.TrialRunner`` on this pool (results in the trials' order)."""
        from clot_ros.physics.experiments import run_trial_of

        def run(config: 'RigConfig', trials: Sequence['Trial']) -> list['TrialResult']:
            results: list[Any] = [None] * len(trials)
            quiet, self._quiet = self._quiet, self._quiet or not progress
            try:
                for index, result in self.run(run_trial_of, [(config, t) for t in trials]):
                    results[index] = result
            finally:
                self._quiet = quiet
            return results
        return run

    def run(self, fn: Callable[..., Any], calls: Sequence[tuple[Any, ...]]) -> Iterator[
            tuple[int, Any]]:
        """Yield ``(index, fn(*calls[index]))`` as each finishes, drawing the progress bar."""
        self._connect(len(calls))
        bar = ProgressBar(self._label, enabled=not self._quiet)
        total = len(calls)
        try:
            if self._client is None:
                for index, call in enumerate(calls):
                    result = fn(*call)
                    bar(index + 1, total)
                    yield index, result
                return
            yield from self._run_on_cluster(fn, calls, bar)
        finally:
            bar.close()

    def _run_on_cluster(self, fn: Callable[..., Any], calls: Sequence[tuple[Any, ...]],
                        bar: ProgressBar) -> Iterator[tuple[int, Any]]:
        from distributed import as_completed

        futures = [self._client.submit(fn, *call, pure=False) for call in calls]
        index_of = {future.key: index for index, future in enumerate(futures)}
        done = 0
        watch = _WorkerWatch(self, len(calls))
        try:
            finished = as_completed(futures)
            while not finished.is_empty():
                if not finished.has_ready():
                    time.sleep(0.05)  # as as_completed's own wait: it polls every 0.1 s
                    watch.check(done)
                    continue
                future = next(finished)
                try:
                    result = _result_of(future, watch, done)
                except ClusterLost:
                    raise
                except BaseException as exc:  # asyncio's CancelledError is a BaseException
                    _raise_if_scheduler_cannot_import(exc, self._scheduler)
                    if _is_cluster_failure(exc):
                        raise ClusterLost(
                            f'lost the Dask cluster ({self.description}): '
                            f'{_one_line(exc)}; {done} of {len(calls)} trials finished and '
                            'kept') from None
                    raise
                done += 1
                bar(done, len(calls))
                yield index_of[future.key], result
        finally:
            # one message for all (a cancel per future is a round trip each: seconds for the
            # hundreds of trials of validate after a Ctrl-C)
            pending = [future for future in futures if not future.done()]
            if pending:
                self._client.cancel(pending)


    def _count_workers(self) -> int | None:
        """Return the cluster's workers now (None: the scheduler did not answer in time)."""
        try:
            return len(self._client.sync(self._client.scheduler.ncores,
                                         callback_timeout=CHECK_INTERVAL_S + 5.0))
        except Exception:  # noqa: BLE001 - no answer, whatever the reason
            return None

    def _wait_for_a_worker(self, done: int, total: int) -> None:
        """Return once the cluster has a worker; ClusterLost after NO_WORKERS_TIMEOUT_S."""
        deadline = time.monotonic() + NO_WORKERS_TIMEOUT_S
        count = self._count_workers()
        while not count:
            if time.monotonic() >= deadline:
                raise self._no_workers(count, done, total)
            time.sleep(0.5)
            count = self._count_workers()

    def _no_workers(self, count: int | None, done: int, total: int) -> ClusterLost:
        what = 'has no workers' if count == 0 else 'does not answer'
        return ClusterLost(
            f'the Dask cluster ({self.description}) {what} (waited '
            f'{NO_WORKERS_TIMEOUT_S:g} s); {done} of {total} trials finished and kept'
            + ('; start workers with: dask worker ' + self._scheduler
               if count == 0 and self._scheduler else ''))


class _WorkerWatch:
    """ClusterLost once the cluster has shown no worker for NO_WORKERS_TIMEOUT_S."""

    def __init__(self, pool: TrialPool, total: int) -> None:
        self._pool, self._total = pool, total
        self._checked = time.monotonic()
        self._unseen_since: float | None = None  # since when the cluster shows no worker

    def check(self, done: int) -> None:
        """Ask the scheduler (at most every CHECK_INTERVAL_S); raise when it stays empty."""
        if time.monotonic() - self._checked < CHECK_INTERVAL_S:
            return
        count = self._pool._count_workers()
        self._checked = time.monotonic()
        if count:
            self._unseen_since = None
        elif self._unseen_since is None:
            self._unseen_since = self._checked
        elif self._checked - self._unseen_since >= NO_WORKERS_TIMEOUT_S:
            raise self._pool._no_workers(count, done, self._total)


def _result_of(future: Any, watch: _WorkerWatch, done: int) -> Any:
    """Return ``future.result()``, watching the workers while it waits.

    A finished trial's result lives on the worker that computed it: if that worker dies
    before the result is fetched, the scheduler computes it again, which waits for a worker
    (for ever, where none is left: a study whose workers were all killed hung there).
    """
    while True:
        try:
            return future.result(timeout=CHECK_INTERVAL_S)
        except TimeoutError:
            if future.status == 'error':  # the trial itself raised TimeoutError
                raise
            watch.check(done)


def _connect_to(address: str) -> Any:
    """Return a Client of the scheduler at ``address`` within CONNECT_TIMEOUT_S, else one line.

    The client is made in a thread of its own: distributed's own timeout does not cover a
    server that accepts the connection and never answers the handshake.
    """
    from distributed import Client

    box: dict[str, Any] = {}

    def connect() -> None:
        try:
            box['client'] = Client(address, timeout=CONNECT_TIMEOUT_S)
        except BaseException as exc:  # noqa: BLE001 - reported by the caller, in one line
            box['error'] = exc

    thread = threading.Thread(target=connect, name='clot-ros dask connect', daemon=True)
    thread.start()
    thread.join(CONNECT_TIMEOUT_S + 5.0)
    if thread.is_alive():
        raise UserError(f'the Dask scheduler at {address} did not answer in '
                        f'{CONNECT_TIMEOUT_S:g} s (is a Dask scheduler listening there?)')
    error = box.get('error')
    if isinstance(error, (OSError, TimeoutError)):
        raise UserError(f'cannot reach the Dask scheduler at {address}: '
                        f'{_one_line(error)}') from None
    if error is not None:  # e.g. an HTTP server's reply read as Dask frames: MemoryError
        raise UserError(f'{address} does not answer as a Dask scheduler (its reply is not '
                        f"Dask's protocol: {type(error).__name__})") from None
    return box['client']


def _raise_if_scheduler_cannot_import(exc: BaseException, scheduler: str | None) -> None:
    """One line for a scheduler (or worker) that cannot import what a trial needs."""
    missing = exc if isinstance(exc, ImportError) else exc.__cause__
    if not isinstance(missing, ImportError) and 'deserialization of the task graph' not in \
            str(exc):
        return
    name = getattr(missing, 'name', None) or 'clot_ros'
    where = f'the Dask scheduler at {scheduler}' if scheduler else 'the Dask cluster'
    raise UserError(f'{where} cannot import {name}: install clot_ros (and its dependencies) '
                    'where the scheduler runs, as well as on every worker') from None


def _abandon(cluster: Any) -> None:
    """Kill an embedded cluster's workers and leave it to the process's exit.

    distributed's atexit hook would close it again and, for a worker that was still starting
    when it was killed, print ``AssertionError: Status.init`` (its scheduler lives in this
    process and ends with it).
    """
    _kill_workers(cluster)
    cluster.shutdown_on_close = False


def _kill_workers(cluster: Any) -> None:
    """Kill the worker processes of a LocalCluster (its nannies' processes).

    ``Nanny.process.process`` (distributed 2026.8, pinned) is the worker's AsyncProcess. Each
    nanny is first told not to restart its worker (``close_gracefully``): otherwise it starts a
    new worker process, which the cluster's close at exit then waits for (seconds).
    """
    for nanny in list(getattr(cluster, 'workers', {}).values()):
        try:
            nanny.close_gracefully(reason='clot-ros interrupted')
        except Exception:  # noqa: BLE001 - already closing
            pass
        process = getattr(getattr(nanny, 'process', None), 'process', None)
        if process is not None:
            try:
                process.kill()
            except Exception:  # noqa: BLE001 - already gone
                pass


def _quiet_logs() -> None:
    """Silence distributed's loggers (each has its own level, set when it is imported).

    It logs a lost connection with tracebacks; :class:`ClusterLost` says it in one line. So is
    asyncio's, which distributed's event loop runs on: a task that failed and was never awaited
    is reported with its traceback when it is collected, at the command's exit: a client task
    that ended with the lost cluster's error (``AllExit``; 2 of 4 runs of a test beside others:
    all workers of a ``--scheduler`` cluster killed), a nanny's start-up of a worker that
    :func:`_abandon` killed.
    """
    for name in list(logging.root.manager.loggerDict):
        if name == 'distributed' or name.startswith('distributed.'):
            logging.getLogger(name).setLevel(logging.CRITICAL)
    logging.getLogger('asyncio').setLevel(logging.CRITICAL)


def _is_cluster_failure(exc: BaseException) -> bool:
    from asyncio import CancelledError as AsyncioCancelledError
    from concurrent.futures import CancelledError

    from distributed.comm.core import CommClosedError
    from distributed.scheduler import KilledWorker

    return isinstance(exc, (KilledWorker, CommClosedError, CancelledError,
                            AsyncioCancelledError, OSError, TimeoutError))


def _one_line(exc: BaseException) -> str:
    text = ' '.join(str(exc).split()) or type(exc).__name__
    return text if len(text) <= 200 else text[:197] + '...'


def pool_from_args(args: argparse.Namespace, label: str) -> TrialPool:
    return TrialPool(args.workers, args.scheduler, label, quiet=getattr(args, 'quiet', False))
