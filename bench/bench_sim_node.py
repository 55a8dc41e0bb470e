"""Benchmark: achieved real-time factor of sim_node at real_time_factor 0 (as fast as possible).

Runs the rig in this process exactly as ``ros2 run clot_ros sim_node`` does (same nodes, same
executor), for ``--duration-s`` of simulated time after a short warm-up, and reports the ratio
simulated time / wall time — for the full rig and, with ``--compare``, without the camera,
without the recorder, and with neither, so the cost of each part shows as a ratio. It also
reports simulated time per CPU second of the process (all its threads): on a shared machine
that is the steadier figure, and what an idle core would give.

    python bench/bench_sim_node.py                 # full rig (camera + recorder), 60 s
    python bench/bench_sim_node.py --compare       # five configurations, 3 rounds, medians
    python bench/bench_sim_node.py --profile       # cProfile of the full rig, top 25
    python bench/bench_sim_node.py --control       # full rig, rate_controller off vs seek

``--compare`` runs, in each round: the full rig (camera frames in their worker process), the
full rig with the camera in the executor thread (``frame_processing:=node_thread``), without
the camera, without the recorder, and with neither. The summary gives each configuration's
median real-time factor and the median, over rounds, of the speed ratio with/without the
camera (issue 4: at least 0.75), both on stderr and in the JSON on stdout.

Uses a private ROS_DOMAIN_ID on loopback (default: one reserved for this process with
domain_coordinator, ``test/ros_domains.py``, so that two benchmarks or test suites on one
machine do not receive each other's rig: with a shared domain each run records and steps on
the other's messages too) and writes logs to a
temporary folder. Each row also reports the recorder's message count, the check that no other
rig's messages were mixed in.
"""

import argparse
import cProfile
import json
import os
from pathlib import Path
import pstats
import statistics
import sys
import tempfile
import time

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'test'))
from ros_domains import reserve_domain  # noqa: E402 (a test helper: test/ros_domains.py)

if 'ROS_DOMAIN_ID' not in os.environ:
    os.environ['ROS_DOMAIN_ID'] = str(reserve_domain())
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

import rclpy  # noqa: E402
from rclpy.context import Context  # noqa: E402

from clot_ros.camera.worker import NODE_THREAD as THREAD  # noqa: E402
from clot_ros.camera.worker import WORKER_PROCESS as WORKER  # noqa: E402
from clot_ros.nodes import sim_node  # noqa: E402
from clot_ros.nodes.virtual_camera_node import VirtualCameraNode  # noqa: E402
from clot_ros.ros import runner  # noqa: E402


