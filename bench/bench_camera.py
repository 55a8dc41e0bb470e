"""Benchmark of the virtual camera: accuracy against the true volume, and per-frame cost.

Run: ``python bench/bench_camera.py [--quick]`` (``make bench`` runs every bench). Prints a
summary to stderr and one JSON object to stdout; also writes ``bench/out/camera.json``.

- static: an intact clot, default noise, robot in front of it: per-frame volume error;
- synthetic rubbing: 10 simulated minutes at the paper's 35 Hz rate (−0.885 mm³/min), a
  non-axisymmetric crater, robot in it, 10 frames/s: removal rate vs the truth (optical
  depth and, for comparison, the two-view silhouette method);
- rig rubbing: the same on the rig physics (RigSimulation, 35 Hz, 10 ml/h), when it loads;
- cost: CPU time per frame (render + estimate), the node's cost per frame with message
  building and publishing, and how much the camera slows sim_node (60 simulated s, as fast
  as possible, recorder on; with and without the camera, alternately).
"""

import argparse
import json
import os
from pathlib import Path
import sys
import time

import numpy as np
from scipy import stats

from clot_ros.camera.config import (
    default_camera_config,
    default_estimator_config,
)
from clot_ros.camera.pipeline import VirtualCamera
from clot_ros.camera.render import RobotPose
from clot_ros.camera.synthetic import ErosionScenario, eroding_clot, rig_simulation_frames
from clot_ros.physics.clot_geometry import ClotShape

OUT = Path(__file__).resolve().parent / 'out' / 'camera.json'
TARGET_REAL_TIME_FACTOR = 20.0  # sim_node's target (issue 4)


