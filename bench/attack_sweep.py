"""Attack sweep (issue 24, done-when): a broad fault/abuse attack, counted per category.

Re-runs the kinds of attack of issue 24's first paragraph against this checkout and prints, per
category, how many inputs were tried and how many ended clean, with a traceback, in a hang or
with data lost (``other``: a wrong exit status, more than one error line, or an invalid input
accepted):

1. damaged logs: three short logs recorded by a real ``sim_node`` (zstd, lz4, none), then
   truncated, bit-flipped, zeroed, cut with a power-loss tail (zeros), concatenated, their
   chunk opcodes and lengths damaged, bytes inserted and deleted. Each copy is read by
   ``clot-ros info --json``, ``clot-ros info`` and the tolerant reader (``LogReader``), each in
   a process of its own forked from this one (the CLI's ``main``, as ``clot-ros`` runs it), and
   by the ``mcap`` library without CRC checks (test/log/test_log_damage.py's ``mcap_reads``):
   data is lost when clot_ros reads fewer messages than the library or than the chunks whose
   bytes are still intact (the test's oracle). A sample also runs as real ``clot-ros info``
   and ``clot-ros report`` processes, and through ``ros2 run clot_ros replay``.
2. special files (/dev/zero, a FIFO with no writer, a directory, a 200 MB file, bad UTF-8, deep
   nesting, 5,000 digits, an alias bomb, ...: test/test_input_files.py's ``bad_files`` and
   more) as every file input: ``--config``, ``--camera-config``, ``--targets``, ``--vary``,
   the log of ``info``/``report``, ``rig_config`` and ``protocol`` of the nodes, replay's
   ``path``, a ``--params-file``, and the resume files of ``study``.
3. start-up parameters (out of range, NaN, wrong type, unknown) of sim_node and every
   standalone node, generated from docs/parameters.md.
4. rig configs (overlays with typos and bad values) and protocols with typos and bad values.
5. ``clot-ros`` command lines with bad arguments.

Expected of every attack: exit status 0 (a partial read) or one error line and exit status 2
(1 where README says so: replay of a log that fails while playing), no "Traceback", within
the timeout. A node that is still running with an invalid start-up value after
``--accept-s`` has accepted it (``other``).

    python bench/attack_sweep.py                  # everything (~40 min on the 2-core machine)
    python bench/attack_sweep.py --quick          # a subset of each category (2.4 min at load 5.5)
    python bench/attack_sweep.py --json           # one JSON object on stdout (table on stderr)
    python bench/attack_sweep.py --only logs,cli  # some categories (logs, files, params,
                                                  # configs, cli)
    python bench/attack_sweep.py --case 'zstd: truncated at' --keep /tmp/kept  # some cases;
                                                  # keep every non-clean input for its reproducer
    python bench/attack_sweep.py --pause-file FILE  # start no case while FILE says 'quiet'
                                                  # (timed runs on the same machine)

Needs the built package on AMENT_PREFIX_PATH (``source install/setup.bash``; make build).
Every process that uses DDS runs on a ROS domain of its own (``test/ros_domains.py``'s
``held_domain``), on loopback. Everything is written to a temporary directory, removed at
the end (unless ``--keep``).
"""

import argparse
from collections.abc import Callable, Iterator
import concurrent.futures
import contextlib
from dataclasses import dataclass, field
import io
import json
import os
from pathlib import Path
import random
import re
import resource
import shlex
import shutil
import signal
import struct
import subprocess
import sys
import tempfile
import threading
import time
import traceback
from typing import Any

os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')  # forked readers: no BLAS thread pools
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / 'test'), str(ROOT / 'test' / 'log'), str(ROOT / 'test' / 'nodes')]
import node_procs  # noqa: E402 (test helpers: test/nodes/node_procs.py)
from ros_domains import held_domain  # noqa: E402 (test/ros_domains.py)
from test_input_files import bad_files  # noqa: E402 (test/test_input_files.py)
from test_log_damage import (  # noqa: E402 (test/log/test_log_damage.py)
    mcap_reads,
    spec_chunks,
    write_log,
)

from clot_ros import cli  # noqa: E402
from clot_ros.log.reader import LogError, LogReader  # noqa: E402

MAGIC = b'\x89MCAP0\r\n'
LOG_TIMEOUT_S = 60.0  # one read of one damaged log (each tool)
COMMAND_TIMEOUT_S = 60.0  # one clot-ros command line
NODE_TIMEOUT_S = 120.0  # sim_node (its start-up takes 15-20 s at load 6 on 2 cores)
ACCEPT_S = 20.0  # a standalone node still running after this has accepted its input
CHILD_MEMORY_LIMIT_BYTES = 4 * 1024 ** 3  # address space of a forked reader
SOURCE_DURATION_S = 5.0  # simulated seconds of each recorded log
COMPRESSIONS = ('zstd', 'lz4', 'none')
CATEGORIES = {
    'logs': 'damaged logs',
    'files': 'special files',
    'params': 'start-up parameters',
    'configs': 'rig configs and protocols',
    'cli': 'CLI lines',
}
COVERED_BY_TESTS = {
    'runtime parameters (ros2 param set)': ['test/nodes/test_launch_and_params.py',
                                            'test/ros/test_node_parameters.py'],
    'Ctrl-C, SIGTERM, SIGHUP': ['test/nodes/test_ctrl_c.py', 'test/test_cli_outputs.py'],
    'SIGKILL, full disk, vanished output directory': [
        'test/log/test_log_crash.py', 'test/log/test_log_full_disk.py',
        'test/log/test_log_vanished_dir.py'],
    'Foxglove client abuse': ['test/nodes/test_foxglove_bridge_limits.py',
                              'test/nodes/test_foxglove_bridge_parameters.py',
                              'bench/bench_bridge_flood.py'],
    'Dask faults': ['test/study/test_dask_cluster.py'],
    'a dead camera worker': ['test/nodes/test_camera_worker_death.py'],
}
VERDICTS = ('clean', 'traceback', 'hang', 'data lost', 'other')
QUICK_CASES = {'logs': 40, 'files': 12, 'params': 8, 'configs': 6, 'cli': 10}  # --quick


# -- results ------------------------------------------------------------------------------------
@dataclass
class Outcome:
    """How one process ended."""

    rc: int | None  # None: killed at the timeout
    stdout: str
    stderr: str
    wall_s: float
    timed_out: bool = False
    still_running: bool = False  # killed after --accept-s, running normally


@dataclass
class Result:
    category: str
    case: str
    verdict: str
    detail: str = ''
    reproducer: str = ''
    extra: dict[str, Any] = field(default_factory=dict)


def error_lines(text: str) -> list[str]:
    """Return the lines of ``text`` that are not usage, ROS INFO logging or a progress bar."""
    lines, in_usage = [], False
    for line in text.splitlines():
        if line.startswith('usage:'):
            in_usage = True
            continue
        if in_usage and line.startswith(' '):
            continue
        in_usage = False
        if not line.strip() or line.startswith(('[INFO]', '[DEBUG]')) or '\r' in line \
                or re.search(r'\[[# .]+\] *\d+/\d+', line):
            continue
        lines.append(line)
    return lines


def classify(outcome: Outcome, expect_error: bool, ok_codes: tuple[int, ...] = (2,)) -> \
        tuple[str, str]:
    """(verdict, detail) of a process given an input that is invalid (or may be read in part)."""
    text = outcome.stdout + outcome.stderr
    if 'Traceback (most recent call last)' in text:
        last = [line for line in outcome.stderr.splitlines() if line.strip()]
        return 'traceback', (last[-1] if last else 'Traceback')[:300]
    if outcome.timed_out:
        return 'hang', f'no exit within {outcome.wall_s:.0f} s'
    errors = error_lines(outcome.stderr)
    if outcome.still_running:
        if not expect_error:
            return 'clean', f'running after {outcome.wall_s:.0f} s'
        return 'other', f'accepted: still running after {outcome.wall_s:.0f} s'
    if outcome.rc == 0:
        if expect_error:
            return 'other', 'accepted: exit status 0' + (f' ({errors[-1][:200]})'
                                                         if errors else '')
        return 'clean', 'exit 0'
    if outcome.rc in ok_codes:
        if len(errors) == 1:
            return 'clean', errors[0][:300]
        return 'other', f'exit {outcome.rc} with {len(errors)} error lines: ' + \
            ' | '.join(e[:120] for e in errors[:3])
    return 'other', f'exit status {outcome.rc}: ' + ' | '.join(e[:150] for e in errors[-2:])


