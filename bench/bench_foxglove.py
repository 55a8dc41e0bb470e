"""Benchmark: the cost of foxglove_bridge in sim_node, as ratios of the rig's speed.

Runs the full rig in this process as ``ros2 run clot_ros sim_node`` does (same nodes, same
executor) in three configurations, interleaved round by round:

- ``bridge off``: the default (``foxglove_port`` -1: no server, no subscriptions);
- ``bridge, no client``: serving (``foxglove_port:=0``), nobody connected;
- ``bridge, one client``: one client subscribed to every channel, reading everything (a
  separate process, this file with ``--sink``: a Python websockets client that counts what
  it receives and decodes nothing, like a fast Foxglove app).

Each run measures a window of ``--window-s`` simulated seconds at real_time_factor 0 that
starts once the client (if any) is subscribed to every channel; the figure is simulated time
per wall second in the window, and per CPU second of this process (steadier on a shared
machine). The summary gives, per configuration, the median and range over rounds, and the
median and range over rounds of the ratio to ``bridge off`` within the round (issue 14: no
client within noise of off). Then, at real_time_factor 1 (``--rt-window-s``), one run with
the bridge off (does this machine keep up at all) and one with one client: whether the rig
keeps up (its achieved real-time factor), whether the client received every ``/clock`` tick
of the window in order (nothing dropped on a reliable topic), and what the bridge reported as
dropped.

    python bench/bench_foxglove.py                   # 3 rounds, 20 s windows, then rtf 1
    python bench/bench_foxglove.py --repeat 5 --window-s 60

Uses a private ROS_DOMAIN_ID (``test/ros_domains.py``) and a temporary log folder, like
bench_sim_node. Figures on a loaded machine are noisy: the ranges say how much.
"""

import argparse
import asyncio
import json
import os
from pathlib import Path
import signal
import statistics
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'test'))
from ros_domains import reserve_domain  # noqa: E402 (a test helper: test/ros_domains.py)

if 'ROS_DOMAIN_ID' not in os.environ:
    os.environ['ROS_DOMAIN_ID'] = str(reserve_domain())
os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

SUBPROTOCOL = 'foxglove.sdk.v1'
OP_MESSAGE_DATA = 0x01
CONFIGS = ('bridge off', 'bridge, no client', 'bridge, one client')
LEAD_IN_S = 1.0  # simulated seconds before a window may start (start-up, first frames)
PROBE_PERIOD_S = 0.02  # wall seconds between looks at the rig's simulated time


# --- the client (a separate process) -----------------------------------------------------
async def _sink(url: str) -> dict:
    """Subscribe to every channel, count messages and bytes per topic until SIGTERM."""
    import websockets

    stop = asyncio.Event()
    asyncio.get_running_loop().add_signal_handler(signal.SIGTERM, stop.set)
    counts: dict[str, list[int]] = {}
    clock_ns: list[int] = []
    async with websockets.connect(url, subprotocols=[SUBPROTOCOL], max_size=None) as ws:
        subscriptions: dict[int, str] = {}

        async def read() -> None:
            async for frame in ws:
                if isinstance(frame, str):
                    msg = json.loads(frame)
                    if msg.get('op') == 'advertise':
                        new = list(msg['channels'])
                        for channel in new:
                            subscriptions[channel['id']] = channel['topic']
                        await ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
                            {'id': c['id'], 'channelId': c['id']} for c in new]}))
                elif frame and frame[0] == OP_MESSAGE_DATA:
                    sub_id = int.from_bytes(frame[1:5], 'little')
                    topic = subscriptions.get(sub_id, '?')
                    entry = counts.setdefault(topic, [0, 0])
                    entry[0] += 1
                    entry[1] += len(frame)
                    if topic == '/clock':
                        clock_ns.append(int.from_bytes(frame[5:13], 'little'))
        reader = asyncio.create_task(read())
        await stop.wait()
        reader.cancel()
    return {'messages': {t: c[0] for t, c in counts.items()},
            'bytes': {t: c[1] for t, c in counts.items()}, 'clock_ns': clock_ns}


def sink_main(url: str) -> int:
    print(json.dumps(asyncio.run(_sink(url))))
    return 0


