"""config/params.yaml and launch/rig.launch.py (its plan: clot_ros.ros.launch_plan) agree."""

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
from clot_ros.ros.launch_plan import NOT_GIVEN, PARAMETER_ARGUMENTS, SWITCHES, rig_plan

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


def _plan(**given):
    """rig_plan for launch arguments as ros2 launch evaluates them (defaults where not given)."""
    arguments = dict.fromkeys(PARAMETER_ARGUMENTS, NOT_GIVEN)
    arguments.update({name: default for name, (default, _) in SWITCHES.items()})
    arguments.update(params_file='params.yaml', namespace='', protocol='')
    arguments.update(given)
    return {launched.name: launched for launched in rig_plan(arguments)}


def test_launch_plan_starts_the_rig_executables():
    everything = _plan(protocol='p.yaml', foxglove_port='0')
    assert set(everything) == {'magnet_driver', 'syringe_pump', 'robot_sim', 'virtual_camera',
                               'recorder', 'protocol', 'rate_controller', 'foxglove_bridge'}
    setup = ast.parse((ROOT / 'setup.py').read_text())
    table = next(n.value for n in ast.walk(setup) if isinstance(n, ast.Assign)
                 and getattr(n.targets[0], 'id', '') == 'NODE_EXECUTABLES')
    modules = ast.literal_eval(table)
    for executable in everything:
        assert importlib.util.find_spec(f'clot_ros.nodes.{modules[executable]}'), executable
    assert set(_plan(camera='false', record='False')) == {
        'magnet_driver', 'syringe_pump', 'robot_sim', 'rate_controller'}
    with pytest.raises(ValueError, match='camera'):
        _plan(camera='maybe')


def test_launch_plan_robot_sim_waits_for_the_others_but_the_bridge():
    plan = _plan(protocol='p.yaml', foxglove_port='8765')
    assert list(plan)[-1] == 'robot_sim'
    assert plan['robot_sim'].parameters['wait_for'] == [
        'magnet_driver', 'syringe_pump', 'rate_controller', 'virtual_camera', 'recorder',
        'protocol']
    assert not plan['robot_sim'].sim_time
    assert all(launched.sim_time for name, launched in plan.items() if name != 'robot_sim')
    assert plan['protocol'].parameters == {'protocol': 'p.yaml'}
    assert plan['foxglove_bridge'].parameters == {'foxglove_port': 8765}


def test_launch_plan_passes_only_the_arguments_given():
    """Finding 1 of issue 23: an argument not given leaves the params file's value."""
    plan = _plan()
    assert {name: launched.parameters for name, launched in plan.items()
            if name != 'robot_sim'} == {name: {} for name in plan if name != 'robot_sim'}
    assert plan['robot_sim'].parameters == {'wait_for': [
        'magnet_driver', 'syringe_pump', 'rate_controller', 'virtual_camera', 'recorder']}
    # Typed as launch_ros types a substitution's text (YAML): a plain string would stay one.
    plan = _plan(seed='7', frequency_hz='40', rig_config='my_rig.yaml', control_mode='seek',
                 real_time_factor='0', duration_s='10.5')
    assert plan['robot_sim'].parameters == {
        'real_time_factor': 0, 'duration_s': 10.5, 'seed': 7, 'rig_config': 'my_rig.yaml',
        'wait_for': ['magnet_driver', 'syringe_pump', 'rate_controller', 'virtual_camera',
                     'recorder']}
    assert plan['virtual_camera'].parameters == {'seed': 7, 'rig_config': 'my_rig.yaml'}
    assert plan['magnet_driver'].parameters == {'frequency_hz': 40,
                                                'rig_config': 'my_rig.yaml'}
    assert plan['recorder'].parameters == {'rig_config': 'my_rig.yaml'}
    assert plan['rate_controller'].parameters == {'control_mode': 'seek'}
    assert plan['syringe_pump'].parameters == {}


def test_launch_file_declares_every_argument_and_uses_the_plan():
    """The launch file as code (a pip-only machine has no launch package to run it)."""
    source = (ROOT / 'launch' / 'rig.launch.py').read_text()
    tree = ast.parse(source)
    assert 'rig_plan(arguments)' in source
    assert 'LaunchConfigurationNotEquals' not in source  # deprecated in Jazzy: a warning
    (handler,) = _calls(tree, 'OnProcessExit')
    (shutdown,) = _calls(handler, 'Shutdown')
    (node,) = _calls(tree, 'Node')
    keywords = {kw.arg: ast.unparse(kw.value) for kw in node.keywords}
    assert keywords['namespace'] == "arguments['namespace']"
    assert keywords['parameters'] == 'parameters'
    # params_file first, the given arguments after it (launch_ros: the last source wins).
    assert "parameters: list = [arguments['params_file']]" in source


def _calls(tree, name):
    return [node for node in ast.walk(tree) if isinstance(node, ast.Call)
            and getattr(node.func, 'id', getattr(node.func, 'attr', '')) == name]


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
