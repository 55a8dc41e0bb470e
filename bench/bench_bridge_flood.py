"""Attack: one hostile Foxglove client against sim_node at real_time_factor 1 (issue 24, 3).

sim_node runs as a user runs it (``ros2 run clot_ros sim_node``, ``foxglove_port:=0``,
``foxglove_client_control:=true``: the worst case, commands allowed) for ``--duration-s``
simulated seconds, once without a client and once with a client that, as fast as it can:
asks for 2,000 fake nodes' parameters (and 400 within the per-request limit), subscribes and
unsubscribes 3,000 times, advertises 20,000 channels and sends 5,000 out-of-range commands.

Printed per run: the achieved real-time factor (simulated / wall seconds from sim_node's
summary line), the bridge's WARN lines, sim_node's peak RSS (``/proc``, sampled every 0.2 s)
and the exit status. Target: the flooded run keeps >= 0.95 x real time.

    python bench/bench_bridge_flood.py --duration-s 20
"""

import argparse
import asyncio
import json
import os
from pathlib import Path
import re
import struct
import subprocess
import sys
import tempfile
import threading
import time

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'test'))
sys.path.insert(0, str(ROOT / 'test' / 'nodes'))
import node_procs as procs  # noqa: E402
from ros_domains import reserve_domain  # noqa: E402

SERVING = re.compile(r'\[foxglove_bridge\]: serving ws://127\.0\.0\.1:(\d+)')
SUMMARY = re.compile(r'(\d+\.\d+) s simulated in (\d+\.\d+) s')


async def flood(port: int) -> None:
    import websockets
    async with websockets.connect(f'ws://127.0.0.1:{port}', subprotocols=['foxglove.sdk.v1'],
                                  max_size=None) as ws:
        channels: dict[str, int] = {}
        while '/robot/pose' not in channels:
            frame = await ws.recv()
            msg = json.loads(frame) if isinstance(frame, str) else {}
            if isinstance(msg, dict) and msg.get('op') == 'advertise':
                channels.update({c['topic']: c['id'] for c in msg['channels']})
        fake = [f'/fake_{k}.x' for k in range(2000)]
        await ws.send(json.dumps({'op': 'getParameters', 'id': 'a', 'parameterNames': fake}))
        await ws.send(json.dumps({'op': 'getParameters', 'id': 'b',
                                  'parameterNames': fake[:400]}))
        for k in range(3000):
            await ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
                {'id': k, 'channelId': channels['/robot/pose']}]}))
            await ws.send(json.dumps({'op': 'unsubscribe', 'subscriptionIds': [k]}))
        for start in range(1, 20001, 1000):
            await ws.send(json.dumps({'op': 'advertise', 'channels': [
                {'id': k, 'topic': '/pump/cmd_flow_rate_ml_per_h', 'encoding': 'json',
                 'schemaName': 'std_msgs/msg/Float64'} for k in range(start, start + 1000)]}))
        for _ in range(5000):
            await ws.send(struct.pack('<BI', 1, 1) + b'{"data": 1e9}')
        await asyncio.sleep(1.0)


def peak_rss_mb(pid: int, stop: threading.Event, out: list[float]) -> None:
    while not stop.is_set():
        try:
            for line in Path(f'/proc/{pid}/status').read_text().splitlines():
                if line.startswith('VmRSS:'):
                    out.append(int(line.split()[1]) / 1024)
        except OSError:
            return
        time.sleep(0.2)


def run(duration_s: float, attack: bool, domain: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        err = Path(tmp) / 'stderr.txt'
        with open(err, 'w') as stderr:
            proc = subprocess.Popen(
                procs.ros2() + ['run', 'clot_ros', 'sim_node', '--ros-args',
                                '-p', 'foxglove_port:=0', '-p', 'foxglove_client_control:=true',
                                '-p', 'real_time_factor:=1.0', '-p', f'duration_s:={duration_s}',
                                '-p', f'output_dir:={tmp}'],
                env=procs.env(domain), stdout=subprocess.PIPE, stderr=stderr, text=True)
            rss: list[float] = []
            stop = threading.Event()
            sampler = threading.Thread(target=peak_rss_mb, args=(proc.pid, stop, rss))
            sampler.start()
            assert procs.wait_for_text(err, '[robot_sim]: running', 240.0, proc)
            match = SERVING.search(err.read_text())
            assert match
            attack_s = None
            if attack:
                started = time.monotonic()
                asyncio.run(flood(int(match.group(1))))
                attack_s = time.monotonic() - started
            stdout, _ = proc.communicate(timeout=duration_s * 5 + 120)
            stop.set()
            sampler.join()
        text = err.read_text()
    found = SUMMARY.search(stdout)
    factor = float(found.group(1)) / float(found.group(2)) if found else float('nan')
    return {'attack': attack, 'rc': proc.returncode, 'real_time_factor': round(factor, 3),
            'warn_lines': sum('[WARN]' in line and 'foxglove_bridge' in line
                              for line in text.splitlines()),
            'peak_rss_mb': round(max(rss), 1) if rss else None,
            'attack_send_s': None if attack_s is None else round(attack_s, 2),
            'traceback': 'Traceback' in text}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--duration-s', type=float, default=20.0)
    args = parser.parse_args()
    domain = reserve_domain()
    for attack in (False, True):
        print(json.dumps(run(args.duration_s, attack, domain)), flush=True)


if __name__ == '__main__':
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    main()
