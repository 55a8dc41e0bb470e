"""Two rigs side by side keep their TF apart: namespaced TF (issue 23, finding 6).

TF moves with a rig's namespace (clot_ros.ros.topics): ``/rigA/tf`` and ``/rigA/tf_static``,
the same frame names in every rig, nothing on the global ``/tf``. Two sim_nodes in /rigA and
/rigB on one ROS domain, each on a clock of its own (``-r /clock:=/rigX/clock``: one /clock
per domain otherwise), are recorded side by side: each log holds its own rig's TF only, one
transform per tick of its own 10-s run (before, both rigs broadcast on /tf and each log held
the other's too, a 96-s span for a 10-s run).
"""

from pathlib import Path
import subprocess

import node_procs as procs
import pytest
from rclpy.serialization import deserialize_message
from ros_domains import reserve_domain
from tf2_msgs.msg import TFMessage

from clot_ros.log.reader import LogReader

pytestmark = pytest.mark.ros

DOMAIN = reserve_domain()
DURATION_S = 10.0
TICKS = 501  # 50 Hz for 10 s, the first tick at 0 included
RUN_TIMEOUT_S = 400.0


def _rig(namespace: str, output_dir: Path, cwd: Path) -> subprocess.Popen:
    args = procs.ros2() + [
        'run', 'clot_ros', 'sim_node', '--ros-args', '-r', f'__ns:=/{namespace}',
        '-r', f'/clock:=/{namespace}/clock', '-p', f'duration_s:={DURATION_S}',
        '-p', 'real_time_factor:=0.0', '-p', 'camera:=false', '-p', f'output_dir:={output_dir}',
        # the camera's parameter with the camera left out: known, not refused as unknown
        '-p', 'method:=silhouette']
    out = open(cwd / f'{namespace}.out', 'w')  # noqa: SIM115 - closed with the process
    try:
        return subprocess.Popen(args, env=procs.env(DOMAIN), stdout=out,
                                stderr=subprocess.STDOUT, cwd=cwd)
    finally:
        out.close()


def test_two_namespaced_rigs_record_their_own_tf(tmp_path):
    procs.require_built_package()
    rigs = {name: _rig(name, tmp_path / name, tmp_path) for name in ('rigA', 'rigB')}
    try:
        for name, proc in rigs.items():
            code = proc.wait(timeout=RUN_TIMEOUT_S)
            output = (tmp_path / f'{name}.out').read_text(errors='replace')
            assert code == 0, output[-3000:]
    finally:
        procs.kill_if_running(*rigs.values())
    for name, other in (('rigA', 'rigB'), ('rigB', 'rigA')):
        (log,) = (tmp_path / name).glob('*.mcap')
        reader = LogReader(log)
        recorded = {t['topic']: t['count'] for t in reader.scan()['topics']}
        assert recorded.get(f'/{name}/tf') == TICKS, recorded
        assert recorded.get(f'/{name}/tf_static'), recorded
        assert not {'/tf', '/tf_static'} & set(recorded), recorded  # nothing global
        assert not any(t.startswith(f'/{other}/') for t in recorded), recorded
        stamps = []
        frames = set()
        for msg in reader.messages(topics=[f'/{name}/tf', f'/{name}/tf_static']):
            for t in deserialize_message(msg.data, TFMessage).transforms:
                frames.add((t.header.frame_id, t.child_frame_id))
                if msg.channel.topic == f'/{name}/tf':
                    stamps.append(t.header.stamp.sec + t.header.stamp.nanosec * 1e-9)
        assert len(stamps) == TICKS
        assert min(stamps) == 0.0 and max(stamps) == pytest.approx(DURATION_S), \
            (min(stamps), max(stamps))  # one run's span, not both rigs'
        assert ('catheter', 'robot') in frames  # the same frame names in every rig
        assert ('catheter', 'magnet_1_base') in frames
