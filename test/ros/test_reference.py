"""docs/parameters.md is generated from the nodes' declarations and names every parameter."""

from dataclasses import fields
from pathlib import Path

from clot_ros.camera.config import CameraConfig, EstimatorConfig, VirtualCameraParameters
from clot_ros.rig import parameters
from clot_ros.ros import reference

PAGE = Path(__file__).resolve().parents[2] / 'docs' / 'parameters.md'


def test_docs_parameters_md_is_generated_from_the_declarations():
    assert PAGE.read_text() == reference.reference_markdown(), (
        'docs/parameters.md differs from the declarations: '
        'python -m clot_ros.ros.reference > docs/parameters.md')


def test_every_declared_parameter_is_in_the_reference():
    specs = reference.node_specs()
    named = {spec.name for node in specs.values() for spec in node}
    schemas = [getattr(parameters, name) for name in dir(parameters)
               if name.endswith('Parameters') and isinstance(getattr(parameters, name), type)]
    for schema in schemas + [CameraConfig, EstimatorConfig, VirtualCameraParameters]:
        for field in fields(schema):
            if field.name != 'robot':  # the camera's robot comes from the rig file
                assert field.name in named, f'{schema.__name__}.{field.name}'
