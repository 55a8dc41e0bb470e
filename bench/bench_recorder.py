"""Benchmark: recorder throughput (messages/s, MB/s) against the raw ``mcap`` writer.

Same data for every row: the rig's streams for N simulated steps of 10 ms (clock, magnet
frequency/joint states/field, pump flow, robot pose/twist/wrenches, clot volume/rate at
every step; camera image + volume at 10 Hz; diagnostics at 1 Hz), serialised once with rclpy.

Rows:
- ``raw mcap writer``: ``mcap.writer.Writer`` (uncompressed, 4 MiB chunks), bytes in, file out.
- ``LogWriter``: clot_ros's writer (schemas, QoS/hash metadata, sim-time flush policy).
- ``publish only``: the same bytes published in-process at full speed with no subscriber
  (what the rig's side of rclpy + Fast DDS costs; the recorder row includes it).
- ``RecorderNode``: the same publishing, recorded to MCAP by the recorder node in the same
  executor: rclpy's EventsExecutor (as in sim_node) and the SingleThreadedExecutor; the count
  check proves nothing was dropped.

Run: ``python bench/bench_recorder.py [--steps 3000] [--image 132x144]``. Prints a table and a
JSON line. Timings are wall clock on a shared machine: compare rows, not runs.
"""

import argparse
import json
from pathlib import Path
import sys
import tempfile
import time
import warnings

with warnings.catch_warnings():
    warnings.simplefilter('ignore', DeprecationWarning)
    import rosidl_generator_py  # noqa: F401

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus  # noqa: E402
from geometry_msgs.msg import (  # noqa: E402
    PoseStamped,
    TwistStamped,
    Vector3Stamped,
    WrenchStamped,
)
from mcap.writer import CompressionType, Writer  # noqa: E402
import rclpy  # noqa: E402
from rclpy.context import Context  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.experimental import EventsExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.serialization import serialize_message  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import Image, JointState  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402

from clot_ros.log import msgdefs  # noqa: E402
from clot_ros.log.writer import LogWriter, create_log_file  # noqa: E402
from clot_ros.nodes.recorder_node import RecorderNode  # noqa: E402
from clot_ros.ros import qos  # noqa: E402
from clot_ros.ros.topics import RIG_TOPIC_TYPES  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'test'))
from ros_domains import reserve_domain  # noqa: E402, I001 (a test helper: test/ros_domains.py)

DT_NS = 10_000_000
BURST = 50


