"""The nodes' parameters are declared once (clot_ros.rig.parameters); the files agree with it.

config/params.yaml, launch/rig.launch.py and docs/parameters.md repeat some defaults and names for
their readers; these tests fail when one of them drifts from the declaration.
"""

from dataclasses import fields
from pathlib import Path

import yaml

from clot_ros.camera.config import CameraConfig, EstimatorConfig, VirtualCameraParameters
from clot_ros.physics.config import load_rig_config
from clot_ros.rig import parameters
from clot_ros.ros import launch_plan
from clot_ros.ros.rig_file import load_run_rig
from clot_ros.schema import setting_of

ROOT = Path(__file__).resolve().parents[2]
NODES = {
    'magnet_driver': parameters.MagnetDriverParameters,
    'syringe_pump': parameters.SyringePumpParameters,
    'robot_sim': parameters.RobotSimParameters,
    'virtual_camera': VirtualCameraParameters,
    'recorder': parameters.RecorderParameters,
    'replay': parameters.ReplayParameters,
    'foxglove_bridge': parameters.FoxgloveBridgeParameters,
    'protocol': parameters.ProtocolParameters,
    'rate_controller': parameters.RateControllerParameters,
}


def _default(schema: type, name: str):
    field = next(f for f in fields(schema) if f.name == name)
    return field.default


def test_params_yaml_gives_the_declared_defaults():
    raw = yaml.safe_load((ROOT / 'config' / 'params.yaml').read_text())
    assert raw, 'config/params.yaml is empty'
    for key, section in raw.items():
        node = key.split('/')[-1]  # /**/<node>: any namespace
        assert node in NODES, f'params.yaml: unknown node {key}'
        for name, value in section['ros__parameters'].items():
            schema = NODES[node]
            assert name in {f.name for f in fields(schema)}, f'{key}: unknown {name}'
            assert value == _default(schema, name), f'{key}: {name} = {value!r}'


def test_launch_arguments_name_declared_parameters_and_default_to_the_params_file():
    """Each parameter argument of rig.launch.py names a parameter of the nodes it sets.

    And it has no default of its own: not given, the params file's value (or the node's) holds.
    """
    declared = {node: {f.name for f in fields(schema)} for node, schema in NODES.items()}
    declared['virtual_camera'] |= {f.name for f in fields(CameraConfig)}
    for node in ('magnet_driver', 'robot_sim', 'virtual_camera', 'recorder'):
        declared[node].add('rig_config')  # clot_ros.ros.rig_file
    for argument, nodes in launch_plan.PARAMETER_ARGUMENTS.items():
        for node in nodes:
            assert argument in declared[node], f'{argument}: not a parameter of {node}'
    source = (ROOT / 'launch' / 'rig.launch.py').read_text()
    assert 'default_value=NOT_GIVEN' in source and launch_plan.NOT_GIVEN == ''


def test_every_parameter_is_in_the_parameter_reference():
    reference = (ROOT / 'docs' / 'parameters.md').read_text()  # generated: test_reference.py
    for schema in list(NODES.values()) + [CameraConfig, EstimatorConfig]:
        for field in fields(schema):
            if field.name != 'robot':
                assert f'`{field.name}`' in reference, f'docs/parameters.md lacks {field.name}'


def test_every_parameter_has_a_description():
    for schema in list(NODES.values()) + [CameraConfig, EstimatorConfig]:
        for field in fields(schema):
            assert setting_of(field).description, f'{schema.__name__}.{field.name}'


def test_magnet_distance_default_is_the_calibrated_distance():
    rig = load_run_rig('')
    assert rig.defaults()['magnet_distance_m'] == load_rig_config().magnets.distance_m