def run_once(duration_s: float, camera: bool, recorder: bool, profile: bool = False,
             processing: str = 'worker_process', control_mode: str = 'off',
             extra: tuple[str, ...] = ()) -> dict:
    out_dir = tempfile.mkdtemp(prefix='bench_sim_node_')
    context = Context()
    rclpy.init(args=['--ros-args', '-p', f'duration_s:={duration_s}',
                     '-p', 'real_time_factor:=0.0', '-p', f'output_dir:={out_dir}',
                     '-p', f'frame_processing:={processing}',
                     '-p', f'control_mode:={control_mode}'] + [
                         a for p in extra for a in ('-p', p)],
               context=context)
    nodes = []
    try:
        nodes = sim_node.build(context, camera=camera, recorder=recorder)
        executor = runner.make_executor(context)
        for node in nodes:
            executor.add_node(node)
        robot = sim_node.robot_of(nodes)
        profiler = cProfile.Profile() if profile else None
        if profiler:
            profiler.enable()
        # Wait for the start (matching, first frames), then time the run itself.
        while not robot.started:
            executor.spin_once(timeout_sec=0.01)
        cpu0 = time.process_time()
        runner.spin_until(executor, context, robot.finished_future)
        cpu_s = time.process_time() - cpu0
        if profiler:
            profiler.disable()
        camera_node = next((n for n in nodes if isinstance(n, VirtualCameraNode)), None)
        result = {
            'camera': camera, 'recorder': recorder, 'control_mode': control_mode,
            'nodes': [n.get_name() for n in nodes],
            'sim_s': robot.sim_time_s, 'wall_s': round(robot.wall_time_s, 3),
            'real_time_factor': round(robot.sim_time_s / robot.wall_time_s, 2),
            # CPU seconds of this process (all threads): the ratio on an otherwise idle
            # machine, less sensitive to other load than the wall-clock ratio.
            'cpu_s': round(cpu_s, 3),
            'real_time_factor_per_cpu': round(robot.sim_time_s / cpu_s, 2),
            'load_average_1min': os.getloadavg()[0],
            'executor': type(executor).__name__,
            'domain_id': int(os.environ['ROS_DOMAIN_ID']),
        }
        if camera_node is not None:
            result['camera_frame_processing'] = camera_node.frame_processing
            costs = camera_node.costs
            result['camera_frame_ms'] = round(costs.mean_frame_cost_ms, 3)
            result['camera_frame_cpu_ms'] = round(costs.mean_frame_cpu_ms, 3)
            result['camera_executor_thread_ms_per_frame'] = round(costs.mean_node_thread_ms, 3)
            result['camera_executor_thread_cpu_ms_per_frame'] = round(
                costs.mean_node_thread_cpu_ms, 3)
            result['camera_worker_wait_ms'] = round(camera_node.worker_wait_ms, 1)
        controller = next((n for n in nodes if hasattr(n, 'callback_cpu_s')), None)
        if controller is not None:
            # The controller's own callbacks (thread CPU), as a share of the process's CPU.
            result['controller_cpu_s'] = round(controller.callback_cpu_s, 4)
            result['controller_cpu_fraction'] = round(controller.callback_cpu_s / cpu_s, 5)
        recorder_node = next((n for n in nodes if hasattr(n, 'message_count')), None)
        if recorder_node is not None:
            result['recorded_messages'] = recorder_node.message_count
        runner.drain(executor, context)
        for node in nodes:
            if hasattr(node, 'close'):
                node.close()
        if profiler:
            if os.environ.get('BENCH_PROFILE_OUT'):  # pstats file for print_callees & co.
                profiler.dump_stats(os.environ['BENCH_PROFILE_OUT'])
            stats = pstats.Stats(profiler, stream=sys.stderr)
            stats.sort_stats('tottime').print_stats(25)
            stats.sort_stats('cumulative').print_stats(25)
        return result
    finally:
        for node in reversed(nodes):
            node.destroy_node()
        rclpy.try_shutdown(context=context)


TARGET_REAL_TIME_FACTOR = 20.0  # the project's target for the full rig (README)
# Issue 13: the rate controller may cost the rig at most 5 % of its speed.
MIN_CONTROL_SPEED_RATIO = 0.95
# The physics costs more per simulated second at a higher frequency (a fixed number of steps
# per turn): seeking within bounds of one frequency (the driver's default, 35 Hz) does all of
# the controller's work - subscriptions, fits, state messages - at the rig's frequency of the
# run without the controller, so the ratio is the controller's cost alone.
SAME_FREQUENCY = ('min_frequency_hz:=35.0', 'max_frequency_hz:=35.0')
# Issue 4: the camera must not slow the rig "by more than a third". Read strictly: the run may
# take at most 4/3 of its time without the camera, a speed ratio of at least 0.75 (the
# lenient reading, a third less speed, would allow 2/3).
MIN_CAMERA_SPEED_RATIO = 0.75


def label(camera: bool, recorder: bool, processing: str) -> str:
    parts = [f'camera ({processing})' if camera else 'no camera',
             'recorder' if recorder else 'no recorder']
    return ', '.join(parts)


