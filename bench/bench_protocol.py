"""Benchmark: what running a protocol costs sim_node, as a speed ratio (with / without).

Runs the rig in this process as ``ros2 run clot_ros sim_node`` does, at real_time_factor 0, for
``--duration-s`` of simulated time, alternately without a protocol and with one that sets the
magnet frequency every ``--step-s`` simulated seconds (a set step and a wait each time, so
the parameter services, the step records and the one-shot timers all run), in ``--rounds``
rounds. Prints each run and, on stdout, one JSON object with the median real-time factors and
the median over rounds of the ratio with / without (1.0 = free).

    python bench/bench_protocol.py                      # full rig, 60 s, 3 rounds
    python bench/bench_protocol.py --no-camera --step-s 1

Uses a private ROS_DOMAIN_ID (domain_coordinator, ``test/ros_domains.py``) on loopback and a
temporary folder for the logs.
"""

import argparse
import json
import os
from pathlib import Path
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
import yaml  # noqa: E402

from clot_ros.nodes import sim_node  # noqa: E402
from clot_ros.ros import runner  # noqa: E402


def protocol_file(directory: Path, duration_s: float, step_s: float) -> Path:
    """Write a protocol that changes the frequency every ``step_s`` and outlasts the run."""
    steps = []
    for i in range(int(duration_s / step_s) + 2):
        steps.append({'kind': 'set_magnets', 'frequency_hz': 34.0 + (i % 3)})
        steps.append({'kind': 'wait', 'duration_s': step_s})
    path = directory / 'bench_protocol.yaml'
    path.write_text(yaml.safe_dump({'name': 'bench', 'steps': steps}))
    return path


def run_once(duration_s: float, protocol: Path | None, camera: bool) -> dict:
    out_dir = tempfile.mkdtemp(prefix='bench_protocol_')
    args = ['--ros-args', '-p', f'duration_s:={duration_s}', '-p', 'real_time_factor:=0.0',
            '-p', f'output_dir:={out_dir}']
    if protocol is not None:
        args += ['-p', f'protocol:={protocol}']
    context = Context()
    rclpy.init(args=args, context=context)
    nodes = []
    try:
        nodes = sim_node.build(context, camera=camera)
        executor = runner.make_executor(context)
        for node in nodes:
            executor.add_node(node)
        robot = sim_node.robot_of(nodes)
        while not robot.started:
            executor.spin_once(timeout_sec=0.01)
        cpu0 = time.process_time()
        runner.spin_until(executor, context, sim_node.run_end(nodes))
        cpu_s = time.process_time() - cpu0
        node = sim_node.protocol_of(nodes)
        steps_done = 0
        if node is not None and node.sequencer is not None:
            current = node.sequencer.current
            steps_done = current.index - 1 if current is not None else len(
                node.sequencer.protocol.steps)
        runner.drain(executor, context)
        for each in nodes:
            if hasattr(each, 'close'):
                each.close()
        return {'protocol': protocol is not None, 'sim_s': robot.sim_time_s,
                'wall_s': round(robot.wall_time_s, 3),
                'real_time_factor': round(robot.sim_time_s / robot.wall_time_s, 2),
                'real_time_factor_per_cpu': round(robot.sim_time_s / cpu_s, 2),
                'steps_done': steps_done, 'load_average_1min': os.getloadavg()[0]}
    finally:
        for each in reversed(nodes):
            each.destroy_node()
        rclpy.try_shutdown(context=context)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration-s', type=float, default=60.0)
    parser.add_argument('--step-s', type=float, default=5.0)
    parser.add_argument('--rounds', type=int, default=3)
    parser.add_argument('--no-camera', action='store_true')
    options = parser.parse_args()
    directory = Path(tempfile.mkdtemp(prefix='bench_protocol_'))
    protocol = protocol_file(directory, options.duration_s, options.step_s)
    rounds = []
    for round_index in range(options.rounds):
        pair = {}
        for with_protocol in (False, True):
            result = run_once(options.duration_s, protocol if with_protocol else None,
                              not options.no_camera)
            pair[with_protocol] = result
            print(f'round {round_index + 1}: {"with" if with_protocol else "without"} '
                  f'protocol: {result["real_time_factor"]}x real time '
                  f'({result["real_time_factor_per_cpu"]}x per CPU s, '
                  f'{result["steps_done"]} steps, load {result["load_average_1min"]:.1f})',
                  file=sys.stderr, flush=True)
        rounds.append(pair)
    ratios = [p[True]['real_time_factor'] / p[False]['real_time_factor'] for p in rounds]
    cpu_ratios = [p[True]['real_time_factor_per_cpu'] / p[False]['real_time_factor_per_cpu']
                  for p in rounds]
    summary = {
        'duration_s': options.duration_s, 'step_s': options.step_s,
        'camera': not options.no_camera,
        'without_protocol_real_time_factor': statistics.median(
            p[False]['real_time_factor'] for p in rounds),
        'with_protocol_real_time_factor': statistics.median(
            p[True]['real_time_factor'] for p in rounds),
        'speed_ratio_median': round(statistics.median(ratios), 3),
        'speed_ratio_per_cpu_median': round(statistics.median(cpu_ratios), 3),
        'rounds': [{'without': p[False], 'with': p[True]} for p in rounds],
    }
    print(f'protocol: speed ratio with / without {summary["speed_ratio_median"]} (median of '
          f'{len(rounds)} rounds; per CPU s {summary["speed_ratio_per_cpu_median"]})',
          file=sys.stderr)
    print(json.dumps(summary))
    return 0


if __name__ == '__main__':
    sys.exit(main())
