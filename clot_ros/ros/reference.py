"""docs/parameters.md, generated from the declarations: every node's parameters in one page.

``python -m clot_ros.ros.reference > docs/parameters.md`` writes it; ``test/ros/
test_reference.py`` fails when the page and the declarations differ. Each node's parameters
are the settings dataclasses it declares (:func:`clot_ros.ros.parameters.param_specs`), with
the defaults a node of the shipped rig gets (config/rig.yaml, config/camera.yaml).
"""

from collections.abc import Callable
import typing
from typing import Any

from clot_ros.camera.config import (
    CameraConfig,
    EstimatorConfig,
    VirtualCameraParameters,
    load_camera_config,
)
from clot_ros.rig import parameters as p
from clot_ros.ros.parameters import ParamSpec, param_specs
from clot_ros.ros.rig_file import load_run_rig
from clot_ros.schema import as_mapping


def node_specs() -> dict[str, list[ParamSpec]]:
    """Return node name -> its declared parameters, as a node of the shipped rig has them."""
    rig = load_run_rig('')
    camera, estimator = load_camera_config()
    camera_defaults = as_mapping(camera)
    specs: dict[str, Callable[[], list[ParamSpec]]] = {
        'sim_node': lambda: param_specs(p.SimNodeParameters) + rig.specs(),
        'magnet_driver': lambda: (param_specs(p.MagnetDriverParameters, rig.defaults())
                                  + rig.specs()),
        'syringe_pump': lambda: param_specs(p.SyringePumpParameters),
        'robot_sim': lambda: param_specs(p.RobotSimParameters, rig.defaults()) + rig.specs(),
        'virtual_camera': lambda: (param_specs(CameraConfig, camera_defaults, exclude=('robot',))
                                   + param_specs(EstimatorConfig, as_mapping(estimator))
                                   + param_specs(VirtualCameraParameters) + rig.specs()),
        'recorder': lambda: param_specs(p.RecorderParameters, {'topics': ['(every rig topic)']})
        + rig.specs(),
        'replay': lambda: param_specs(p.ReplayParameters),
        'foxglove_bridge': lambda: param_specs(p.FoxgloveBridgeParameters),
        'protocol': lambda: param_specs(p.ProtocolParameters),
        'rate_controller': lambda: param_specs(p.RateControllerParameters),
    }
    return {node: make() for node, make in specs.items()}


def _type(hint: Any) -> str:
    if typing.get_origin(hint) in (list, tuple):
        return 'array'
    return {float: 'double', int: 'integer', bool: 'bool', str: 'string'}.get(hint, str(hint))


def _cell(text: str) -> str:
    return text.replace('|', '\\|').replace('\n', ' ')


def _value(value: Any) -> str:
    if isinstance(value, bool):
        return f'`{str(value).lower()}`'
    if isinstance(value, float):
        return f'{value:g}'
    if isinstance(value, str):
        return f'`{value}`' if value else "`''`"
    return f'`{value}`'


def reference_markdown() -> str:
    """Return docs/parameters.md."""
    lines = ['# Node parameters', '',
             "Generated from the declarations (`clot_ros/rig/parameters.py`, the camera's",
             '`VirtualCameraParameters`, `CameraConfig`, `EstimatorConfig`,',
             '`clot_ros/ros/rig_file.py`) by',
             '`python -m clot_ros.ros.reference > docs/parameters.md`;',
             '`test/ros/test_reference.py` fails when they differ. Defaults are those of the',
             'shipped rig (config/rig.yaml, config/camera.yaml); "live" parameters can be set',
             'while the node runs (`ros2 param set`), the others only at start-up. A refused',
             'value keeps the running one and gives a one-line reason.', '']
    for node, specs in node_specs().items():
        lines += [f'## {node}', '',
                  '| parameter | type | default | range | unit | live | meaning |',
                  '|---|---|---|---|---|---|---|']
        for spec in specs:
            meta = spec.setting
            if meta.choices:
                allowed = ', '.join(str(c) for c in meta.choices)
            elif meta.low is not None or meta.high is not None:
                allowed = meta.range_text()
            else:
                allowed = ''
            lines.append(f'| `{spec.name}` | {_type(spec.hint)} | {_cell(_value(spec.default))} '
                         f'| {_cell(allowed)} | {meta.unit} | {"no" if meta.read_only else "yes"} '
                         f'| {_cell(meta.description)} |')
        lines.append('')
    return '\n'.join(lines)


if __name__ == '__main__':
    print(reference_markdown(), end='')
