"""config/params.yaml and launch/rig.launch.py agree with the nodes (launch is not installed)."""

import ast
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
NODES = {'/magnet_driver': MagnetDriverNode, '/syringe_pump': SyringePumpNode,
         '/robot_sim': RobotSimNode}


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
    assert params['/recorder']['ros__parameters']['output_dir'] == 'runs'


def test_launch_file_starts_the_rig_executables():
    tree = ast.parse((ROOT / 'launch' / 'rig.launch.py').read_text())
    executables = {kw.value.value for node in ast.walk(tree) if isinstance(node, ast.Call)
                   for kw in node.keywords if kw.arg == 'executable'}
    assert executables == {'magnet_driver', 'syringe_pump', 'robot_sim', 'virtual_camera',
                           'recorder', 'rate_controller'}
    setup = (ROOT / 'setup.py').read_text()
    for executable in executables:
        assert f"'{executable}': 'clot_ros.nodes." in setup