def log(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def static(n_frames: int) -> dict:
    shape = ClotShape.cylinder(0.002, 0.006, 0.0075, 12, 24)
    pose = RobotPose(np.array([0.006 - 4.5e-3, 0.3e-3, -0.2e-3]), np.array([1.0, 0.0, 0.0]))
    camera = VirtualCamera(default_camera_config(), default_estimator_config())
    errors = []
    for k in range(n_frames):
        result = camera.frame(0.1 * k, shape, pose)
        if result.volume_mm3 is not None:
            errors.append(result.volume_mm3 / shape.volume_mm3() - 1.0)
    e = np.array(errors)
    return {'frames': int(e.size), 'mean_error': float(e.mean()), 'sd_error': float(e.std()),
            'max_abs_error': float(np.abs(e).max())}


def rubbing(frames, camera: VirtualCamera) -> dict:
    t_est, v_est, t_true, v_true, window_rates = [], [], [], [], []
    cpu = 0.0
    for t, shape, pose in frames:
        start = time.process_time()
        result = camera.frame(t, shape, pose)
        cpu += time.process_time() - start
        t_true.append(t)
        v_true.append(shape.volume_mm3())
        if result.volume_mm3 is not None:
            t_est.append(t)
            v_est.append(result.volume_mm3)
        if result.rate_mm3_per_min is not None:
            window_rates.append(result.rate_mm3_per_min)
    t_est, v_est = np.array(t_est), np.array(v_est)
    t_true, v_true = np.array(t_true), np.array(v_true)
    use = t_true >= t_est[0]
    true_rate = float(np.polyfit(t_true[use], v_true[use], 1)[0] * 60.0)
    run_rate = float(stats.theilslopes(v_est, t_est).slope * 60.0)
    # The last sliding-window rate against the truth over the same window.
    window = camera.estimator_cfg.rate_window_s
    last = t_true >= t_true[-1] - window
    true_window = float(np.polyfit(t_true[last], v_true[last], 1)[0] * 60.0)
    return {
        'frames': int(t_true.size), 'duration_s': float(t_true[-1]),
        'true_rate_mm3_per_min': true_rate, 'estimated_rate_mm3_per_min': run_rate,
        'rate_error': run_rate / true_rate - 1.0,
        'window_s': window, 'true_window_rate_mm3_per_min': true_window,
        'last_window_rate_mm3_per_min': window_rates[-1] if window_rates else None,
        'window_rate_error': (window_rates[-1] / true_window - 1.0) if window_rates else None,
        'volume_error_final': float(v_est[-1] / v_true[-1] - 1.0),
        'cpu_ms_per_frame': 1e3 * cpu / t_true.size,
    }


def node_cost(n_frames: int) -> dict:
    """Wall time per frame of VirtualCameraNode driven by /clock as fast as possible."""
    from geometry_msgs.msg import PoseStamped
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Header

    from clot_ros.nodes.virtual_camera_node import VirtualCameraNode
    from clot_ros.ros import qos, topics
    from clot_ros.ros.messages import to_point_cloud
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'test'))
    from ros_domains import reserve_domain  # a test helper: test/ros_domains.py

    context = Context()
    rclpy.init(context=context, domain_id=reserve_domain())
    try:
        executor = SingleThreadedExecutor(context=context)
        camera = VirtualCameraNode(context=context)
        rig = Node('bench_rig', context=context)
        clock = rig.create_publisher(Clock, topics.CLOCK, qos.RELIABLE_QOS)
        shape = ClotShape.cylinder(0.002, 0.006, 0.0075, 12, 24)
        shape_pub = rig.create_publisher(type(to_point_cloud(shape, Header())),
                                         topics.CLOT_SHAPE, qos.LATCHED_QOS)
        pose_pub = rig.create_publisher(PoseStamped, topics.ROBOT_POSE, qos.STATE_QOS)
        pose = PoseStamped()
        pose.header.frame_id = 'catheter'
        pose.pose.position.x = 0.006 - 3.4e-3  # tail tip 0.1 mm short of the clot face
        pose.pose.orientation.w = 1.0
        executor.add_node(camera)
        executor.add_node(rig)
        shape_pub.publish(to_point_cloud(shape, Header(frame_id='catheter')))
        period_ns = int(1e9 / camera.get_parameter('frame_rate_hz').value)
        sim_ns = 0

        def advance(frames: int) -> None:
            nonlocal sim_ns
            target = camera.costs.frames + frames
            while camera.costs.frames < target:
                sim_ns += period_ns
                msg = Clock()
                msg.clock.sec, msg.clock.nanosec = divmod(sim_ns, 1_000_000_000)
                clock.publish(msg)
                pose_pub.publish(pose)
                for _ in range(4):
                    executor.spin_once(timeout_sec=0.0)

        advance(30)  # flat field, calibration, caches
        costs = camera.costs
        costs.restart_means()
        advance(n_frames)
        frames = costs.frames - costs.means_from_frame
        cost_ms, cpu_ms = costs.mean_frame_cost_ms, costs.mean_frame_cpu_ms
        # What the executor thread spends on each frame (hand-over, publishing), wall and CPU.
        node_ms, node_cpu_ms = costs.mean_node_thread_ms, costs.mean_node_thread_cpu_ms
        processing = camera.frame_processing
        executor.shutdown()
        camera.destroy_node()
        rig.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
    rate = default_camera_config().frame_rate_hz
    share = cost_ms * 1e-3 * rate * TARGET_REAL_TIME_FACTOR
    return {'frames': frames, 'frame_processing': processing,
            'wall_ms_per_frame': cost_ms, 'cpu_ms_per_frame': cpu_ms,
            'executor_thread_ms_per_frame': node_ms,
            'executor_thread_cpu_ms_per_frame': node_cpu_ms,
            'frame_rate_hz': rate,
            'camera_wall_s_per_wall_s_at_20x': share,
            'note': 'camera_wall_s_per_wall_s_at_20x = frame cost x frames per wall second '
                    'at 20x real time; a slowdown of sim_node by 1/(1-x) at most if x < 1'}