# -- processes ----------------------------------------------------------------------------------
def base_env() -> dict[str, str]:
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join([str(ROOT)] + [
        p for p in env.get('PYTHONPATH', '').split(os.pathsep) if p and p != str(ROOT)])
    env['PYTHONUNBUFFERED'] = '1'
    return env


def run_process(argv: list[str], timeout_s: float, env: dict[str, str] | None = None,
                accept_s: float | None = None, cwd: Path | None = None) -> Outcome:
    """Run ``argv`` in a session of its own; kill the whole group at the timeout.

    With ``accept_s``, a process still running then is killed and reported as running (it
    accepted its input), not as a hang.
    """
    start = time.monotonic()
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        proc = subprocess.Popen(argv, stdin=subprocess.DEVNULL, stdout=out, stderr=err,
                                env=env or base_env(), cwd=cwd, start_new_session=True)
        limit = accept_s if accept_s is not None else timeout_s
        timed_out = False
        try:
            proc.wait(timeout=limit)
        except subprocess.TimeoutExpired:
            timed_out = True
            with contextlib.suppress(ProcessLookupError):
                os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
        out.seek(0)
        err.seek(0)
        stdout = out.read().decode(errors='replace')
        stderr = err.read().decode(errors='replace')
    wall_s = time.monotonic() - start
    if timed_out and accept_s is not None:
        return Outcome(None, stdout, stderr, wall_s, still_running=True)
    return Outcome(None if timed_out else proc.returncode, stdout, stderr, wall_s, timed_out)


def run_forked(func: Callable[[], int | None], timeout_s: float) -> Outcome:
    """Run ``func`` in a child forked from this process (its return value is the exit status).

    An exception that escapes is printed as Python prints it ("Traceback ..."), exit status 1,
    as in a ``clot-ros`` process; the child's address space is limited
    (CHILD_MEMORY_LIMIT_BYTES), so a runaway allocation is a MemoryError, not an OOM kill.
    """
    sys.stdout.flush()
    sys.stderr.flush()
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        start = time.monotonic()
        pid = os.fork()
        if pid == 0:  # the child: never returns
            code = 1
            try:
                os.dup2(out.fileno(), 1)
                os.dup2(err.fileno(), 2)
                resource.setrlimit(resource.RLIMIT_AS,
                                   (CHILD_MEMORY_LIMIT_BYTES, CHILD_MEMORY_LIMIT_BYTES))
                code = int(func() or 0)
            except SystemExit as exc:
                code = exc.code if isinstance(exc.code, int) else int(exc.code is not None)
            except BaseException:  # noqa: BLE001 - printed as an uncaught one would be
                traceback.print_exc()
                code = 1
            finally:
                with contextlib.suppress(BaseException):
                    sys.stdout.flush()
                    sys.stderr.flush()
                os._exit(code)
        timed_out, status = False, 0
        while True:
            done, status = os.waitpid(pid, os.WNOHANG)
            if done:
                break
            if time.monotonic() - start > timeout_s:
                timed_out = True
                os.kill(pid, signal.SIGKILL)
                _, status = os.waitpid(pid, 0)
                break
            time.sleep(0.002)
        wall_s = time.monotonic() - start
        out.seek(0)
        err.seek(0)
        return Outcome(None if timed_out else os.waitstatus_to_exitcode(status),
                       out.read().decode(errors='replace'), err.read().decode(errors='replace'),
                       wall_s, timed_out)


def clot_ros_argv(*args: str) -> list[str]:
    return [sys.executable, '-m', 'clot_ros', *args]


def ros2_run(executable: str, *ros_args: str) -> list[str]:
    return node_procs.ros2() + ['run', 'clot_ros', executable, '--ros-args', *ros_args]


def run_node(argv: list[str], timeout_s: float, accept_s: float | None = None) -> Outcome:
    """Run a DDS process on a ROS domain of its own (held while it runs)."""
    with held_domain() as domain:
        env = node_procs.env(domain)
        env['PYTHONPATH'] = base_env()['PYTHONPATH']
        return run_process(argv, timeout_s, env=env, accept_s=accept_s)


def quote(argv: list[str]) -> str:
    shown = list(argv)
    if shown[:3] == [sys.executable, '-m', 'clot_ros']:
        shown = ['clot-ros'] + shown[3:]
    elif shown and shown[0].endswith('/ros2'):
        shown[0] = 'ros2'
    return shlex.join(shown)


# -- a case runner shared by the process categories -----------------------------------------------
@dataclass
class ProcessCase:
    name: str
    argv: list[str]
    expect_error: bool = True
    node: bool = False  # uses DDS: a domain of its own
    accept_s: float | None = None  # a standalone node: running after this = accepted
    timeout_s: float = COMMAND_TIMEOUT_S
    ok_codes: tuple[int, ...] = (2,)
    setup: Callable[[], None] | None = None  # prepares its input files (study resume)


def run_case(category: str, case: ProcessCase) -> Result:
    wait_while_paused()
    if case.setup is not None:
        case.setup()
    if case.node:
        outcome = run_node(case.argv, case.timeout_s, case.accept_s)
    else:
        outcome = run_process(case.argv, case.timeout_s, accept_s=case.accept_s)
    verdict, detail = classify(outcome, case.expect_error, case.ok_codes)
    return Result(category, case.name, verdict, detail, quote(case.argv),
                  {'wall_s': round(outcome.wall_s, 2), 'rc': outcome.rc})


# -- 1. damaged logs ------------------------------------------------------------------------------
@dataclass
class Source:
    name: str  # its compression
    data: bytes
    chunks: list[tuple[int, int, int]]  # (start, end, messages), from the MCAP spec

    @property
    def total(self) -> int:
        return sum(c for _, _, c in self.chunks)


@dataclass
class LogCase:
    name: str
    data: bytes
    placements: list[tuple[Source, int]]  # sources whose chunks sit at these offsets


def record_sources(work: Path, compressions: tuple[str, ...]) -> list[Source]:
    """Record one short log per compression with a real sim_node."""
    sources = []
    for compression in compressions:
        out = work / f'source_{compression}'
        argv = ros2_run('sim_node', '-p', f'duration_s:={SOURCE_DURATION_S}',
                        '-p', 'real_time_factor:=0.0', '-p', f'output_dir:={out}',
                        '-p', f'compression:={compression}')
        outcome = run_node(argv, 600.0)
        logs = sorted(out.glob('*.mcap'))
        if outcome.rc != 0 or len(logs) != 1:
            raise SystemExit(f'attack_sweep: error: sim_node wrote no log ({quote(argv)}: exit '
                             f'{outcome.rc}): {outcome.stderr.strip()[-500:]}')
        data = logs[0].read_bytes()
        sources.append(Source(compression, data, spec_chunks(data)))
        progress(f'  recorded {compression} log: {len(data)} bytes, '
                 f'{len(sources[-1].chunks)} chunks, {sources[-1].total} messages')
    return sources


def chunk_fields(data: bytes, start: int) -> dict[str, int]:
    """Byte offsets of a chunk record's fields (MCAP spec: opcode, length, then the body)."""
    body = start + 9
    (clen,) = struct.unpack_from('<I', data, body + 28)
    return {'opcode': start, 'length': start + 1, 'start_time': body, 'end_time': body + 8,
            'uncompressed_size': body + 16, 'uncompressed_crc': body + 24,
            'compression_length': body + 28, 'compression': body + 32,
            'records_length': body + 32 + clen, 'records': body + 40 + clen}


def put(data: bytes, at: int, value: bytes) -> bytes:
    return data[:at] + value + data[at + len(value):]


def flip(data: bytes, at: int, mask: int) -> bytes:
    return data[:at] + bytes([data[at] ^ mask]) + data[at + 1:]


