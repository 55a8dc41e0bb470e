"""Where the camera's frames are rendered and measured: a worker process, or the caller's thread.

The virtual camera's work per frame (render both views, segment, integrate, fit the rate) is
about 1 ms of numpy/scipy/numba, most of it holding Python's GIL. In ``sim_node`` every node
shares one executor thread, so done there it adds straight onto the rig's wall time. Nothing
in the rig waits for the camera, so :class:`WorkerProcessFrames` does it in a child process
(``python -m clot_ros.camera.worker``), on another core, while the executor goes on; the
node only hands over each frame's inputs and publishes what comes back.

Both runners give the same :class:`FrameOutput` for the same inputs (same code, same seeded
noise; tested byte for byte). Rules of the worker runner:

- at most one frame is in flight: :meth:`~WorkerProcessFrames.submit` of the next frame first
  waits for the previous one, so the camera keeps up with its frame rate however fast the rig
  runs, and never drops a frame (the executor waits instead; the wait is counted);
- outputs come back in frame order; :meth:`~WorkerProcessFrames.collect` returns the finished
  ones without waiting, or, with ``block=True``, all of them;
- the worker holds no ROS state: it exits when its pipe closes (the node closing, or the
  parent process dying) and ignores SIGINT (Ctrl-C reaches the whole process group; the node
  shuts it down);
- if it dies or stops answering, :class:`WorkerExited` says so and the node goes on in its own
  thread (:class:`InlineFrames`).
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass, field
import os
from pathlib import Path
import pickle
import select
import signal
import socket
import struct
import subprocess
import sys
import time
from typing import TYPE_CHECKING, Literal, cast

if TYPE_CHECKING:  # the worker imports numpy/scipy/numba only once its signals are set
    from clot_ros.camera.config import CameraConfig, EstimatorConfig
    from clot_ros.camera.estimate import Calibration
    from clot_ros.camera.image_encoding import EncodedImage
    from clot_ros.camera.pipeline import VirtualCamera
    from clot_ros.camera.render import ViewGeometry
    from clot_ros.physics.clot_geometry import ClotShape

# How long the node waits for one answer of the worker (a frame, or start-up: imports and
# compiled-kernel loading take ~2 s) before it gives up on it and processes frames itself.
WORKER_ANSWER_TIMEOUT_S = 60.0
# How long closing waits for the worker to exit after its pipe closed, before killing it.
WORKER_EXIT_TIMEOUT_S = 2.0
# the node's to handle, ignored here (SIGHUP: a closed terminal reaches the whole session)
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
# A robot pose as on /robot/pose: position (x, y, z) m, then quaternion (x, y, z, w).
PoseValues = tuple[float, float, float, float, float, float, float]
# What the node sends the worker: the settings (first, then on a change), or a frame's inputs
# (the clot's shape None when it is the one sent last).
Request = (tuple[Literal['configure'], 'CameraConfig', 'EstimatorConfig']
           | tuple[Literal['frame'], int, 'ClotShape | None', PoseValues | None])
NODE_THREAD = 'node_thread'
WORKER_PROCESS = 'worker_process'
FRAME_PROCESSING = (WORKER_PROCESS, NODE_THREAD)


class WorkerExited(RuntimeError):
    """The worker process is gone or does not answer; the message says which, in one line."""


_LENGTH = struct.Struct('<I')


class Channel:
    """Pickled objects over a stream socket, each prefixed by its length (little-endian u32).

    A lighter ``multiprocessing.connection.Connection``: a poll is one ``poll(2)`` on a
    poller registered once (the frame loop polls at 50 Hz of simulated time).
    """

    def __init__(self, sock: socket.socket) -> None:
        self._sock = sock
        self._poller = select.poll()
        self._poller.register(sock.fileno(), select.POLLIN)
        self.closed = False

    def send(self, obj: object) -> None:
        data = pickle.dumps(obj, protocol=pickle.HIGHEST_PROTOCOL)
        self._sock.sendall(_LENGTH.pack(len(data)) + data)

    def poll(self, timeout_s: float) -> bool:
        """Whether a message (or the end of the stream) can be read within ``timeout_s``."""
        return bool(self._poller.poll(max(0, int(timeout_s * 1000))))

    def _read(self, n: int) -> bytearray:
        buf = bytearray(n)
        view, got = memoryview(buf), 0
        while got < n:
            k = self._sock.recv_into(view[got:], n - got)
            if k == 0:
                raise EOFError('the other end closed the channel')
            got += k
        return buf

    def recv(self) -> object:
        (n,) = _LENGTH.unpack(self._read(_LENGTH.size))
        return pickle.loads(self._read(n))

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            self._sock.close()


@dataclass(frozen=True)
class FrameOutput:
    """Everything one frame produced, as the node publishes it."""

    stamp_ns: int  # simulated time of the frame
    images: dict[str, EncodedImage] = field(default_factory=dict)
    volume_mm3: float | None = None
    rate_mm3_per_min: float | None = None
    skipped: str | None = None  # why no volume came out (None when one did)
    failure: str | None = None  # the frame could not be taken at all (bad input)
    warning: str | None = None  # taken, but part of its input was ignored (a bad pose)
    calibration: Calibration | None = None  # set on the frame that completed calibration
    views: dict[str, ViewGeometry] | None = None  # ROI geometry, when new
    camera: CameraConfig | None = None  # camera settings the frames use, when new
    cost_s: float = 0.0  # wall time of the frame's processing
    cpu_s: float = 0.0  # CPU time of it (the processing thread)


# What the worker answers: a frame's output, its start-up ('ready', pid), or why it stops.
Answer = FrameOutput | tuple[Literal['ready'], int] | tuple[Literal['fatal'], str]


class FrameProcessor:
    """One :class:`~clot_ros.camera.pipeline.VirtualCamera` and its encoded outputs."""

    def __init__(self, camera: CameraConfig, estimator: EstimatorConfig) -> None:
        from clot_ros.camera.pipeline import VirtualCamera
        self.camera: VirtualCamera = VirtualCamera(camera, estimator)
        self._sent_views: dict[str, ViewGeometry] | None = None
        self._sent_camera: CameraConfig | None = None

    def reconfigure(self, camera: CameraConfig, estimator: EstimatorConfig) -> None:
        self.camera.reconfigure(camera, estimator)

    def frame(self, stamp_ns: int, shape: ClotShape,
              pose_values: PoseValues | None) -> FrameOutput:
        """Render and measure the frame at ``stamp_ns`` (a ValueError becomes ``failure``).

        ``pose_values``: the robot's position (x, y, z) and orientation quaternion
        (x, y, z, w), as on ``/robot/pose``; a bad one is ignored with a ``warning``.
        """
        from clot_ros.camera.image_encoding import encode_image
        from clot_ros.camera.render import RobotPose
        started, started_cpu = time.perf_counter(), time.thread_time()
        pose, warning = None, None
        if pose_values is not None:
            try:
                pose = RobotPose.from_quaternion(pose_values[:3], pose_values[3:])
            except (ValueError, TypeError) as exc:
                warning = f'bad robot pose ignored: {exc}'
        try:
            result = self.camera.frame(stamp_ns * 1e-9, shape, pose)
        except ValueError as exc:  # e.g. a clot far outside the ROI geometry
            return FrameOutput(stamp_ns, failure=f'frame failed: {exc}', warning=warning,
                               cost_s=time.perf_counter() - started,
                               cpu_s=time.thread_time() - started_cpu)
        cfg = self.camera.camera
        views = self.camera.views
        new_views = None if views is self._sent_views else views
        new_camera = None if cfg is self._sent_camera else cfg
        self._sent_views, self._sent_camera = views, cfg
        images = {name: encode_image(dn, cfg.bit_depth) for name, dn in result.images.items()}
        return FrameOutput(
            stamp_ns, images, result.volume_mm3, result.rate_mm3_per_min, result.skipped,
            warning=warning,
            calibration=self.camera.calibration if result.calibrated else None,
            views=new_views, camera=new_camera, cost_s=time.perf_counter() - started,
            cpu_s=time.thread_time() - started_cpu)


class InlineFrames:
    """Frames processed at once, in the caller's thread."""

    processing = NODE_THREAD

    def __init__(self, camera: CameraConfig, estimator: EstimatorConfig) -> None:
        self._processor = FrameProcessor(camera, estimator)
        self._done: list[FrameOutput] = []
        self.wait_s = 0.0  # never waits: the work is done in submit()
        self.waits = 0

    @property
    def ready(self) -> bool:
        return True

    @property
    def in_flight(self) -> int:
        return len(self._done)

    def wait_ready(self) -> None:
        return None

    def submit(self, stamp_ns: int, shape: ClotShape, pose: PoseValues | None) -> None:
        self._done.append(self._processor.frame(stamp_ns, shape, pose))

    def collect(self, block: bool = False) -> list[FrameOutput]:
        done, self._done = self._done, []
        return done

    def reconfigure(self, camera: CameraConfig, estimator: EstimatorConfig) -> None:
        self._processor.reconfigure(camera, estimator)

    def close(self) -> None:
        self._done = []