def sim_node_slowdown(runs: int, duration_s: float) -> dict:
    """Measure how much the camera slows sim_node: the rig with and without it, same process.

    Runs ``bench_sim_node.run_once`` (the full rig at real_time_factor 0, recorder on) with
    and without the camera, alternately, ``runs`` times each. A CPU-share estimate (the
    camera's callback time over the process's) undercounts: it misses what the camera costs
    outside its callbacks (its subscriptions and /clock, the recorder writing its messages,
    DDS delivery), so the slowdown is measured directly, in wall time and per CPU second.
    """
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    import bench_sim_node

    bench_sim_node.run_once(2.0, True, True)  # warm-up
    rows = []
    for _ in range(runs):
        for camera in (True, False):
            r = bench_sim_node.run_once(duration_s, camera, True)
            rows.append({k: r[k] for k in ('camera', 'real_time_factor',
                                           'real_time_factor_per_cpu', 'cpu_s', 'wall_s')})
    ratio = [a['real_time_factor'] / b['real_time_factor'] for a, b in zip(rows[::2], rows[1::2])]
    ratio_cpu = [a['real_time_factor_per_cpu'] / b['real_time_factor_per_cpu']
                 for a, b in zip(rows[::2], rows[1::2])]
    return {'runs': rows, 'with_over_without': ratio, 'with_over_without_per_cpu': ratio_cpu,
            'median_slowdown': float(np.median([1.0 / x for x in ratio])),
            'median_slowdown_per_cpu': float(np.median([1.0 / x for x in ratio_cpu]))}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--quick', action='store_true', help='2 frames/s, shorter runs')
    parser.add_argument('--sim-node', type=int, default=3, metavar='N',
                        help='sim_node runs with and without the camera (60 simulated s '
                             'each) for its slowdown (0 skips them; default 3)')
    args = parser.parse_args()
    camera_cfg = default_camera_config()
    frame_dt = 0.5 if args.quick else 0.1
    report: dict = {'camera': {
        'pixel_size_um': camera_cfg.pixel_size_m * 1e6,
        'width_px': camera_cfg.width_px, 'height_px': camera_cfg.height_px,
        'frame_rate_hz': camera_cfg.frame_rate_hz}}
    log('static clot ...')
    report['static'] = static(100)
    log(f"  volume error: mean {report['static']['mean_error']:+.4f}, "
        f"max |e| {report['static']['max_abs_error']:.4f}")
    scenario = ErosionScenario()
    est = default_estimator_config()
    cam_cfg = default_camera_config(frame_rate_hz=1.0 / frame_dt)
    log('synthetic rubbing, 10 min, optical depth ...')
    report['synthetic_rubbing'] = rubbing(eroding_clot(scenario, frame_dt, 600.0),
                                          VirtualCamera(cam_cfg, est))
    log('synthetic rubbing, 10 min, silhouette (2 frames/s) ...')
    report['synthetic_rubbing_silhouette'] = rubbing(
        eroding_clot(scenario, 0.5, 600.0),
        VirtualCamera(default_camera_config(frame_rate_hz=2.0),
                      default_estimator_config(method='silhouette')))
    try:
        log('rig physics rubbing, 35 Hz, 10 ml/h, 10 min ...')
        report['rig_rubbing'] = rubbing(rig_simulation_frames(35.0, 600.0, frame_dt),
                                        VirtualCamera(cam_cfg, est))
    except ImportError as exc:
        report['rig_rubbing'] = {'skipped': str(exc)}
    for key in ('synthetic_rubbing', 'synthetic_rubbing_silhouette', 'rig_rubbing'):
        r = report[key]
        if 'skipped' not in r:
            log(f"  {key}: true {r['true_rate_mm3_per_min']:+.4f}, estimated "
                f"{r['estimated_rate_mm3_per_min']:+.4f} mm3/min ({r['rate_error']:+.1%}); "
                f"last {r['window_s']:.0f}-s window {r['last_window_rate_mm3_per_min']:+.4f} "
                f"vs {r['true_window_rate_mm3_per_min']:+.4f}; "
                f"{r['cpu_ms_per_frame']:.2f} ms CPU/frame")
    log('node cost per frame (render + estimate + messages) ...')
    report['node_cost'] = node_cost(200 if args.quick else 1000)
    c = report['node_cost']
    log(f"  processing ({c['frame_processing']}): {c['wall_ms_per_frame']:.2f} ms/frame wall, "
        f"{c['cpu_ms_per_frame']:.2f} ms CPU; executor thread "
        f"{c['executor_thread_ms_per_frame']:.2f} ms/frame wall, "
        f"{c['executor_thread_cpu_ms_per_frame']:.2f} ms CPU; at 20x real time and "
        f"{c['frame_rate_hz']:.0f} fps the processing needs "
        f"{c['camera_wall_s_per_wall_s_at_20x']:.2f} s per wall second")
    if args.sim_node > 0:
        log(f'sim_node with and without the camera, {args.sim_node} x 60 simulated s ...')
        try:
            report['sim_node'] = sim_node_slowdown(args.sim_node, 60.0)
        except (OSError, RuntimeError) as exc:
            report['sim_node'] = {'skipped': str(exc)}
        r = report['sim_node']
        if 'skipped' not in r:
            log('  rig with / without camera: '
                + ', '.join(f'{x:.2f}' for x in r['with_over_without'])
                + ' (per CPU second: '
                + ', '.join(f'{x:.2f}' for x in r['with_over_without_per_cpu'])
                + f"); slowdown x{r['median_slowdown']:.2f} (median; "
                f"x{r['median_slowdown_per_cpu']:.2f} per CPU second)")
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(json.dumps(report, indent=2))
    print(json.dumps(report))
    return 0


if __name__ == '__main__':
    sys.exit(main())