# --- the rig -----------------------------------------------------------------------------
def run_once(config: str, window_s: float, real_time_factor: float) -> dict:
    import rclpy
    from rclpy.clock import Clock, ClockType
    from rclpy.context import Context
    from rclpy.node import Node
    from rclpy.task import Future

    from clot_ros.nodes import sim_node
    from clot_ros.nodes.foxglove_bridge_node import FoxgloveBridgeNode
    from clot_ros.ros import runner
    from clot_ros.ros.foxglove import bridge_topics

    out_dir = tempfile.mkdtemp(prefix='bench_foxglove_')
    bridge_on = config != 'bridge off'
    args = ['--ros-args', '-p', 'duration_s:=0.0',
            '-p', f'real_time_factor:={real_time_factor}', '-p', f'output_dir:={out_dir}']
    if bridge_on:
        args += ['-p', 'foxglove_port:=0']
    context = Context()
    rclpy.init(args=args, context=context)
    nodes: list = []
    sink = None
    try:
        nodes = sim_node.build(context)
        executor = runner.make_executor(context)
        for node in nodes:
            executor.add_node(node)
        robot = sim_node.robot_of(nodes)
        bridge = next(n for n in nodes if isinstance(n, FoxgloveBridgeNode))
        if config == 'bridge, one client':
            sink = subprocess.Popen([sys.executable, __file__, '--sink', bridge.url],
                                    stdout=subprocess.PIPE, text=True)
        everything = len(bridge_topics())
        probe = Node('bench_probe', context=context)
        executor.add_node(probe)
        nodes.append(probe)
        done = Future()
        window: dict = {}

        def look() -> None:
            sim_s = robot.sim_time_s
            if 't0' not in window:
                subscribed = sink is None or len(bridge.subscribed_topics()) == everything
                if robot.started and sim_s >= LEAD_IN_S and subscribed:
                    window.update(t0=time.monotonic(), cpu0=time.process_time(), sim0=sim_s)
            elif sim_s - window['sim0'] >= window_s:
                window.update(t1=time.monotonic(), cpu1=time.process_time(), sim1=sim_s)
                done.set_result(True)
        probe.create_timer(PROBE_PERIOD_S, look, clock=Clock(clock_type=ClockType.STEADY_TIME))
        runner.spin_until(executor, context, done)
        sim_s = window['sim1'] - window['sim0']
        wall_s = window['t1'] - window['t0']
        cpu_s = window['cpu1'] - window['cpu0']
        result = {'config': config, 'real_time_factor_set': real_time_factor,
                  'sim_s': round(sim_s, 3), 'wall_s': round(wall_s, 3),
                  'real_time_factor': round(sim_s / wall_s, 3),
                  'real_time_factor_per_cpu': round(sim_s / cpu_s, 3),
                  'load_average_1min': os.getloadavg()[0],
                  'window_sim_ns': [round(window['sim0'] * 1e9), round(window['sim1'] * 1e9)],
                  'subscribed_topics': len(bridge.subscribed_topics()),
                  'drop_reports': {a: n for a, (n, _) in bridge.drop_reports().items()}}
        if sink is not None:
            sink.send_signal(signal.SIGTERM)
            received = json.loads(sink.communicate(timeout=60)[0])
            sink = None
            result['client'] = _client_summary(received, result['window_sim_ns'])
        for node in nodes:
            if hasattr(node, 'close'):
                node.close()
        return result
    finally:
        if sink is not None:
            sink.kill()
            sink.wait()
        for node in reversed(nodes):
            node.destroy_node()
        rclpy.try_shutdown(context=context)


def _client_summary(received: dict, window_ns: list[int]) -> dict:
    """Summarise what the client got: /clock ticks missing in the window (smallest step)."""
    clock = [t for t in received['clock_ns'] if window_ns[0] <= t <= window_ns[1]]
    steps = [b - a for a, b in zip(clock, clock[1:], strict=False)]
    tick = min(steps) if steps else 0
    missing = sum(round(s / tick) - 1 for s in steps) if tick > 0 else None
    return {'messages': sum(received['messages'].values()),
            'megabytes': round(sum(received['bytes'].values()) / 1e6, 1),
            'clock_in_window': len(clock), 'clock_missing_in_window': missing,
            'clock_in_order': steps == [s for s in steps if s > 0],
            'per_topic': received['messages']}


