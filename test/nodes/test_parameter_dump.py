"""Every rig node's parameters as ``ros2 param dump`` and the run log see them, and Ctrl-C.

Two rigs, each as a user starts it: ``sim_node`` (one process), and the launch file's node set
as separate executables in one process group (what ``ros2 launch clot_ros rig.launch.py``
starts; the launch package is not on PyPI). From another process the test lists and gets every
node's parameters through its parameter services (what ``ros2 param dump`` does) and compares
them with what the same nodes declare when built here with the same arguments. Then it sends
SIGINT to the process group twice in quick succession (a terminal's Ctrl-C and launch's own
SIGINT): every process exits 0, without a traceback; the log holds every node's parameters and
``clot-ros info`` shows the seed.
"""

import os
from pathlib import Path
import signal
import subprocess
import sys
import time

import launch_procs
import node_procs as procs
import pytest
from rcl_interfaces.srv import GetParameters, ListParameters
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from ros_domains import reserve_domain
from rosgraph_msgs.msg import Clock
import yaml

from clot_ros.log.reader import LogReader
from clot_ros.ros import qos
from clot_ros.ros.remote_parameters import to_python

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[2]
PARAMS_FILE = ROOT / 'config' / 'params.yaml'
DOMAIN = reserve_domain()
DECLARED_DOMAIN = reserve_domain()  # where the test builds the same nodes to read declarations
SEED = 7
START_TIMEOUT_S = 240.0  # a busy 2-core machine: six processes import rclpy, numba, scipy
EXIT_TIMEOUT_S = 60.0
CLOCK_TICKS = 150  # 3 s of simulated time: the recorder has asked every node for its parameters
# The launch file's nodes (protocol only with protocol:=FILE): robot_sim waits for the others.
LAUNCH_PEERS = ('magnet_driver', 'syringe_pump', 'virtual_camera', 'recorder', 'rate_controller')
SIM_NODE_NODES = ('/sim_node', '/protocol', '/magnet_driver', '/syringe_pump', '/robot_sim',
                  '/virtual_camera', '/recorder', '/foxglove_bridge', '/rate_controller')


def _call(node: Node, executor, srv_type, name: str, request, timeout_s: float = 30.0):
    client = node.create_client(srv_type, name)
    try:
        if not client.wait_for_service(timeout_sec=timeout_s):
            raise AssertionError(f'{name}: no service after {timeout_s} s')
        future = client.call_async(request)
        executor.spin_until_future_complete(future, timeout_sec=timeout_s)
        if not future.done():
            raise AssertionError(f'{name}: no answer after {timeout_s} s')
        return future.result()
    finally:
        node.destroy_client(client)


def dump(node: Node, executor, fqn: str) -> dict[str, object]:
    """Return ``fqn``'s parameters as ``ros2 param dump`` gets them: list, then get them all."""
    names = _call(node, executor, ListParameters, f'{fqn}/list_parameters',
                  ListParameters.Request()).result.names
    values = _call(node, executor, GetParameters, f'{fqn}/get_parameters',
                   GetParameters.Request(names=list(names))).values
    assert len(values) == len(names), f'{fqn}: GetParameters answered {len(values)} of ' \
        f'{len(names)} parameters'
    return {name: to_python(_message(name, value)) for name, value in zip(names, values)}


def _message(name, value):
    from rcl_interfaces.msg import Parameter as ParameterMsg
    return ParameterMsg(name=name, value=value)


def declared(nodes) -> dict[str, dict[str, object]]:
    """Return what ``nodes`` declare, read in their own process (the reference)."""
    result = {}
    for node in nodes:
        names = node.list_parameters([], 0).names
        result[node.get_fully_qualified_name()] = {
            p.name: to_python(p.to_parameter_msg()) for p in node.get_parameters(names)}
    return result


def _close(nodes) -> None:
    for node in reversed(nodes):
        close = getattr(node, 'close', None)
        if callable(close):
            close()
        node.destroy_node()