def make_data(steps: int, width: int, height: int) -> list[tuple[str, int, bytes]]:
    """(topic, simulated ns, CDR bytes) for ``steps`` steps of the rig, in publication order."""
    out = []
    pixels = bytes(range(256)) * (width * height // 256 + 1)
    for k in range(steps):
        t_ns = k * DT_NS
        sec, nsec = divmod(t_ns, 1_000_000_000)

        def stamped(msg, sec=sec, nsec=nsec):
            msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nsec
            msg.header.frame_id = 'catheter'
            return msg
        clock = Clock()
        clock.clock.sec, clock.clock.nanosec = sec, nsec
        msgs = [('/clock', clock), ('/magnets/frequency_hz', Float64(data=35.0)),
                ('/magnets/joint_states', stamped(JointState(
                    name=['magnet_1', 'magnet_2'], position=[0.1 * k] * 2,
                    velocity=[219.9] * 2))),
                ('/magnets/field', stamped(Vector3Stamped())),
                ('/pump/flow_rate_ml_per_h', Float64(data=10.0)),
                ('/pump/lytic_concentration_iu_per_ml', Float64(data=0.0)),
                ('/robot/pose', stamped(PoseStamped())),
                ('/robot/twist', stamped(TwistStamped())),
                ('/robot/magnetic_wrench', stamped(WrenchStamped())),
                ('/robot/contact_wrench', stamped(WrenchStamped())),
                ('/clot/volume_mm3', Float64(data=94.25)),
                ('/clot/removal_rate_mm3_per_min', Float64(data=-0.5))]
        if k % 10 == 0:
            msgs.append(('/camera/image_raw', stamped(Image(
                height=height, width=width, encoding='mono8', step=width,
                data=pixels[:width * height]))))
            msgs.append(('/camera/volume_mm3', Float64(data=94.0)))
        if k % 100 == 0:
            msgs.append(('/diagnostics', stamped(DiagnosticArray(
                status=[DiagnosticStatus(name='robot_sim')]))))
        out.extend((topic, t_ns, serialize_message(msg)) for topic, msg in msgs)
    return out


def bench_raw_mcap(data, directory: Path) -> float:
    start = time.perf_counter()
    with open(directory / 'raw.mcap', 'wb') as f:
        writer = Writer(f, chunk_size=4 * 1024 * 1024, compression=CompressionType.NONE)
        writer.start(profile='ros2', library='bench')
        channels = {}
        for topic, type_name in RIG_TOPIC_TYPES.items():
            schema = writer.register_schema(type_name, 'ros2msg', b'')
            channels[topic] = writer.register_channel(topic, 'cdr', schema)
        for topic, t_ns, raw in data:
            writer.add_message(channels[topic], log_time=t_ns, publish_time=t_ns, data=raw)
        writer.finish()
    return time.perf_counter() - start


def bench_log_writer(data, directory: Path) -> float:
    start = time.perf_counter()
    path, stream = create_log_file(directory)
    writer = LogWriter(stream)
    for topic, type_name in RIG_TOPIC_TYPES.items():
        writer.add_channel(topic, type_name, [qos.STATE_QOS])
    for topic, t_ns, raw in data:
        writer.write(topic, t_ns, raw)
    writer.close()
    return time.perf_counter() - start


def bench_ros(data, directory: Path, record: bool, domain_id: int,
              events: bool = True) -> tuple[float, int]:
    """Publish ``data`` in bursts in-process; return (seconds until all received, received)."""
    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
    executor = EventsExecutor(context=context) if events \
        else SingleThreadedExecutor(context=context)
    try:
        rig = Node('bench_rig', context=context)
        pubs = {t: rig.create_publisher(msgdefs.message_class(RIG_TOPIC_TYPES[t]), t,
                                        qos.STATE_QOS) for t in {d[0] for d in data}}
        index = [0]
        if record:
            sink = RecorderNode(context=context, parameter_overrides=[
                Parameter('output_dir', value=str(directory))])

            def count():
                counts = sink.counts()
                return sum(n for t, n in counts.items() if t != '/diagnostics') + \
                    counts.get('/diagnostics', 0) - sink.diagnostics_published
        else:  # publishing alone: what the rig's side of DDS costs without any subscriber
            sink = Node('bench_idle', context=context)

            def count():
                return index[0]
        executor.add_node(rig)
        executor.add_node(sink)
        for _ in range(20):  # let the housekeeping and matching settle
            executor.spin_once(timeout_sec=0.01)
        per_burst = len(data) // (len(data) // (BURST * 13) or 1)

        def tick():
            end = min(index[0] + per_burst, len(data))
            for topic, _, raw in data[index[0]:end]:
                pubs[topic].publish(raw)
            index[0] = end
        rig.create_timer(0.0005, tick)
        start = time.perf_counter()
        deadline = start + 120
        while count() < len(data) and time.perf_counter() < deadline:
            executor.spin_once(timeout_sec=0.01)
        elapsed = time.perf_counter() - start
        got = count()
        if record:
            sink.close()
    finally:
        executor.shutdown()
        rclpy.try_shutdown(context=context)
    return elapsed, got


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--steps', type=int, default=3000, help='simulated 10 ms steps')
    parser.add_argument('--image', default='132x144', help='camera image WxH (mono8)')
    parser.add_argument('--domain-id', type=int, default=None,
                        help='ROS domain (default: one reserved for this run with '
                        'domain_coordinator: a shared domain mixes in the messages of other '
                        'runs)')
    args = parser.parse_args()
    if args.domain_id is None:
        args.domain_id = reserve_domain()
    width, height = (int(v) for v in args.image.split('x'))
    data = make_data(args.steps, width, height)
    n, nbytes = len(data), sum(len(d[2]) for d in data)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        directory = Path(tmp)
        rows.append(('raw mcap writer', bench_raw_mcap(data, directory), n))
        rows.append(('LogWriter', bench_log_writer(data, directory), n))
        rows.append(('publish only (no sub)', *bench_ros(data, directory, False,
                                                          args.domain_id)))
        rows.append(('RecorderNode, EventsExecutor', *bench_ros(data, directory, True,
                                                                args.domain_id)))
        rows.append(('RecorderNode, SingleThreaded', *bench_ros(
            data, directory, True, args.domain_id, events=False)))
    print(f'{n} messages, {nbytes / 1e6:.2f} MB, {args.steps * DT_NS / 1e9:.0f} s simulated, '
          f'image {width}x{height}')
    print(f'{"path":<30}{"seconds":>9}{"msgs/s":>11}{"MB/s":>9}{"vs raw":>8}{"received":>10}')
    raw_s = rows[0][1]
    for name, seconds, got in rows:
        print(f'{name:<30}{seconds:>9.3f}{n / seconds:>11.0f}{nbytes / 1e6 / seconds:>9.1f}'
              f'{seconds / raw_s:>8.1f}{got:>10}')
    print(json.dumps({'messages': n, 'megabytes': round(nbytes / 1e6, 3), 'rows': [
        {'path': name, 'seconds': round(s, 4), 'messages_per_s': round(n / s),
         'megabytes_per_s': round(nbytes / 1e6 / s, 2), 'received': got}
        for name, s, got in rows]}))
    dropped = sum(n - row[2] for row in rows[-2:])
    if dropped:
        print(f'RecorderNode dropped {dropped} messages', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