def print_run(result: dict, processing: str) -> None:
    camera = result['camera']
    if camera and result['camera_frame_processing'] != processing:
        print(f"  (the camera's worker failed: it ran in the "
              f"{result['camera_frame_processing']})", file=sys.stderr)
    print(f"  {label(camera, result['recorder'], processing):38s} {result['sim_s']:.0f} s "
          f"simulated in {result['wall_s']:.2f} s: {result['real_time_factor']:5.1f}x real "
          f"time ({result['real_time_factor_per_cpu']:.1f}x per CPU s of this process; "
          f"load {result['load_average_1min']:.1f}; "
          f"{result.get('recorded_messages', '-')} messages recorded)", file=sys.stderr)
    if camera:
        print(f"      camera: {result['camera_frame_ms']:.3f} ms per frame processing "
              f"({result['camera_frame_cpu_ms']:.3f} ms CPU), "
              f"{result['camera_executor_thread_ms_per_frame']:.3f} ms per frame on the "
              f"executor thread ({result['camera_executor_thread_cpu_ms_per_frame']:.3f} ms "
              f"CPU), {result['camera_worker_wait_ms']:.0f} ms waited for the worker in all",
              file=sys.stderr)


def summarise(rounds: list[dict[tuple, dict]]) -> dict:
    """Medians over rounds: each configuration's real-time factor, and the camera's cost.

    The camera's cost is the ratio of the rig's speed with the camera to its speed without
    it, taken within each round (adjacent runs: the machine's load drifts less between them).
    """
    def median(values: list[float]) -> float:
        return float(statistics.median(values)) if values else float('nan')

    keys = list(rounds[0])
    summary = {'rounds': len(rounds), 'real_time_factor_median': {
        label(*key): median([r[key]['real_time_factor'] for r in rounds]) for key in keys}}
    pairs = {'camera speed ratio, recorder on (worker_process)':
             ((True, True, WORKER), (False, True, WORKER)),
             'camera speed ratio, recorder on (node_thread)':
             ((True, True, THREAD), (False, True, WORKER)),
             'camera speed ratio, recorder off (worker_process)':
             ((True, False, WORKER), (False, False, WORKER))}
    ratios = {}
    for name, (with_camera, without) in pairs.items():
        if with_camera in rounds[0] and without in rounds[0]:
            ratios[name] = median([r[with_camera]['real_time_factor']
                                   / r[without]['real_time_factor'] for r in rounds])
    summary['camera_speed_ratio_median'] = ratios
    return summary


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration-s', type=float, default=60.0)
    parser.add_argument('--compare', action='store_true',
                        help='also: camera in the node thread, without camera / recorder / both')
    parser.add_argument('--repeat', type=int, default=None,
                        help='rounds of all configurations, interleaved (default: 3 with '
                             '--compare, else 1); the summary gives medians')
    parser.add_argument('--profile', action='store_true', help='cProfile the full rig')
    parser.add_argument('--control', action='store_true',
                        help='only the full rig with the rate controller off and seeking, '
                             'alternated; the median speed ratio seek / off')
    args = parser.parse_args()
    if args.control:
        return control_cost(args.duration_s, args.repeat or 3)
    repeat = args.repeat or (3 if args.compare else 1)
    # (camera, recorder, where the camera processes its frames)
    configs = [(True, True, WORKER)]
    if args.compare:
        configs += [(True, True, THREAD), (False, True, WORKER), (True, False, WORKER),
                    (False, False, WORKER)]
    run_once(2.0, True, True)  # warm-up: numba caches, imports, DDS
    results, rounds = [], []
    for index in range(repeat):
        print(f'round {index + 1} of {repeat}', file=sys.stderr)
        this_round = {}
        for camera, recorder, processing in configs:
            start = time.monotonic()
            result = run_once(args.duration_s, camera, recorder, args.profile, processing)
            result['process_wall_s'] = round(time.monotonic() - start, 2)
            result['round'] = index + 1
            results.append(result)
            this_round[(camera, recorder, processing)] = result
            print_run(result, processing)
        rounds.append(this_round)
    summary = summarise(rounds)
    print(f'medians over {repeat} round(s):', file=sys.stderr)
    for name, value in summary['real_time_factor_median'].items():
        mark = ''
        if name == label(True, True, WORKER):
            mark = '  (target >= 20x: ' + ('met' if value >= TARGET_REAL_TIME_FACTOR
                                          else 'NOT met') + ')'
        print(f'  {name:38s} {value:5.1f}x real time{mark}', file=sys.stderr)
    for name, value in summary['camera_speed_ratio_median'].items():
        verdict = 'met' if value >= MIN_CAMERA_SPEED_RATIO else 'NOT met'
        print(f'  {name:50s} {value:.2f} (target >= {MIN_CAMERA_SPEED_RATIO:.2f}: '
              f'{verdict})', file=sys.stderr)
    print(json.dumps({'benchmark': 'sim_node', 'summary': summary, 'results': results},
                     indent=1))
    return 0