def summary_start(data: bytes) -> int:
    return int(struct.unpack_from('<Q', data, len(data) - 8 - 20)[0])


def log_cases(sources: list[Source], scale: float) -> Iterator[LogCase]:
    """Every damaged copy: deterministic (seeded), ``scale`` sets how many of the random ones."""
    def n(count: int) -> int:
        return max(1, round(count * scale))

    for source in sources:
        rng = random.Random(f'attack-{source.name}')
        data, size, name = source.data, len(source.data), source.name
        here = [(source, 0)]
        every_other = list(enumerate(source.chunks))[::2]  # the first, the third, ...

        def case(label: str, damaged: bytes, placements: list | None = None,
                 name: str = name, here: list = here) -> LogCase:
            return LogCase(f'{name}: {label}', damaged, here if placements is None
                           else placements)

        for i in range(n(110)):  # truncations, evenly over the file
            cut = 1 + (size - 2) * i // n(110) + rng.randrange(50)
            yield case(f'truncated at {cut}', data[:cut])
        for cut in (0, 1, 7, 8, 9, 17, 30, 40):
            yield case(f'truncated at {cut}', data[:cut])
        for k, (start, end, _) in every_other:
            for offset in (0, 1, 9, 40, 60, (end - start) // 2):
                yield case(f'chunk {k} truncated at +{offset}', data[:start + offset])
            for cut in (end - 1, end, end + 9, end + 30):
                yield case(f'chunk {k} truncated at end{cut - end:+d}', data[:cut])
        summary = summary_start(data)
        for i in range(n(16)):
            cut = summary + (size - summary) * i // n(16)
            yield case(f'summary truncated at {cut}', data[:cut])
        for _ in range(n(160)):  # one bit flipped anywhere
            at = rng.randrange(size)
            mask = 1 << rng.randrange(8)
            yield case(f'flipped byte {at} ^ {mask:#x}', flip(data, at, mask))
        for k, (start, end, _) in every_other:  # the chunk header's fields
            fields = chunk_fields(data, start)
            for fname in ('opcode', 'length', 'start_time', 'end_time', 'uncompressed_size',
                          'uncompressed_crc', 'compression_length', 'records_length'):
                for byte in (0, 2) if fname != 'opcode' else (0,):
                    at = fields[fname] + byte
                    mask = 1 << rng.randrange(8)
                    yield case(f'chunk {k} {fname} byte {byte} ^ {mask:#x}',
                               flip(data, at, mask))
            if fields['records'] > fields['compression']:
                if name != 'none':
                    yield case(f'chunk {k} compression renamed',
                               put(data, fields['compression'], b'x' * len(name)))
            for at in (fields['records'], fields['records'] + 5, (start + end) // 2, end - 2):
                yield case(f'chunk {k} records byte {at - start} ^ 0x80', flip(data, at, 0x80))
            for value, label in ((0x00, '0x00'), (0x01, 'header'), (0x05, 'message'),
                                 (0x07, 'message index'), (0x80, 'private'), (0xFF, '0xff')):
                yield case(f'chunk {k} opcode -> {label}', put(data, start, bytes([value])))
            length = end - start - 9
            for value in (0, 1, length - 1, length + 1, 2 * length, 2 ** 63, 2 ** 64 - 1):
                yield case(f'chunk {k} length -> {value}',
                           put(data, fields['length'], struct.pack('<Q', value)))
            for fname, value in (('uncompressed_size', 0), ('uncompressed_size', 2 ** 62),
                                 ('records_length', 0), ('records_length', 2 ** 62),
                                 ('compression_length', 2 ** 31)):
                width = 4 if fname == 'compression_length' else 8
                yield case(f'chunk {k} {fname} -> {value}',
                           put(data, fields[fname], value.to_bytes(width, 'little')))
        for at in range(0, 8):  # the magic and the header
            yield case(f'magic byte {at} ^ 0xff', flip(data, at, 0xFF))
        for _ in range(n(30)):  # the summary section and the footer
            at = summary + rng.randrange(size - summary)
            yield case(f'summary byte {at} ^ 0x10', flip(data, at, 0x10))
        for _ in range(n(50)):  # zeroed ranges
            length = rng.choice((1, 16, 256, 4096, 65536))
            at = rng.randrange(size)
            yield case(f'zeroed {length} bytes at {at}', put(data, at, bytes(min(length,
                                                                                 size - at))))
        for i in range(n(16)):  # zeroed tails (the size kept, not the data)
            at = 8 + (size - 8) * i // n(16)
            yield case(f'zeroed from {at}', data[:at] + bytes(size - at))
        for i in range(n(36)):  # power-loss tails: a cut, then zeros
            cut = 8 + (size - 8) * (2 * i + 1) // (2 * n(36))
            yield case(f'power loss: cut at {cut} + 64 KiB zeros',
                       data[:cut] + bytes(64 * 1024))
        for i in range(n(8)):
            cut = 8 + (size - 8) * (2 * i + 1) // (2 * n(8))
            yield case(f'power loss: cut at {cut} + 4 KiB zeros', data[:cut] + bytes(4096))
            yield case(f'cut at {cut} + 64 KiB random bytes', data[:cut] + rng.randbytes(65536))
        for _ in range(n(20)):  # garbage, insertions, deletions (offsets shift after them)
            at = rng.randrange(8, size)
            yield case(f'16 random bytes at {at}', put(data, at, rng.randbytes(16)[:size - at]))
            yield case(f'byte inserted at {at}', data[:at] + b'\x00' + data[at:],
                       [(source, 0)])
            yield case(f'byte deleted at {at}', data[:at] + data[at + 1:])
        for k in range(0, len(source.chunks), 3):  # a chunk doubled (its bytes twice)
            start, end, _ = source.chunks[k]
            yield case(f'chunk {k} duplicated', data[:end] + data[start:end] + data[end:])
        yield case('empty file', b'')
        yield case('magic only', MAGIC)
        yield case('reversed', data[::-1], [])
        yield case('random bytes', rng.randbytes(size), [])
        yield case('magic + random bytes', MAGIC + rng.randbytes(size), [])
    # concatenations of the three logs (and of one with itself)
    for a in sources:
        for b in sources:
            yield LogCase(f'{a.name}+{b.name}: concatenated', a.data + b.data,
                          [(a, 0), (b, len(a.data))])
            for fraction in (0.25, 0.5, 0.9)[:n(3)]:
                cut = int(len(b.data) * fraction)
                yield LogCase(f'{a.name}+{b.name}: concatenated, second cut at {cut}',
                              a.data + b.data[:cut], [(a, 0), (b, len(a.data))])
                cut = int(len(a.data) * fraction)
                yield LogCase(f'{a.name}+{b.name}: concatenated, first cut at {cut}',
                              a.data[:cut] + b.data, [(a, 0), (b, cut)])
        yield LogCase(f'{a.name}: concatenated with 64 KiB zeros between', a.data + bytes(65536)
                      + a.data, [(a, 0), (a, len(a.data) + 65536)])
    yield LogCase('zstd+lz4+none: three concatenated', b''.join(s.data for s in sources),
                  [(s, sum(len(p.data) for p in sources[:i])) for i, s in enumerate(sources)])


def intact_floor(case: LogCase) -> int:
    """Count the messages of the chunks ``case`` still holds in place (the test's oracle).

    Not for a part whose magic is damaged: that is a foreign file (README: one line, exit 2).
    """
    return sum(count for source, base in case.placements for start, end, count in source.chunks
               if case.data[base:base + len(MAGIC)] == MAGIC
               and case.data[base + start:base + end] == source.data[start:end])


def reader_counts(path: str) -> int:
    """Child: the tolerant reader's counts as one JSON line (LogError: nothing readable)."""
    try:
        log = LogReader(path)
        summary = log.scan()
    except LogError as exc:  # nothing readable: the one-line refusal
        print(json.dumps({'messages': 0, 'iterated': 0, 'known': 0, 'complete': False}))
        print(f'LogReader: {exc}', file=sys.stderr)
        return 2
    iterated = sum(1 for _ in log.messages())
    print(json.dumps({'messages': summary['messages'], 'iterated': iterated,
                      'known': sum(t['count'] for t in summary['topics']),
                      'complete': summary['complete'], 'damaged': len(summary['damaged'])}))
    return 0


def library_count(path: str) -> int:
    print(mcap_reads(Path(path)))
    return 0


def read_damaged(case: LogCase, path: Path, real_info: bool) -> Result:
    """Read one damaged copy with every tool; the verdict and what each tool read."""
    category = CATEGORIES['logs'] + ' (info, reader)'
    path.write_bytes(case.data)
    p = str(path)
    runs = {
        'clot-ros info --json': run_forked(lambda: cli.main(['info', '--json', p]),
                                           LOG_TIMEOUT_S),
        'clot-ros info': run_forked(lambda: cli.main(['info', p]), LOG_TIMEOUT_S),
        'LogReader': run_forked(lambda: reader_counts(p), LOG_TIMEOUT_S),
    }
    if real_info:  # the same, as a process of its own
        runs['clot-ros info (process)'] = run_process(clot_ros_argv('info', p), LOG_TIMEOUT_S)
    library = run_forked(lambda: library_count(p), LOG_TIMEOUT_S)
    reproducer = f'clot-ros info {shlex.quote(p)}  # {case.name}'
    extra: dict[str, Any] = {'bytes': len(case.data)}
    for tool, outcome in runs.items():
        verdict, detail = classify(outcome, expect_error=False)
        if verdict != 'clean':
            return Result(category, case.name, verdict, f'{tool}: {detail}', reproducer, extra)
    lib = int(library.stdout.strip() or 0) if library.rc == 0 else 0
    floor = intact_floor(case)
    try:
        counts = json.loads(runs['LogReader'].stdout)
    except ValueError:
        return Result(category, case.name, 'other', 'LogReader: no counts', reproducer, extra)
    recovered = counts.get('messages', 0)
    extra.update({'recovered': recovered, 'mcap_library': lib, 'intact_chunks': floor,
                  'complete': counts.get('complete')})
    if recovered < max(lib, floor):
        below = ' and '.join(name for name, count in (('the mcap library', lib),
                                                        ('the intact chunks', floor))
                             if recovered < count)
        return Result(category, case.name, 'data lost',
                      f'clot_ros read {recovered} messages, the mcap library {lib}, the intact '
                      f'chunks hold {floor} (less than {below})', reproducer, extra)
    info_rc = runs['clot-ros info --json'].rc
    if info_rc == 0:
        info = json.loads(runs['clot-ros info --json'].stdout)
        listed = sum(t['count'] for t in info['topics'])
        if listed != counts['known'] or counts['iterated'] != counts['known']:
            return Result(category, case.name, 'other',
                          f"info lists {listed} messages, the reader {counts['known']}, "
                          f"messages() yields {counts['iterated']}", reproducer, extra)
    elif recovered:
        return Result(category, case.name, 'other', f'info exit {info_rc}, but the reader '
                      f'read {recovered} messages', reproducer, extra)
    return Result(category, case.name, 'clean', f'{recovered} read (library {lib}, intact '
                  f'{floor})', reproducer, extra)


def log_tool_cases(samples: list[tuple[str, Path]]) -> list[tuple[str, ProcessCase]]:
    """Real ``clot-ros report`` and ``replay`` processes on a sample of the damaged copies."""
    out = []
    for i, (name, path) in enumerate(samples):
        out.append((CATEGORIES['logs'] + ' (report)', ProcessCase(
            f'report: {name}', clot_ros_argv('report', str(path), '-o',
                                             str(path.with_suffix('.report'))),
            expect_error=False)))
        if i % 3 == 0:
            out.append((CATEGORIES['logs'] + ' (replay)', ProcessCase(
                f'replay: {name}', ros2_run('replay', '-p', f'path:={path}',
                                                 '-p', 'rate:=0.0', '-p', 'delay_s:=0.0'),
                expect_error=False, node=True, timeout_s=NODE_TIMEOUT_S, ok_codes=(1, 2))))
    return out


# -- 2. special files -----------------------------------------------------------------------------
def special_files(work: Path) -> dict[str, Path]:
    directory = work / 'special'
    directory.mkdir()
    files = {name: path for name, (path, _) in bad_files(directory).items()}
    extra = {
        'empty': b'',
        'nul_bytes': b'\x00' * 4096,
        'binary': random.Random(5).randbytes(4096),
        'alias_bomb': ('a: &a ["x","x","x","x","x","x","x","x","x"]\n' + ''.join(
            f'{chr(98 + i)}: &{chr(98 + i)} [' + ','.join([f'*{chr(97 + i)}'] * 9) + ']\n'
            for i in range(8))).encode(),
        'huge_float': b'robot:\n  tail_pitch_m: 1e999999\n',
        'long_line': b'# ' + b'x' * (4 * 1024 * 1024) + b'\n',
        'yaml_tag': b'robot: !!python/object/apply:os.system ["true"]\n',
        'bad_yaml': b'robot: [unclosed\n  tail_pitch_m: 1\n',
        'list_top': b'- 1\n- 2\n',
    }
    for name, content in extra.items():
        path = directory / f'{name}.yaml'
        path.write_bytes(content)
        files[name] = path
    loop = directory / 'loop.yaml'  # test_input_files' bad_files makes it now
    if not loop.is_symlink():
        loop.symlink_to(loop)
    files['symlink_loop'] = loop
    huge = directory / 'huge.mcap'  # sparse, 20 GB: a log of nothing but zeros after its magic
    with open(huge, 'wb') as f:
        f.write(MAGIC)
        f.truncate(20 * 1024 ** 3)
    files['20_GB_sparse_log'] = huge
    return files


def special_file_cases(work: Path, full: bool) -> list[ProcessCase]:
    files = special_files(work)
    study_dir = str(work / 'study_special')
    study_options = ['--trials', '1', '--duration-s', '1', '--workers', '1']
    offline: dict[str, Callable[[str, str], list[str]]] = {  # (path, its name) -> arguments
        'sweep --config': lambda p, n: ['sweep', '--config', p, '--freqs', '35:35:5',
                                        '--trials', '1', '--duration-s', '1', '--json'],
        'validate --config': lambda p, n: ['validate', '--config', p],
        'validate --camera-config': lambda p, n: ['validate', '--camera-config', p],
        'calibrate --config': lambda p, n: ['calibrate', '--config', p],
        'calibrate --targets': lambda p, n: ['calibrate', '--targets', p],
        'study --config': lambda p, n: ['study', '--config', p, '--vary', 'frequency_hz=20,30',
                                        *study_options, '-o', f'{study_dir}_{n}'],
        'study --vary': lambda p, n: ['study', '--vary', p, *study_options,
                                      '-o', f'{study_dir}_{n}'],
        'control --config': lambda p, n: ['control', '--mode', 'seek', '--duration-s', '1',
                                          '--config', p],
        'info': lambda p, n: ['info', p],
        'report': lambda p, n: ['report', p, '-o', str(work / f'report_special_{n}')],
    }
    cases = []
    for name, path in files.items():
        if name == '20_GB_sparse_log':
            continue
        for command, make in offline.items():
            if command == 'study --vary' and not str(path).endswith('.yaml'):
                continue  # --vary takes FILE.yaml (else NAME=SPEC)
            cases.append(ProcessCase(f'{command} {name}',
                                     clot_ros_argv(*make(str(path), name))))
    for command in ('info', 'report'):
        cases.append(ProcessCase(f'{command} 20_GB_sparse_log', clot_ros_argv(
            *offline[command](str(files['20_GB_sparse_log']), 'huge'))))
    node_files = [n for n in files if n != '20_GB_sparse_log'] if full else \
        ['dev_zero', 'fifo', 'directory', 'alias_bomb']
    for name in node_files:
        shown = str(files[name])
        cases.append(ProcessCase(f'robot_sim rig_config {name}', ros2_run(
            'robot_sim', '-p', f'rig_config:={shown}'), node=True, accept_s=ACCEPT_S))
        cases.append(ProcessCase(f'protocol protocol {name}', ros2_run(
            'protocol', '-p', f'protocol:={shown}'), node=True, accept_s=ACCEPT_S))
        cases.append(ProcessCase(f'replay path {name}', ros2_run(  # replay ends by itself
            'replay', '-p', f'path:={shown}'), node=True, timeout_s=LOG_TIMEOUT_S))
        cases.append(ProcessCase(f'magnet_driver --params-file {name}', node_procs.ros2() + [
            'run', 'clot_ros', 'magnet_driver', '--ros-args', '--params-file', shown],
            node=True, accept_s=ACCEPT_S))
    for name in (node_files if full else ['dev_zero', 'fifo'])[:8]:
        shown = str(files[name])
        for parameter in ('rig_config', 'protocol'):
            cases.append(ProcessCase(f'sim_node {parameter} {name}', ros2_run(
                'sim_node', '-p', 'duration_s:=0.5', '-p', 'real_time_factor:=0.0',
                '-p', f'output_dir:={work / "sim_special"}', '-p', f'{parameter}:={shown}'),
                node=True, timeout_s=NODE_TIMEOUT_S))
    if full:
        cases += study_resume_cases(work)
    return cases


def replace_file(path: Path, by: str) -> None:
    """Replace ``path`` by a directory, a FIFO or a symbolic link to ``by``."""
    path.unlink()
    if by == 'directory':
        path.mkdir()
    elif by == 'fifo':
        os.mkfifo(path)
    else:
        path.symlink_to(by)


def study_resume_cases(work: Path) -> list[ProcessCase]:
    """Damaged resume files of ``clot-ros study``: a finished study, then its files damaged."""
    reference = work / 'study_reference'
    argv_of = lambda d: clot_ros_argv(  # noqa: E731
        'study', '--vary', 'frequency_hz=20,30', '--trials', '2', '--duration-s', '1',
        '--workers', '1', '--quiet', '-o', str(d))
    made = run_process(argv_of(reference), 300.0)
    if made.rc != 0:
        return [ProcessCase('study: the reference study failed', argv_of(reference))]
    points = (reference / 'points.jsonl').read_text()
    first = points.splitlines()[0]
    damage: dict[str, Callable[[Path], object]] = {
        'points.jsonl NaNx': lambda d: (d / 'points.jsonl').write_text(
            first.replace('-', 'NaNx', 1) + '\n'),
        'points.jsonl cut mid-line': lambda d: (d / 'points.jsonl').write_text(
            points[:len(points) // 2]),
        'points.jsonl binary': lambda d: (d / 'points.jsonl').write_bytes(
            random.Random(3).randbytes(2000)),
        'points.jsonl a directory': lambda d: replace_file(d / 'points.jsonl', 'directory'),
        'points.jsonl a FIFO': lambda d: replace_file(d / 'points.jsonl', 'fifo'),
        'points.jsonl 1 of 2 trials': lambda d: (d / 'points.jsonl').write_text(
            re.sub(r'\[([^\[\]]*?),[^\[\]]*?\]', r'[\1]', first, count=1) + '\n'),
        'points.jsonl deep nesting': lambda d: (d / 'points.jsonl').write_text(
            '[' * 5000 + ']' * 5000 + '\n'),
        'points.jsonl 5000 digits': lambda d: (d / 'points.jsonl').write_text(
            '{"a": ' + '7' * 5000 + '}\n'),
        'study.json a list': lambda d: (d / 'study.json').write_text('[1, 2]\n'),
        'study.json missing': lambda d: (d / 'study.json').unlink(),
        'study.json empty': lambda d: (d / 'study.json').write_text(''),
        'study.json bad UTF-8': lambda d: (d / 'study.json').write_bytes(b'{"a": "caf\xe9"}'),
        'study.json /dev/zero': lambda d: replace_file(d / 'study.json', '/dev/zero'),
    }
    cases = []
    for i, (name, apply) in enumerate(damage.items()):
        target = work / f'study_{i}'

        def setup(target: Path = target, apply: Callable[[Path], object] = apply) -> None:
            shutil.copytree(reference, target)
            apply(target)

        cases.append(ProcessCase(f'study resume: {name}', argv_of(target), expect_error=False,
                                 setup=setup))
    return cases


# -- 3. start-up parameters -----------------------------------------------------------------------
@dataclass
class Parameter:
    node: str
    name: str
    type: str
    range: str


def declared_parameters() -> list[Parameter]:
    """Every node's parameters from the generated reference, docs/parameters.md."""
    params, node = [], ''
    for line in (ROOT / 'docs' / 'parameters.md').read_text().splitlines():
        if line.startswith('## '):
            node = line[3:].strip()
        match = re.match(r'\| `(\w+)` \| (\w+) \| [^|]* \| ([^|]*) \|', line)
        if match and node:
            params.append(Parameter(node, match[1], match[2], match[3].strip()))
    return params


def bad_values(param: Parameter) -> list[str]:
    """Invalid values of one parameter, as ``-p name:=VALUE`` text (parsed as YAML by rcl)."""
    bounds = re.match(r'([\[(])(-?[\d.e+]+), (-?[\d.e+]+)([\])])', param.range)
    values = []
    if param.type in ('double', 'integer') and bounds:
        lo, hi = float(bounds[2]), float(bounds[3])
        fmt = (lambda v: repr(float(v))) if param.type == 'double' else \
            (lambda v: str(int(v)))
        values.append(fmt(hi + max(1.0, abs(hi))))
        values.append(fmt(lo) if bounds[1] == '(' else fmt(lo - max(1.0, abs(lo))))
        values += ['.nan', 'abc'] if param.type == 'double' else ['1.5', '99999999999999999999']
        values.append('.inf' if param.type == 'double' else 'true')
    elif param.type == 'string' and param.range:
        values += ['bogus', '42', "''"]
    elif param.type == 'bool':
        values += ['maybe', '2']
    elif param.type == 'array':
        values += ['notalist', '[1, 2]']
    return values


STANDALONE = ('magnet_driver', 'syringe_pump', 'robot_sim', 'virtual_camera', 'recorder',
              'replay', 'foxglove_bridge', 'protocol', 'rate_controller')


def parameter_cases(work: Path, full: bool) -> list[ProcessCase]:
    cases = []
    out = work / 'sim_params'
    sim_base = ['-p', 'duration_s:=0.5', '-p', 'real_time_factor:=0.0',
                '-p', f'output_dir:={out}']
    params = [p for p in declared_parameters() if p.name not in ('rig_config', 'output_dir',
                                                                 'path', 'protocol')]
    sim_budget = 20  # sim_node takes 15-20 s to start at load 6 on 2 cores: some of them
    replay_log = write_log(work / 'replay_params.mcap')  # a small valid log (no DDS)
    index = 0
    for number, param in enumerate(params):
        values = bad_values(param)  # two of them, in turn: every kind, on some parameter
        for value in dict.fromkeys([values[number % len(values)],
                                    values[(number + 2) % len(values)]] if values else []):
            index += 1
            on_sim = param.node == 'sim_node' or (index % 8 == 0 and sim_budget > 0)
            setting = f'{param.name}:={value}'
            if on_sim:
                sim_budget -= 1
                cases.append(ProcessCase(f'sim_node -p {setting}', ros2_run(
                    'sim_node', *sim_base, '-p', setting), node=True, timeout_s=NODE_TIMEOUT_S))
            elif param.node in STANDALONE:
                node_base = ['-p', f'path:={replay_log}'] if param.node == 'replay' else []
                cases.append(ProcessCase(f'{param.node} -p {setting}', ros2_run(
                    param.node, *node_base, '-p', setting), node=True, accept_s=ACCEPT_S))
    unknown = ['frequncy_hz:=35.0', 'durationS:=1.0', 'magnet_driver.frequency_hz:=40.0',
               'record:=1']
    for setting in unknown:
        cases.append(ProcessCase(f'sim_node -p {setting}', ros2_run('sim_node', *sim_base, '-p',
                                                                    setting),
                                 node=True, timeout_s=NODE_TIMEOUT_S))
    for node in STANDALONE[:4]:
        cases.append(ProcessCase(f'{node} -p no_such_parameter:=1', ros2_run(
            node, '-p', 'no_such_parameter:=1'), node=True, accept_s=ACCEPT_S))
    for setting in ('-r', '-r foo', '-p', '-p frequency_hz'):  # malformed ROS arguments
        argv = node_procs.ros2() + ['run', 'clot_ros', 'magnet_driver', '--ros-args',
                                    *setting.split()]
        cases.append(ProcessCase(f'magnet_driver --ros-args {setting}', argv, node=True,
                                 accept_s=ACCEPT_S))
    return cases


# -- 4. rig configs and protocols -----------------------------------------------------------------
RIG_OVERLAYS = {
    'top-level typo': 'robott:\n  tail_pitch_m: 5.0e-4\n',
    'nested typo': 'robot:\n  tail_pich_m: 5.0e-4\n',
    'unit typo': 'fluid:\n  viscosity_pa: 0.9\n',
    'string for a number': 'robot:\n  tail_pitch_m: abc\n',
    'list for a number': 'robot:\n  tail_pitch_m: [1, 2]\n',
    'mapping for a number': 'robot:\n  tail_pitch_m: {a: 1}\n',
    'bool for a number': 'robot:\n  tail_pitch_m: true\n',
    'null for a number': 'robot:\n  tail_pitch_m: null\n',
    'negative length': 'robot:\n  tail_pitch_m: -5.0e-4\n',
    'zero length': 'robot:\n  head_diameter_m: 0\n',
    'NaN': 'fluid:\n  viscosity_pa_s: .nan\n',
    'infinity': 'fluid:\n  viscosity_pa_s: .inf\n',
    'huge': 'fluid:\n  viscosity_pa_s: 1.0e308\n',
    'tiny': 'catheter:\n  inner_diameter_m: 1.0e-300\n',
    'negative viscosity': 'fluid:\n  viscosity_pa_s: -1.0\n',
    'zero catheter': 'catheter:\n  inner_diameter_m: 0\n',
    'bad enum': 'magnets:\n  model: dipol\n',
    'number for an enum': 'magnets:\n  model: 5\n',
    'handedness 0': 'robot:\n  tail_handedness: 0\n',
    'handedness 0.5': 'robot:\n  tail_handedness: 0.5\n',
    'bad tail coefficients': 'hydrodynamics:\n  tail_coefficients: lighthil\n',
    'quadrature 0': 'hydrodynamics:\n  tail_quadrature_points: 0\n',
    'quadrature 1e9': 'hydrodynamics:\n  tail_quadrature_points: 1000000000\n',
    'quadrature 2.5': 'hydrodynamics:\n  tail_quadrature_points: 2.5\n',
    'section a list': 'robot: [1, 2]\n',
    'section a number': 'robot: 5\n',
    'duplicate key': 'robot:\n  tail_pitch_m: 5.0e-4\n  tail_pitch_m: 6.0e-4\n',
    'tab indentation': 'robot:\n\ttail_pitch_m: 5.0e-4\n',
}
RIG_FILES = {  # whole files, not overlays of the shipped one
    'extends missing': 'extends: absent.yaml\n',
    'extends itself': 'extends: {self}\n',
    'extends a directory': 'extends: /tmp\n',
    'extends a list': 'extends: [a.yaml]\n',
    'extends a cycle': 'extends: {other}\n',
    'empty': '',
    'only comments': '# nothing\n',
    'top level a list': '- 1\n',
    'top level a scalar': '42\n',
    'syntax error': 'robot: {tail_pitch_m: 1\n',
}
PROTOCOL_STEPS = {
    'unknown kind': '- kind: set_magnetz\n  frequency_hz: 30.0\n',
    'kind missing': '- frequency_hz: 30.0\n',
    'step not a mapping': '- 5\n',
    'unknown key': '- kind: set_magnets\n  frequncy_hz: 30.0\n',
    'frequency out of range': '- kind: set_magnets\n  frequency_hz: 400.0\n',
    'frequency a string': '- kind: set_magnets\n  frequency_hz: fast\n',
    'frequency NaN': '- kind: set_magnets\n  frequency_hz: .nan\n',
    'bad agent': '- kind: set_pump\n  agent: water\n',
    'negative flow': '- kind: set_pump\n  flow_rate_ml_per_h: -1.0\n',
    'huge flow': '- kind: set_pump\n  flow_rate_ml_per_h: 1.0e6\n',
    'bad control mode': '- kind: set_controller\n  control_mode: seeek\n',
    'set without values': '- kind: set_magnets\n',
    'negative wait': '- kind: wait\n  duration_s: -5.0\n',
    'wait a string': '- kind: wait\n  duration_s: abc\n',
    'wait infinite': '- kind: wait\n  duration_s: .inf\n',
    'wait without duration': '- kind: wait\n',
    'volume ratio 2': '- kind: wait_volume_ratio\n  ratio: 2.0\n',
    'bad on_timeout': '- kind: wait_converged\n  timeout_s: 10.0\n  on_timeout: explode\n',
    'negative timeout': '- kind: wait_converged\n  timeout_s: -1.0\n',
    'unknown controller_state field': '- kind: set_magnets\n  frequency_hz: '
                                      '{controller_state: bogus_field}\n',
    'controller_state a number': '- kind: set_magnets\n  frequency_hz: {controller_state: 5}\n',
    'name a list': '- kind: wait\n  name: [a]\n  duration_s: 1.0\n',
}
PROTOCOL_FILES = {
    'steps missing': 'name: x\n',
    'steps empty': 'name: x\nsteps: []\n',
    'steps a mapping': 'name: x\nsteps: {a: 1}\n',
    'top-level typo': 'name: x\nstepz:\n  - kind: wait\n    duration_s: 1.0\n',
    'top level a list': '- kind: wait\n',
    'syntax error': 'name: x\nsteps: [\n',
    '100,000 steps': 'name: x\nsteps:\n' + '  - kind: wait\n    duration_s: 1.0\n' * 100000,
}


def config_cases(work: Path, full: bool) -> list[ProcessCase]:
    directory = work / 'configs'
    directory.mkdir()
    rig = ROOT / 'config' / 'rig.yaml'
    files: dict[str, Path] = {}
    for i, (name, body) in enumerate(RIG_OVERLAYS.items()):
        path = directory / f'rig_{i}.yaml'
        path.write_text(f'extends: {rig}\n{body}')
        files[name] = path
    other = directory / 'cycle_b.yaml'
    for i, (name, body) in enumerate(RIG_FILES.items()):
        path = directory / f'rigfile_{i}.yaml'
        path.write_text(body.replace('{self}', path.name).replace('{other}', other.name))
        files[name] = path
        if name == 'extends a cycle':
            other.write_text(f'extends: {path.name}\n')
    cases = []
    for index, (name, path) in enumerate(files.items()):
        cases.append(ProcessCase(f'rig config {name}: sweep', clot_ros_argv(
            'sweep', '--config', str(path), '--freqs', '35:35:5', '--trials', '1',
            '--duration-s', '1', '--json', '--quiet')))
        if full and index % 3 == 0:
            cases.append(ProcessCase(f'rig config {name}: robot_sim', ros2_run(
                'robot_sim', '-p', f'rig_config:={path}'), node=True, accept_s=ACCEPT_S))
    protocols: dict[str, Path] = {}
    for i, (name, steps) in enumerate(PROTOCOL_STEPS.items()):
        path = directory / f'protocol_{i}.yaml'
        path.write_text(f'name: attack_{i}\nsteps:\n' + ''.join(
            f'  {line}\n' for line in steps.splitlines()))
        protocols[name] = path
    for i, (name, body) in enumerate(PROTOCOL_FILES.items()):
        path = directory / f'protocolfile_{i}.yaml'
        path.write_text(body)
        protocols[name] = path
    for index, (name, path) in enumerate(protocols.items()):
        cases.append(ProcessCase(f'protocol {name}', ros2_run(
            'protocol', '-p', f'protocol:={path}'), node=True, accept_s=ACCEPT_S,
            expect_error=name != '100,000 steps'))  # a valid file, only long
        if full and index % 6 == 0:
            cases.append(ProcessCase(f'protocol {name}: sim_node', ros2_run(
                'sim_node', '-p', 'duration_s:=0.5', '-p', 'real_time_factor:=0.0',
                '-p', f'output_dir:={work / "sim_protocols"}', '-p', f'protocol:={path}'),
                node=True, timeout_s=NODE_TIMEOUT_S))
    for name in ('rubbing_99hz', '../rig', '/etc/passwd', 'rubbing_35hz.yaml.bak'):
        cases.append(ProcessCase(f'protocol name {name}', ros2_run(
            'protocol', '-p', f'protocol:={name}'), node=True, accept_s=ACCEPT_S))
    return cases


# -- 5. CLI lines ---------------------------------------------------------------------------------
def silent_server() -> tuple[Any, int]:
    """Listen on a free port and never answer (a hung Dask scheduler); return it and its port."""
    import socket

    server = socket.socket()
    server.bind(('127.0.0.1', 0))
    server.listen(16)
    return server, server.getsockname()[1]


def cli_cases(work: Path, port: int, full: bool) -> list[ProcessCase]:
    out = str(work / 'cli_out')
    log = str(work / 'no_such.mcap')
    sweep_options = {'--freqs': '35:35:5', '--trials': '1', '--duration-s': '1'}
    study = ['study', '--vary', 'frequency_hz=20,30', '--trials', '1', '--duration-s', '1',
             '--workers', '1', '--quiet', '-o', out + '_study']
    control = ['control', '--mode', 'seek', '--duration-s', '1', '--quiet']
    lines: list[list[str]] = [
        [], ['bogus'], ['--bogus'], [''], ['info'], ['report'], ['sweep'], ['study'],
        ['control'], ['validate', '--bogus'], ['calibrate', '--bogus'],
        ['info', log], ['info', log, '--json'], ['info', '--json'], ['info', 'x' * 100000],
        ['report', log, '-o', out], ['report', str(ROOT / 'README.md'), '-o', out],
        ['info', str(ROOT / 'README.md')], ['info', '/'], ['report', log],
    ]
    for freqs in ('20:10:5', '20:45:0', '20:45:-5', 'a:b:c', '20:45', '20', '', '1e9:2e9:1',
                  '0:100000:0.001', '.nan:40:5', '20:.inf:5', '-200:-100:5', '20::5'):
        lines.append(['sweep', '--freqs', freqs, '--trials', '1', '--duration-s', '1'])
    for option, values in (('--duration-s', ('abc', '-1', '0', '.nan', 'nan', 'inf', '1e12')),
                           ('--trials', ('0', '-1', '1000000000', '1.5', 'x')),
                           ('--seed', ('-1', str(2 ** 63), 'x')),
                           ('--workers', ('0', '-1', '1000000', 'x')),
                           ('--flow-rate-ml-per-h', ('-1', 'nan', '1e9')),
                           ('--lytic-concentration-iu-per-ml', ('-1', 'inf')),
                           ('--integration', ('exact',)),
                           ('--plot', (str(work), '/proc/version', '/nonexistent/dir/p.png',
                                       str(ROOT / 'README.md'))),
                           ('--scheduler', ('bogus', 'tcp://', 'tcp://127.0.0.1:1',
                                            'http://127.0.0.1:1', f'tcp://127.0.0.1:{port}'))):
        for value in values:
            options = dict(sweep_options, **{option: value})
            lines.append(['sweep', *[a for o in options.items() for a in o], '--quiet'])
    for vary in ('frequency_hz', 'x=1,2', 'frequency_hz=', 'frequency_hz=a,b',
                 'frequency_hz=20:45:0', 'robot.tail_pich_m=1,2', 'robot=1,2',
                 'frequency_hz=400,500', 'frequency_hz=.nan', 'frequency_hz=0:1e9:1',
                 str(work / 'absent.yaml')):
        lines.append(['study', '--vary', vary, '--trials', '1', '--duration-s', '1',
                      '--workers', '1', '-o', out + '_vary'])
    for option, value in (('--duration-s', '-5'), ('--trials', '0'), ('--seed', '-1'),
                          ('--frequency-hz', '400'), ('-o', str(ROOT / 'README.md')),
                          ('-o', '/proc/version/x')):
        args = list(study)
        at = args.index(option) if option in args else len(args)
        args[at:at + 2] = [option, value]
        lines.append(args)
    for option, value in (('--mode', 'bogus'), ('--duration-s', '-1'), ('--target-rate', '5'),
                          ('--start-frequency-hz', '400'), ('--seed', '-1'),
                          ('--param', 'x'), ('--param', 'x='), ('--param', 'unknown=1'),
                          ('--param', 'min_frequency_hz=abc'), ('--param', 'seek_step_hz=0'),
                          ('--param', 'min_frequency_hz=.nan'), ('--plot', str(work)),
                          ('--duration-s', '1e12')):
        args = list(control)
        if option in args:
            at = args.index(option)
            args[at:at + 2] = [option, value]
        else:
            args += [option, value]
        lines.append(args)
    for args in (['validate', '--trials', '0'], ['validate', '--trials', '-3'],
                 ['validate', '--seed', 'x'], ['validate', '--heldout-trials', '-1'],
                 ['calibrate', '--duration-s', '-1'], ['calibrate', '--max-evaluations', '0'],
                 ['calibrate', '--trials', '-1'], ['calibrate', '--search', '-1'],
                 ['calibrate', '--output', str(work)], ['calibrate', '--output',
                                                        str(ROOT / 'README.md')]):
        lines.append(list(args))
    # each line its own output paths: one that is accepted cannot make the next one's refusal
    cases = [ProcessCase(f'clot-ros {shlex.join(args)[:120]}', clot_ros_argv(
        *[a.replace(out, f'{out}_{i}') for a in args])) for i, args in enumerate(lines)]
    for args in (['--version'], ['-h'], ['info', '-h']):
        cases.append(ProcessCase(f'clot-ros {shlex.join(args)}', clot_ros_argv(*args),
                                 expect_error=False))
    argv = [sys.executable, '-m', 'clot_ros', 'info', os.fsdecode(b'/tmp/\xff\xfe.mcap')]
    cases.append(ProcessCase('clot-ros info <non-UTF-8 path>', argv))
    return cases


# -- the sweep ------------------------------------------------------------------------------------
_print_lock = threading.Lock()
PAUSE: dict[str, Path | None] = {'file': None}  # --pause-file


def wait_while_paused() -> None:
    """Before a case: wait while the --pause-file says 'quiet' (timed runs on the machine)."""
    path = PAUSE['file']
    said = False
    while path is not None:
        try:
            quiet = path.read_text().strip() == 'quiet'
        except OSError:
            quiet = False
        if not quiet:
            return
        if not said:
            progress(f'  paused: {path} says quiet')
            said = True
        time.sleep(30.0)


def progress(text: str) -> None:
    with _print_lock:
        print(text, file=sys.stderr, flush=True)


class Tally:
    """Counts per category as results come in; a progress line now and then."""

    def __init__(self) -> None:
        self.results: list[Result] = []
        self.loads: list[float] = []
        self.wall_s: dict[str, float] = {}  # by --only key: each category's wall time
        self._last = time.monotonic()

    @contextlib.contextmanager
    def timed(self, key: str) -> Iterator[None]:
        start = time.monotonic()
        try:
            yield
        finally:
            self.wall_s[key] = round(time.monotonic() - start, 1)

    def add(self, result: Result, index: int, total: int) -> None:
        self.results.append(result)
        if result.verdict != 'clean':
            progress(f'    {result.verdict}: {result.case}: {result.detail}')
        now = time.monotonic()
        if now - self._last > 20.0 or index == total:
            self._last = now
            self.loads.append(os.getloadavg()[0])
            counts = self.counts().get(result.category, {})
            progress(f'  {result.category}: {index}/{total} (' + ', '.join(
                f'{v} {counts.get(v, 0)}' for v in VERDICTS) + f'; load {self.loads[-1]:.1f})')

    def counts(self) -> dict[str, dict[str, int]]:
        table: dict[str, dict[str, int]] = {}
        for r in self.results:
            row = table.setdefault(r.category, {'tried': 0, **dict.fromkeys(VERDICTS, 0)})
            row['tried'] += 1
            row[r.verdict] += 1
        return table


def run_parallel(tally: Tally, cases: list[tuple[str, ProcessCase]], jobs: int) -> None:
    if not cases:
        return
    progress(f'{cases[0][0]}: {len(cases)} cases')
    with concurrent.futures.ThreadPoolExecutor(max_workers=jobs) as pool:
        futures = [pool.submit(run_case, category, case) for category, case in cases]
        for index, future in enumerate(concurrent.futures.as_completed(futures), 1):
            tally.add(future.result(), index, len(cases))


def keep_input(result: Result, data: bytes, keep: Path | None, number: int) -> None:
    """Copy a non-clean damaged log to ``keep`` and point its reproducer there."""
    if keep is None or result.verdict == 'clean':
        return
    keep.mkdir(parents=True, exist_ok=True)
    path = keep / f'log_{number:05d}.mcap'
    path.write_bytes(data)
    result.reproducer = f'clot-ros info {shlex.quote(str(path))}  # {result.case}'


def sweep(args: argparse.Namespace, work: Path) -> Tally:
    tally = Tally()
    only = set(args.only.split(',')) if args.only else set(CATEGORIES)
    full = not args.quick

    def selected(cases: list[Any], key: str) -> list[Any]:
        if args.case:
            cases = [c for c in cases if args.case in c.name]
        if not full and len(cases) > QUICK_CASES[key]:  # evenly spaced
            cases = [cases[i * len(cases) // QUICK_CASES[key]] for i in range(QUICK_CASES[key])]
        return cases

    if 'logs' in only:
        with tally.timed('logs'):
            logs(args, tally, work, selected)
    for key, make in (('files', lambda: special_file_cases(work, full)),
                      ('params', lambda: parameter_cases(work, full)),
                      ('configs', lambda: config_cases(work, full))):
        if key in only:
            with tally.timed(key):
                run_parallel(tally, [(CATEGORIES[key], c) for c in selected(make(), key)],
                             args.jobs)
    if 'cli' in only:
        with tally.timed('cli'):
            server, port = silent_server()
            try:
                cases = selected(cli_cases(work, port, full), 'cli')
                run_parallel(tally, [(CATEGORIES['cli'], c) for c in cases], args.jobs)
            finally:
                server.close()
    return tally


def logs(args: argparse.Namespace, tally: Tally, work: Path,
         selected: Callable[[list[Any], str], list[Any]]) -> None:
    """Category 1: record the source logs, read every damaged copy, then the sample."""
    full = not args.quick
    compressions = COMPRESSIONS if full else COMPRESSIONS[:1]
    progress(f'damaged logs: recording the source logs (sim_node, {len(compressions)} '
             f'run(s))')
    sources = record_sources(work, compressions)
    scale = 1.0 if full else 0.3
    # Two passes over the (deterministic) generator, so that only one damaged copy is in
    # memory at a time: the names first, to select, then the copies themselves.
    stubs = [LogCase(c.name, b'', []) for c in log_cases(sources, scale)]
    chosen = {id(stub) for stub in selected(stubs, 'logs')}
    total = len(chosen)
    every = max(1, total // (60 if full else 2))  # the sample for report and replay
    category = CATEGORIES['logs'] + ' (info, reader)'
    progress(f'{category}: {total} cases')
    path = work / 'case.mcap'
    sample_dir = work / 'sample'
    sample_dir.mkdir()
    samples: list[tuple[str, Path]] = []
    index = 0
    for stub, case in zip(stubs, log_cases(sources, scale)):
        if id(stub) not in chosen:
            continue
        index += 1
        wait_while_paused()
        result = read_damaged(case, path, real_info=index % args.process_every == 0)
        keep_input(result, case.data, args.keep, index)
        tally.add(result, index, total)
        if index % every == 0:
            samples.append((case.name, sample_dir / f'sample_{index}.mcap'))
            samples[-1][1].write_bytes(case.data)
    run_parallel(tally, log_tool_cases(samples), args.jobs)


def table(tally: Tally) -> str:
    counts = tally.counts()
    rows = [['category', 'tried', *VERDICTS]]
    total = {'tried': 0, **dict.fromkeys(VERDICTS, 0)}
    for category, row in counts.items():
        rows.append([category] + [str(row[k]) for k in ('tried', *VERDICTS)])
        for k in total:
            total[k] += row[k]
    rows.append(['total'] + [str(total[k]) for k in ('tried', *VERDICTS)])
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    text = io.StringIO()
    for r in rows:
        print('  '.join(c.ljust(widths[0]) if i == 0 else c.rjust(widths[i])
                        for i, c in enumerate(r)), file=text)
    return text.getvalue()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--quick', action='store_true', help='a small subset (~2-3 min)')
    parser.add_argument('--json', action='store_true', help='one JSON object on stdout')
    parser.add_argument('--only', default=None, metavar='CATEGORIES',
                        help='comma-separated: ' + ','.join(CATEGORIES))
    parser.add_argument('--case', default=None, metavar='TEXT',
                        help='only the cases whose name contains TEXT')
    parser.add_argument('--jobs', type=int, default=2, metavar='N',
                        help='processes at once in the process categories (2)')
    parser.add_argument('--process-every', type=int, default=20, metavar='N',
                        help='every Nth damaged log is also read by a real clot-ros info '
                             'process (20)')
    parser.add_argument('--keep', type=Path, default=None, metavar='DIR',
                        help='copy each non-clean damaged log here (for its reproducer)')
    parser.add_argument('--pause-file', type=Path, default=None, metavar='FILE',
                        help="start no case while FILE says 'quiet' (a shared machine's "
                             'timed runs)')
    args = parser.parse_args()
    PAUSE['file'] = args.pause_file
    if args.only and not set(args.only.split(',')) <= set(CATEGORIES):
        parser.error(f'--only: one or more of {", ".join(CATEGORIES)}')
    prefixes = os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep)
    if not any((Path(p) / 'lib' / 'clot_ros' / 'sim_node').exists() for p in prefixes if p):
        print('attack_sweep: error: clot_ros is not built on AMENT_PREFIX_PATH '
              '(make build; source install/setup.bash)', file=sys.stderr)
        return 2
    start = time.monotonic()
    load_start = os.getloadavg()
    work = Path(tempfile.mkdtemp(prefix='attack_sweep_'))
    try:
        tally = sweep(args, work)
    finally:
        shutil.rmtree(work, ignore_errors=True)
    load_end = os.getloadavg()
    wall_s = time.monotonic() - start
    failures = [r for r in tally.results if r.verdict != 'clean']
    lines = [table(tally),
             f'{len(tally.results)} attacks in {wall_s / 60:.1f} min; load average (1, 5, 15 '
             f'min) {load_start[0]:.1f} {load_start[1]:.1f} {load_start[2]:.1f} at the start, '
             f'{load_end[0]:.1f} {load_end[1]:.1f} {load_end[2]:.1f} at the end, 1-min max '
             f'{max(tally.loads + [load_end[0]]):.1f}; minutes per category: ' + ', '.join(
                 f'{key} {wall / 60:.1f}' for key, wall in tally.wall_s.items()), '']
    if failures:
        lines.append(f'not clean ({len(failures)}):')
        lines += [f'  [{r.verdict}] {r.category}: {r.case}: {r.detail}\n      {r.reproducer}'
                  for r in failures]
        lines.append('')
    lines.append('not attacked here (covered by tests):')
    lines += [f'  {what}: {", ".join(files)}' for what, files in COVERED_BY_TESTS.items()]
    report = '\n'.join(lines)
    print(report, file=sys.stderr if args.json else sys.stdout)
    if args.json:
        print(json.dumps({
            'benchmark': 'attack_sweep', 'quick': args.quick, 'wall_s': round(wall_s, 1),
            'load_average_start': load_start, 'load_average_end': load_end,
            'load_average_1min_max': max(tally.loads + [load_end[0]]),
            'counts': tally.counts(), 'wall_s_per_category': tally.wall_s,
            'not_clean': [{'category': r.category, 'case': r.case, 'verdict': r.verdict,
                           'detail': r.detail, 'reproducer': r.reproducer, **r.extra}
                          for r in failures],
            'covered_by_tests': COVERED_BY_TESTS}, indent=1))
    return 0


if __name__ == '__main__':
    sys.exit(main())
