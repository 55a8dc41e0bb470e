"""The run's rig file: one :class:`RigConfig` per run, named by the ``rig_config`` parameter.

Every node whose behaviour depends on the rig model (magnet_driver, robot_sim, virtual_camera,
the recorder's metadata) declares ``rig_config`` (read-only) and takes its model and its
config-derived parameter defaults (``magnet_distance_m``) from that file alone, never from the
shipped ``config/rig.yaml`` behind the user's back. sim_node loads the file once
(:func:`load_run_rig`, ``extends`` overlays resolved) and hands the same :class:`RunRig` to
each of its nodes; a standalone node loads the file its own ``rig_config`` names.
"""

from dataclasses import dataclass
from typing import Any

from rclpy.node import Node
from rclpy.parameter import Parameter

from clot_ros.physics.config import RigConfig, load_rig_config
from clot_ros.ros import rclpy_internals
from clot_ros.ros.parameters import ParameterError, ParamSpec, param_specs
from clot_ros.schema import as_mapping, setting

RIG_CONFIG = 'rig_config'


@dataclass(frozen=True, kw_only=True)
class RigFileParameters:
    """``rig_config``: declared by every node that reads the rig model."""

    rig_config: str = setting(
        'Path of the rig model file (it may extend another: top-level extends); empty = '
        'config/rig.yaml of the package. sim_node loads it once for all its nodes.',
        default='', read_only=True)


@dataclass(frozen=True)
class RunRig:
    """The rig model of one run and the file it came from ('' = the shipped rig.yaml)."""

    path: str
    config: RigConfig

    def defaults(self) -> dict[str, Any]:
        """Return the node parameter defaults that come from the rig file."""
        return {'magnet_distance_m': self.config.magnets.distance_m}

    def specs(self) -> list[ParamSpec]:
        """Return the ``rig_config`` parameter (declared with the node's others)."""
        return param_specs(RigFileParameters, {RIG_CONFIG: self.path})

    def mapping(self) -> dict[str, Any]:
        """Return the resolved model (overlays merged) as plain data, for a log's metadata."""
        return as_mapping(self.config)


def load_run_rig(path: str) -> RunRig:
    """Load the rig file ``path`` ('' = the shipped one); a bad file is a one-line ConfigError."""
    return RunRig(path, load_rig_config(path or None))


def run_rig(node: Node, rig: RunRig | None) -> RunRig:
    """Return the run's rig for ``node``, before its parameters are declared.

    ``rig`` (sim_node's, loaded once) is used as given, and the node's ``rig_config`` will
    read its path; a different path addressed to this node alone is refused (one rig file per
    run, :class:`ParameterError`). Without ``rig`` the node loads the file its start-up
    ``rig_config`` names. The node declares ``rig_config`` with its other parameters
    (:meth:`RunRig.specs`).
    """
    override = rclpy_internals.parameter_overrides(node).get(RIG_CONFIG)
    path = '' if override is None else override.value
    if not isinstance(path, str):
        raise ParameterError(f'{node.get_name()}: invalid parameter: rig_config: expected a '
                             f'file path, got {path!r}')
    if rig is None:
        return load_run_rig(path)
    if path not in ('', rig.path):
        raise ParameterError(
            f'{node.get_name()}: rig_config {path!r}: every node of sim_node runs on '
            f"sim_node's rig file ({rig.path or 'config/rig.yaml'})")
    rclpy_internals.set_parameter_override(
        node, Parameter(RIG_CONFIG, Parameter.Type.STRING, rig.path))
    return rig