def control_cost(duration_s: float, repeat: int) -> int:
    """Run the full rig with control_mode off and seek, ``repeat`` rounds, order alternated."""
    run_once(2.0, True, True)  # warm-up
    results, ratios, cpu_ratios = [], [], []
    for index in range(repeat):
        print(f'round {index + 1} of {repeat}', file=sys.stderr)
        pair = {}
        # Alternate the order, so that a load that drifts over the run favours neither.
        for mode in (('off', 'seek') if index % 2 == 0 else ('seek', 'off')):
            result = run_once(duration_s, True, True, control_mode=mode,
                              extra=SAME_FREQUENCY if mode == 'seek' else ())
            result['round'] = index + 1
            results.append(result)
            pair[mode] = result
            print(f"  control_mode {mode:5s} {result['real_time_factor']:6.1f}x real time, "
                  f"{result['real_time_factor_per_cpu']:6.1f}x per CPU s, "
                  f"{result.get('recorded_messages', 0)} messages, controller callbacks "
                  f"{1e3 * result.get('controller_cpu_s', 0.0):.1f} ms CPU "
                  f"({100 * result.get('controller_cpu_fraction', 0.0):.2f} % of the process)",
                  file=sys.stderr)
        ratios.append(pair['seek']['real_time_factor'] / pair['off']['real_time_factor'])
        cpu_ratios.append(pair['seek']['real_time_factor_per_cpu']
                          / pair['off']['real_time_factor_per_cpu'])
    median = statistics.median(ratios)
    shares = [r['controller_cpu_fraction'] for r in results if r['control_mode'] == 'seek']
    share = statistics.median(shares)
    print(f"controller callbacks' share of the process CPU while seeking, median: "
          f'{100 * share:.2f} % (the cost that load does not blur; target <= '
          f'{100 * (1 - MIN_CONTROL_SPEED_RATIO):.0f} %: '
          f"{'met' if share <= 1 - MIN_CONTROL_SPEED_RATIO else 'NOT met'})", file=sys.stderr)
    verdict = 'met' if median >= MIN_CONTROL_SPEED_RATIO else 'NOT met'
    cpu_median = statistics.median(cpu_ratios)
    print(f'speed per CPU second, ratio seek / off, median of {repeat}: {cpu_median:.3f} '
          '(rounds: ' + ', '.join(f'{r:.3f}' for r in cpu_ratios) + ')', file=sys.stderr)
    print(f'speed ratio seek / off, median of {repeat}: {median:.3f} (rounds: '
          + ', '.join(f'{r:.3f}' for r in ratios)
          + f'; target >= {MIN_CONTROL_SPEED_RATIO}: {verdict})', file=sys.stderr)
    print(json.dumps({'benchmark': 'sim_node control', 'speed_ratio_seek_over_off': ratios,
                      'median': median, 'controller_cpu_fraction_median': share,
                      'speed_per_cpu_ratio_seek_over_off': cpu_ratios,
                      'results': results}, indent=1))
    return 0


if __name__ == '__main__':
    sys.exit(main())