def _package_root() -> str:
    """Return the directory holding the ``clot_ros`` package (the worker's PYTHONPATH)."""
    return str(Path(__file__).resolve().parents[2])


class WorkerProcessFrames:
    """Frames processed in a child process, one in flight at a time (module docstring)."""

    processing = WORKER_PROCESS

    def __init__(self, camera: CameraConfig, estimator: EstimatorConfig,
                 answer_timeout_s: float = WORKER_ANSWER_TIMEOUT_S) -> None:
        self._answer_timeout_s = answer_timeout_s
        ours, theirs = socket.socketpair()
        env = dict(os.environ)
        env['PYTHONPATH'] = os.pathsep.join(
            p for p in (_package_root(), env.get('PYTHONPATH')) if p)
        # The worker starts with SIGINT and SIGTERM blocked (a signal mask survives exec) until
        # its main() ignores them: a Ctrl-C to the process group while it starts (Python's own
        # start, its imports) stays pending and is then discarded, instead of a traceback. The
        # node gets a signal that came meanwhile when the mask is restored.
        mask = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
        try:
            self._process = subprocess.Popen(
                [sys.executable, '-m', 'clot_ros.camera.worker', '--fd', str(theirs.fileno())],
                pass_fds=(theirs.fileno(),), stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL, env=env)
        except OSError as exc:
            ours.close()
            raise WorkerExited(f'cannot start the camera worker process: {exc}') from exc
        finally:
            signal.pthread_sigmask(signal.SIG_SETMASK, mask)
            theirs.close()
        self._conn = Channel(ours)
        self._ready = False
        self._in_flight = 0
        self._sent_shape: ClotShape | None = None
        self.wait_s = 0.0  # wall time submit()/collect(block=True) waited for the worker
        self.waits = 0  # how many times they had to wait
        self._send(('configure', camera, estimator))

    @property
    def pid(self) -> int:
        return self._process.pid

    @property
    def returncode(self) -> int | None:
        """The worker process's exit status once it has ended (None while it runs)."""
        return self._process.poll()

    @property
    def in_flight(self) -> int:
        return self._in_flight

    @property
    def ready(self) -> bool:
        """Whether the worker has started (imports done, kernels loaded); never waits.

        Asked before the first frame: once frames are in flight, :meth:`collect` reads the
        start-up message in its turn.
        """
        if not self._ready and self._in_flight == 0 and self._poll(0.0):
            self._handle(self._recv())
        return self._ready

    def wait_ready(self) -> None:
        """Wait until the worker has started; WorkerExited if it fails or takes too long."""
        if self._in_flight > 0:
            raise RuntimeError('wait_ready() is for before the first frame')
        waits, wait_s = self.waits, self.wait_s  # start-up is not waiting for frames
        while not self.ready:
            self._wait_one()
        self.waits, self.wait_s = waits, wait_s

    def _exited(self, what: str) -> WorkerExited:
        try:
            code = self._process.wait(timeout=WORKER_EXIT_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            self._process.kill()
            code = self._process.wait()
        return WorkerExited(f'camera worker process (pid {self._process.pid}) {what} '
                            f'(exit code {code})')

    def _send(self, message: Request) -> None:
        try:
            self._conn.send(message)
        except OSError as exc:
            raise self._exited(f'is gone ({exc.strerror or exc})') from exc

    def _poll(self, timeout_s: float) -> bool:
        try:
            return self._conn.poll(timeout_s)
        except OSError as exc:
            raise self._exited(f'is gone ({exc.strerror or exc})') from exc

    def _recv(self) -> Answer:
        try:
            return cast(Answer, self._conn.recv())  # serve() sends nothing else
        except (EOFError, OSError) as exc:
            raise self._exited('exited') from exc

    def _handle(self, message: Answer) -> FrameOutput | None:
        if isinstance(message, FrameOutput):
            self._in_flight -= 1
            return message
        if message[0] == 'ready':
            self._ready = True
            return None
        raise self._exited(f'failed: {message[1]}')  # ('fatal', text): it stops

    def _wait_one(self) -> FrameOutput | None:
        """Wait for the next message (counted as a wait); None for a non-frame one."""
        started = time.perf_counter()
        if not self._poll(self._answer_timeout_s):
            self._process.kill()
            raise self._exited(f'did not answer within {self._answer_timeout_s:g} s')
        message = self._recv()
        self.wait_s += time.perf_counter() - started
        self.waits += 1
        return self._handle(message)

    def submit(self, stamp_ns: int, shape: ClotShape, pose: PoseValues | None) -> None:
        """Hand the frame at ``stamp_ns`` over (after the previous one came back: collect it)."""
        if self._in_flight > 0:
            raise RuntimeError('collect(block=True) the frame in flight before submitting')
        shape_sent = None if shape is self._sent_shape else shape
        self._send(('frame', stamp_ns, shape_sent, pose))
        self._sent_shape = shape
        self._in_flight += 1

    def collect(self, block: bool = False) -> list[FrameOutput]:
        """Return the finished frames' outputs, in order; ``block``: wait for all in flight."""
        done = []
        while self._in_flight > 0:
            if self._poll(0.0):
                out = self._handle(self._recv())
            elif block:
                out = self._wait_one()
            else:
                break
            if out is not None:
                done.append(out)
        return done

    def reconfigure(self, camera: CameraConfig, estimator: EstimatorConfig) -> None:
        self._send(('configure', camera, estimator))

    def close(self) -> None:
        """Close the pipe (the worker exits on it) and reap the process."""
        if self._conn.closed:
            return
        self._conn.close()
        try:
            self._process.wait(timeout=WORKER_EXIT_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            self._process.kill()
            self._process.wait()


def serve(conn: Channel) -> int:
    """Serve requests: configure, then one :class:`FrameOutput` per frame (the worker's loop)."""
    processor: FrameProcessor | None = None
    shape: ClotShape | None = None
    while True:
        try:
            # WorkerProcessFrames._send() sends nothing else.
            message = cast(Request, conn.recv())
        except (EOFError, OSError):
            return 0  # the node closed the pipe, or died
        kind = message[0]
        try:
            if message[0] == 'configure':
                if processor is None:
                    from clot_ros.camera import raster
                    processor = FrameProcessor(message[1], message[2])
                    raster.warm_up()  # load the compiled kernels before the first frame
                    conn.send(('ready', os.getpid()))
                else:
                    processor.reconfigure(message[1], message[2])
            elif message[0] == 'frame' and processor is not None:
                _, stamp_ns, new_shape, pose = message
                if new_shape is not None:
                    shape = new_shape
                assert shape is not None  # the node sends the shape with its first frame
                conn.send(processor.frame(stamp_ns, shape, pose))
            else:
                conn.send(('fatal', f'unexpected request {kind!r}'))
                return 1
        except (EOFError, OSError):
            return 0
        except Exception as exc:  # a bug: say what it was, then stop (the node goes on)
            try:
                conn.send(('fatal', f'{type(exc).__name__}: {exc}'))
            except OSError:
                pass
            raise


def main(argv: list[str] | None = None) -> int:
    """``python -m clot_ros.camera.worker --fd N``: serve frame requests on socket ``N``."""
    # Ctrl-C and a group SIGTERM (timeout, systemd, launch) are the node's to handle: the
    # worker ends when the node closes its channel (or the node's process is gone).
    for signum in STOP_SIGNALS:
        signal.signal(signum, signal.SIG_IGN)  # discards one pending since the start
    signal.pthread_sigmask(signal.SIG_UNBLOCK, STOP_SIGNALS)  # blocked by the node's Popen
    parser = argparse.ArgumentParser(description=main.__doc__)
    parser.add_argument('--fd', type=int, required=True)
    args = parser.parse_args(argv)
    return serve(Channel(socket.socket(fileno=args.fd)))


if __name__ == '__main__':
    # Run the module under its own name, so that what it pickles (FrameOutput) is
    # clot_ros.camera.worker.FrameOutput for the node too, not __main__.FrameOutput.
    from clot_ros.camera import worker
    exit_code = worker.main()
    # Then exit at once: stdout is /dev/null and the channel is closed, and Python's teardown
    # of numba and LLVM (0.3-0.6 s, seconds on a busy machine) only delays the node's close(),
    # which kills a worker still there after WORKER_EXIT_TIMEOUT_S.
    sys.stderr.flush()
    os._exit(exit_code)
