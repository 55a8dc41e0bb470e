"""config/params.yaml and launch/rig.launch.py agree with the nodes (launch is not installed)."""

import ast
import importlib.util
from pathlib import Path

import pytest
from rclpy.parameter import Parameter
from ros_domains import reserve_domain
import yaml

from clot_ros.nodes.magnet_driver_node import MagnetDriverNode
from clot_ros.nodes.robot_sim_node import RobotSimNode
from clot_ros.nodes.syringe_pump_node import SyringePumpNode

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[2]
DOMAIN = reserve_domain()
NODES = {'/**/magnet_driver': MagnetDriverNode, '/**/syringe_pump': SyringePumpNode,
         '/**/robot_sim': RobotSimNode}


def _params():
    return yaml.safe_load((ROOT / 'config' / 'params.yaml').read_text())


def test_params_yaml_values_are_accepted_by_the_nodes(rig_factory):
    rig = rig_factory(DOMAIN)
    params = _params()
    for name, cls in NODES.items():
        values = params[name]['ros__parameters']
        node = rig.add(cls(context=rig.context, parameter_overrides=[
            Parameter(k, value=v) for k, v in values.items()]))
        for key, value in values.items():
            assert node.get_parameter(key).value == value, (name, key)
    assert params['/**/recorder']['ros__parameters']['output_dir'] == 'runs'


def test_launch_file_starts_the_rig_executables():
    tree = ast.parse((ROOT / 'launch' / 'rig.launch.py').read_text())
    executables = {kw.value.value for node in ast.walk(tree) if isinstance(node, ast.Call)
                   for kw in node.keywords if kw.arg == 'executable'}
    assert executables == {'magnet_driver', 'syringe_pump', 'robot_sim', 'virtual_camera',
                           'recorder', 'protocol', 'rate_controller'}
    setup = ast.parse((ROOT / 'setup.py').read_text())
    table = next(n.value for n in ast.walk(setup) if isinstance(n, ast.Assign)
                 and getattr(n.targets[0], 'id', '') == 'NODE_EXECUTABLES')
    modules = ast.literal_eval(table)
    for executable in executables:
        assert importlib.util.find_spec(f'clot_ros.nodes.{modules[executable]}'), executable


def _calls(tree, name):
    return [node for node in ast.walk(tree) if isinstance(node, ast.Call)
            and getattr(node.func, 'id', getattr(node.func, 'attr', '')) == name]


def test_launch_file_waits_for_the_peers_and_ends_with_robot_sim():
    """The launch description as code: wait_for, namespace, OnProcessExit(robot_sim) -> Shutdown.

    (A pip-only machine has no launch package; the next test runs it where one is installed.)
    """
    source = (ROOT / 'launch' / 'rig.launch.py').read_text()
    tree = ast.parse(source)
    nodes = _calls(tree, 'Node')
    assert len(nodes) == 7  # the rig's five, rate_controller, the protocol node (protocol:=FILE)
    for node in nodes:  # every node in the launch's namespace
        assert any(kw.arg == 'namespace' for kw in node.keywords), ast.unparse(node)
    robot = next(n for n in nodes if any(kw.arg == 'executable' and kw.value.value == 'robot_sim'
                                         for kw in n.keywords))
    assert "'wait_for': wait_for" in ast.unparse(robot)
    peers = ast.literal_eval(next(n.value for n in ast.walk(tree) if isinstance(n, ast.Assign)
                                  and getattr(n.targets[0], 'id', '') == 'PEERS'))
    launched = {kw.value.value for n in nodes for kw in n.keywords if kw.arg == 'executable'}
    assert {name for name, _ in peers} == launched - {'robot_sim', 'protocol'}
    # robot_sim waits for the protocol node too, when the launch starts one.
    assert "wait_for.append('protocol')" in source
    (handler,) = _calls(tree, 'OnProcessExit')
    keywords = {kw.arg: kw.value for kw in handler.keywords}
    assert ast.unparse(keywords['target_action']) == 'robot_sim'
    (shutdown,) = _calls(keywords['on_exit'], 'Shutdown')
    assert _calls(tree, 'RegisterEventHandler')
    assert "DeclareLaunchArgument('namespace'" in source


def test_launch_runs_the_rig_and_shuts_down_when_robot_sim_finishes(tmp_path):
    """ros2 launch as far as this machine has it: the real launch / launch_ros, if importable."""
    pytest.importorskip('launch_ros', reason='launch_ros is not on PyPI (full ROS 2 install)')
    import subprocess
    import sys

    import node_procs as procs

    procs.require_built_package()
    script = (
        'import sys\n'
        'from launch import LaunchDescription, LaunchService\n'
        'from launch.actions import IncludeLaunchDescription\n'
        'from launch.launch_description_sources import PythonLaunchDescriptionSource\n'
        'service = LaunchService()\n'
        'service.include_launch_description(LaunchDescription([IncludeLaunchDescription(\n'
        f'    PythonLaunchDescriptionSource({str(ROOT / "launch" / "rig.launch.py")!r}),\n'
        '    launch_arguments={"duration_s": "5.0", "real_time_factor": "0.0",\n'
        '                      "camera": "false", "namespace": "rigL"}.items())]))\n'
        'sys.exit(service.run())\n')
    result = subprocess.run([sys.executable, '-c', script], cwd=tmp_path,
                            env=procs.env(DOMAIN), capture_output=True, text=True,
                            timeout=300, check=False)
    output = result.stdout + result.stderr
    assert result.returncode == 0, output[-3000:]
    assert 'finished after 5.00 s of simulated time' in output
    assert 'robot_sim finished' in output or 'shutting down launched system' in output
    for name in ('magnet_driver', 'syringe_pump', 'recorder'):  # ended with the launch
        assert f'[{name}-' in output and 'process has finished cleanly' in output
    logs = list((tmp_path / 'runs').glob('*.mcap'))
    assert len(logs) == 1
    from clot_ros.log.reader import LogReader
    recorded = {t['topic'] for t in LogReader(logs[0]).scan()['topics']}
    assert '/rigL/robot/pose' in recorded