def declared_by_sim_node(args: list[str]) -> dict[str, dict[str, object]]:
    from clot_ros.nodes import sim_node
    context = Context()
    rclpy.init(args=['--ros-args', *args], context=context, domain_id=DECLARED_DOMAIN)
    nodes = []
    try:
        nodes = sim_node.build(context)
        return declared(nodes)
    finally:
        _close(nodes)
        rclpy.try_shutdown(context=context)


def declared_by_launch_nodes(args: dict[str, list[str]]) -> dict[str, dict[str, object]]:
    from clot_ros.nodes.magnet_driver_node import MagnetDriverNode
    from clot_ros.nodes.rate_controller_node import RateControllerNode
    from clot_ros.nodes.recorder_node import RecorderNode
    from clot_ros.nodes.robot_sim_node import RobotSimNode
    from clot_ros.nodes.syringe_pump_node import SyringePumpNode
    from clot_ros.nodes.virtual_camera_node import VirtualCameraNode
    classes = {'magnet_driver': MagnetDriverNode, 'syringe_pump': SyringePumpNode,
               'virtual_camera': VirtualCameraNode, 'recorder': RecorderNode,
               'rate_controller': RateControllerNode,
               'robot_sim': lambda **kw: RobotSimNode(autostart=False, **kw)}
    result = {}
    for name, cls in classes.items():
        context = Context()
        rclpy.init(args=['--ros-args', *args[name]], context=context,
                   domain_id=DECLARED_DOMAIN)
        nodes = []
        try:
            nodes = [cls(context=context)]
            result.update(declared(nodes))
        finally:
            _close(nodes)
            rclpy.try_shutdown(context=context)
    return result


