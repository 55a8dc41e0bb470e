"""What the camera's frames cost: counts and times the node reports on ``/diagnostics``.

Plain bookkeeping (no rclpy), shared by the node and ``bench/bench_camera.py``: the first
frame (flat field, compiled-kernel load) is kept apart from the means.
"""

from dataclasses import dataclass

NAN = float('nan')


@dataclass
class FrameCosts:
    """Frames published and skipped, processing and executor-thread times (seconds)."""

    frames: int = 0
    skipped: int = 0
    first_frame_s: float = 0.0  # processing wall time of the first frame (flat field)
    processing_s: float = 0.0  # processing wall time of the frames after the first
    processing_cpu_s: float = 0.0  # processing CPU time (its thread or process) of those
    node_thread_s: float = 0.0  # executor-thread wall time of all frames: hand-over, publishing
    node_thread_cpu_s: float = 0.0  # executor-thread CPU time of the same
    means_from_frame: int = 0  # the means count the frames from this one (restart_means)

    def add_frame(self, cost_s: float, cpu_s: float) -> None:
        """Count a published frame that took ``cost_s`` wall and ``cpu_s`` CPU seconds."""
        if self.frames == 0:
            self.first_frame_s = cost_s
        else:
            self.processing_s += cost_s
            self.processing_cpu_s += cpu_s
        self.frames += 1

    def add_node_thread(self, wall_s: float, cpu_s: float) -> None:
        self.node_thread_s += wall_s
        self.node_thread_cpu_s += cpu_s

    def restart_means(self) -> None:
        """Forget the times so far (not the frame count): the means start again."""
        self.processing_s = self.processing_cpu_s = 0.0
        self.node_thread_s = self.node_thread_cpu_s = 0.0
        self.means_from_frame = self.frames

    @property
    def mean_frame_cost_ms(self) -> float:
        """Mean wall time of processing a frame (render + estimate), after the first, ms."""
        n = self.frames - max(self.means_from_frame, 1)
        return 1e3 * self.processing_s / n if n > 0 else NAN

    @property
    def mean_frame_cpu_ms(self) -> float:
        """Mean CPU time of processing a frame (its thread or process), after the first, ms."""
        n = self.frames - max(self.means_from_frame, 1)
        return 1e3 * self.processing_cpu_s / n if n > 0 else NAN

    @property
    def mean_node_thread_ms(self) -> float:
        """Mean executor-thread wall time per frame: hand-over, waiting, publishing, ms."""
        n = self.frames - self.means_from_frame
        return 1e3 * self.node_thread_s / n if n > 0 else NAN

    @property
    def mean_node_thread_cpu_ms(self) -> float:
        """Mean executor-thread CPU time per frame (the wall time less preemption), ms."""
        n = self.frames - self.means_from_frame
        return 1e3 * self.node_thread_cpu_s / n if n > 0 else NAN