def _median(values: list[float]) -> float:
    return float(statistics.median(values))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--window-s', type=float, default=20.0,
                        help='simulated seconds measured per run at real_time_factor 0')
    parser.add_argument('--repeat', type=int, default=3, help='interleaved rounds')
    parser.add_argument('--rt-window-s', type=float, default=5.0,
                        help='simulated seconds of the real_time_factor 1 run (0: none)')
    parser.add_argument('--sink', metavar='URL', help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.sink:
        return sink_main(args.sink)
    print('warm-up', file=sys.stderr)
    run_once('bridge off', 1.0, 0.0)  # numba caches, imports, DDS
    results: list[dict] = []
    for index in range(args.repeat):
        print(f'round {index + 1} of {args.repeat}', file=sys.stderr)
        order = CONFIGS if index % 2 == 0 else tuple(reversed(CONFIGS))  # no position bias
        for config in order:
            result = run_once(config, args.window_s, 0.0)
            result['round'] = index + 1
            results.append(result)
            client = result.get('client')
            extra = (f"; client got {client['messages']} messages, {client['megabytes']} MB, "
                     f"drops reported {sum(result['drop_reports'].values())}") if client else ''
            print(f"  {config:20s} {result['real_time_factor']:6.1f}x real time "
                  f"({result['real_time_factor_per_cpu']:.1f}x per CPU s; load "
                  f"{result['load_average_1min']:.1f}){extra}", file=sys.stderr)
    summary: dict = {'rounds': args.repeat, 'window_s': args.window_s, 'configs': {}}
    for config in CONFIGS:
        rtf = [r['real_time_factor'] for r in results if r['config'] == config]
        per_cpu = [r['real_time_factor_per_cpu'] for r in results if r['config'] == config]
        pairs = [(r, off) for r in results if r['config'] == config
                 for off in results if off['config'] == 'bridge off'
                 and off['round'] == r['round']]
        ratio = [r['real_time_factor'] / off['real_time_factor'] for r, off in pairs]
        cpu_ratio = [r['real_time_factor_per_cpu'] / off['real_time_factor_per_cpu']
                     for r, off in pairs]
        summary['configs'][config] = {
            'real_time_factor_median': _median(rtf), 'real_time_factor_range': [min(rtf),
                                                                                max(rtf)],
            'per_cpu_median': _median(per_cpu),
            'speed_ratio_to_off_median': _median(ratio),
            'speed_ratio_to_off_range': [round(min(ratio), 3), round(max(ratio), 3)],
            'per_cpu_ratio_to_off_median': _median(cpu_ratio),
            'per_cpu_ratio_to_off_range': [round(min(cpu_ratio), 3), round(max(cpu_ratio), 3)]}
    print(f'medians over {args.repeat} round(s), {args.window_s:g} s windows at '
          f'real_time_factor 0:', file=sys.stderr)
    for config, row in summary['configs'].items():
        low, high = row['real_time_factor_range']
        rlow, rhigh = row['speed_ratio_to_off_range']
        print(f"  {config:20s} {row['real_time_factor_median']:6.1f}x real time "
              f"[{low:.1f}, {high:.1f}]; speed ratio to off {row['speed_ratio_to_off_median']:.3f}"
              f" [{rlow:.3f}, {rhigh:.3f}]", file=sys.stderr)
        clow, chigh = row['per_cpu_ratio_to_off_range']
        print(f"  {'':20s} {row['per_cpu_median']:6.1f}x per CPU s; ratio to off "
              f"{row['per_cpu_ratio_to_off_median']:.3f} [{clow:.3f}, {chigh:.3f}]",
              file=sys.stderr)
    if args.rt_window_s > 0:
        print(f'real_time_factor 1, {args.rt_window_s:g} s: bridge off, then one client:',
              file=sys.stderr)
        rt_off = run_once('bridge off', args.rt_window_s, 1.0)  # does the rig keep up at all
        results.append(rt_off)
        rt = run_once('bridge, one client', args.rt_window_s, 1.0)
        results.append(rt)
        client = rt['client']
        summary['real_time_factor_1'] = {
            'achieved_bridge_off': rt_off['real_time_factor'],
            'achieved': rt['real_time_factor'], 'clock_in_window': client['clock_in_window'],
            'clock_missing_in_window': client['clock_missing_in_window'],
            'drop_reports': rt['drop_reports']}
        keeps_up = 'keeps up' if rt['real_time_factor'] >= 0.95 else 'does NOT keep up'
        print(f"  bridge off: achieved {rt_off['real_time_factor']:.3f}x", file=sys.stderr)
        print(f"  one client: achieved {rt['real_time_factor']:.3f}x ({keeps_up}); client: "
              f"{client['clock_in_window']} /clock ticks in the window, "
              f"{client['clock_missing_in_window']} missing, in order "
              f"{client['clock_in_order']}; drops reported: {rt['drop_reports'] or 'none'}",
              file=sys.stderr)
    print(json.dumps({'benchmark': 'foxglove_bridge', 'summary': summary, 'results': results},
                     indent=1))
    return 0


if __name__ == '__main__':
    sys.exit(main())