class Observer:
    """A node on the rig's domain: waits for the clock, dumps parameters."""

    def __init__(self) -> None:
        self.context = Context()
        rclpy.init(context=self.context, domain_id=DOMAIN)
        self.node = Node('test_param_dump', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.ticks = 0
        self.node.create_subscription(Clock, '/clock', self._on_clock, qos.RELIABLE_QOS)

    def _on_clock(self, _msg) -> None:
        self.ticks += 1

    def wait_for_clock(self, procs_: list[subprocess.Popen], timeout_s: float) -> None:
        end = time.monotonic() + timeout_s
        while self.ticks < CLOCK_TICKS:
            for proc in procs_:
                assert proc.poll() is None, f'{proc.args[0]} exited {proc.returncode}'
            assert time.monotonic() < end, f'no /clock after {timeout_s} s'
            self.executor.spin_once(timeout_sec=0.1)

    def dump(self, fqns) -> dict[str, dict[str, object]]:
        return {fqn: dump(self.node, self.executor, fqn) for fqn in fqns}

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def _executable(name: str) -> str:
    return str(procs.INSTALL_PREFIX / 'lib' / 'clot_ros' / name)


def _start_group(commands: list[list[str]], cwd: Path) -> list[subprocess.Popen]:
    """Start ``commands`` in one new process group (as a terminal's foreground job)."""
    return launch_procs.start_group(commands, cwd, DOMAIN)


def _ctrl_c_twice(started: list[subprocess.Popen], cwd: Path) -> list[str]:
    """SIGINT to the group, again 50 ms later; return each process's output."""
    group = started[0].pid
    os.killpg(group, signal.SIGINT)
    time.sleep(0.05)  # the second SIGINT: launch's own, after the terminal's
    os.killpg(group, signal.SIGINT)
    outputs = []
    for i, proc in enumerate(started):
        try:
            proc.wait(timeout=EXIT_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            procs.kill_if_running(*started)
            raise AssertionError(f'{proc.args[0]} still running {EXIT_TIMEOUT_S} s after '
                                 'Ctrl-C') from None
        outputs.append((cwd / f'{i}.out').read_text(errors='replace'))
    for proc, output in zip(started, outputs):
        assert proc.returncode == 0, f'{proc.args[0]} exited {proc.returncode}:\n{output}'
        assert 'Traceback' not in output, output
    return outputs


def _in_scratch_dir(tmp_path: Path, monkeypatch, build, args):
    """Build the reference nodes in a directory of their own (the recorder opens a log)."""
    scratch = tmp_path / 'declared'
    scratch.mkdir()
    with monkeypatch.context() as patch:
        patch.chdir(scratch)
        return build(args)


def _check_log(cwd: Path, nodes: dict[str, dict[str, object]]) -> None:
    (log,) = list((cwd / 'runs').glob('*.mcap'))
    recorded = LogReader(log).scan()['parameters']
    for fqn, params in nodes.items():
        assert recorded.get(fqn) == params, (fqn, recorded.get(fqn))
    info = subprocess.run([sys.executable, '-m', 'clot_ros', 'info', str(log)],
                          capture_output=True, text=True, env=procs.env(DOMAIN), check=False)
    assert info.returncode == 0, info.stderr
    assert f'seed {SEED},' in info.stdout, info.stdout
    assert 'unknown' not in info.stdout, info.stdout


def test_sim_node_parameters_dump_and_log(tmp_path, monkeypatch):
    procs.require_built_package()
    args = ['--params-file', str(PARAMS_FILE), '-p', f'seed:={SEED}']
    reference = _in_scratch_dir(tmp_path, monkeypatch, declared_by_sim_node, args)
    assert set(reference) == set(SIM_NODE_NODES)
    observer = Observer()
    started = _start_group([[_executable('sim_node'), '--ros-args', *args]], tmp_path)
    try:
        observer.wait_for_clock(started, START_TIMEOUT_S)
        dumped = observer.dump(SIM_NODE_NODES)
    finally:
        observer.close()
        try:
            _ctrl_c_twice(started, tmp_path)
        finally:
            procs.kill_if_running(*started)
    for fqn in SIM_NODE_NODES:
        assert dumped[fqn] == reference[fqn], fqn
    assert dumped['/robot_sim']['seed'] == SEED
    assert dumped['/robot_sim']['wait_for'] == []
    _check_log(tmp_path, {fqn: reference[fqn] for fqn in SIM_NODE_NODES
                          if fqn != '/sim_node'})


def test_launch_node_set_parameters_dump_log_and_ctrl_c(tmp_path, monkeypatch):
    """The launch file's nodes as separate processes in one process group, then Ctrl-C.

    The params file's values hold where no launch argument is given (issue 23, finding 1:
    the arguments' defaults came after the file and won), a given argument wins (seed).
    """
    procs.require_built_package()
    params = yaml.safe_load(PARAMS_FILE.read_text())
    params['/**/magnet_driver']['ros__parameters']['frequency_hz'] = 40.0
    params['/**/robot_sim']['ros__parameters'].update(real_time_factor=2.0, duration_s=600.0,
                                                      seed=5)
    params_file = tmp_path / 'my_params.yaml'
    params_file.write_text(yaml.safe_dump(params))
    lines = launch_procs.command_lines(params_file, seed=str(SEED))
    assert set(lines) == {'robot_sim', *LAUNCH_PEERS}
    args = {name: line[2:] for name, line in lines.items()}  # after the executable, --ros-args
    reference = _in_scratch_dir(tmp_path, monkeypatch, declared_by_launch_nodes, args)
    observer = Observer()
    started = _start_group(list(lines.values()), tmp_path)
    fqns = [f'/{name}' for name in lines]
    try:
        observer.wait_for_clock(started, START_TIMEOUT_S)
        dumped = observer.dump(fqns)
    finally:
        observer.close()
        try:
            outputs = _ctrl_c_twice(started, tmp_path)
        finally:
            procs.kill_if_running(*started)
    for name, output in zip(lines, outputs):  # issue 23, finding 7: a normal start is quiet
        assert 'no /clock' not in output, f'{name}:\n{output}'
    assert set(reference) == set(fqns)
    for fqn in fqns:
        assert dumped[fqn] == reference[fqn], fqn
    assert dumped['/robot_sim']['seed'] == SEED  # the argument, over the file's 5
    assert dumped['/magnet_driver']['frequency_hz'] == 40.0  # the file's, not 35
    assert dumped['/robot_sim']['real_time_factor'] == 2.0
    assert dumped['/robot_sim']['duration_s'] == 600.0
    assert dumped['/robot_sim']['wait_for'] == [name for name in lines if name != 'robot_sim']
    _check_log(tmp_path, reference)
