"""What ``launch/rig.launch.py`` starts and passes to each node, as plain functions (no launch).

launch_ros applies a node's parameter sources in order, the last one winning. The params file
(``params_file:=``) comes first; a launch argument comes after it only when it was given on the
command line: the rig's parameter arguments default to :data:`NOT_GIVEN`, so a value in the
params file is never replaced by a launch argument's default (the node's own default applies
when neither gives one). The launch file only evaluates the arguments and turns
:func:`rig_plan`'s answer into ``launch_ros`` Node actions; the decisions are tested here
without ``launch`` (not on PyPI).
"""

from collections.abc import Mapping
from dataclasses import dataclass, field

import yaml

NOT_GIVEN = ''  # a parameter argument's default: the params file's value (or the node's) holds

# Launch argument -> the nodes whose parameter of the same name it sets when given.
PARAMETER_ARGUMENTS: dict[str, tuple[str, ...]] = {
    'real_time_factor': ('robot_sim',),
    'duration_s': ('robot_sim',),
    'seed': ('robot_sim', 'virtual_camera'),  # as sim_node's -p seed:=N
    'frequency_hz': ('magnet_driver',),
    'control_mode': ('rate_controller',),
    'rig_config': ('magnet_driver', 'robot_sim', 'virtual_camera', 'recorder'),
    'foxglove_port': ('foxglove_bridge',),
}
PARAMETER_DESCRIPTIONS = {
    'real_time_factor': 'robot_sim: simulated seconds per wall second, 0 = as fast as possible',
    'duration_s': 'robot_sim: simulated seconds to run, 0 = until stopped',
    'seed': "robot_sim's and the camera's seed (re-simulation)",
    'frequency_hz': 'magnet_driver: set point (Hz)',
    'control_mode': 'rate_controller: off, seek or track',
    'rig_config': 'rig model file for every node that reads it (may extend another)',
    'foxglove_port': 'start the Foxglove bridge on this port (0: a free one, logged)',
}
# Start switches: argument -> (default, description).
SWITCHES = {
    'camera': ('true', 'start the virtual camera'),
    'record': ('true', 'start the MCAP recorder'),
}
# The rig's nodes in start order; robot_sim (the clock) waits for the others but the bridge.
ALWAYS = ('magnet_driver', 'syringe_pump', 'rate_controller')
CLOCK_NODE = 'robot_sim'
VIEWERS = ('foxglove_bridge',)  # robot_sim does not wait for them


@dataclass(frozen=True)
class LaunchedNode:
    """One node the launch starts: executable (= node name) and parameters after the file."""

    name: str
    parameters: dict[str, object] = field(default_factory=dict)
    sim_time: bool = True  # every node but robot_sim runs on robot_sim's /clock


def flag(name: str, value: str) -> bool:
    """Return a switch's value as launch's IfCondition reads it; ValueError otherwise."""
    word = value.strip().lower()
    if word in ('true', '1'):
        return True
    if word in ('false', '0'):
        return False
    raise ValueError(f'launch argument {name}:={value!r}: expected true or false')


def parameter_value(text: str) -> object:
    """Return a launch argument's text as the parameter value it means (YAML, as ``-p``).

    What launch_ros does with a substitution's text (``yaml.safe_load``): ``5.0`` a double,
    ``7`` an integer, ``seek`` a string. A plain string given to launch_ros stays a string
    (``duration_s`` would be refused: "must be a number, got '5.0'").
    """
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError:
        return text
    return value if isinstance(value, (bool, int, float, str)) else text


def overrides(node: str, arguments: Mapping[str, str]) -> dict[str, object]:
    """Return the parameters of ``node`` that given launch arguments set (typed values)."""
    return {name: parameter_value(value) for name, value in arguments.items()
            if value != NOT_GIVEN and node in PARAMETER_ARGUMENTS.get(name, ())}


def rig_plan(arguments: Mapping[str, str]) -> list[LaunchedNode]:
    """Return the nodes to start for the evaluated launch ``arguments``, robot_sim last.

    ``arguments`` holds every launch argument's string value (:data:`NOT_GIVEN` where a
    parameter argument was not given).
    """
    names = list(ALWAYS)
    for switch, node in (('camera', 'virtual_camera'), ('record', 'recorder')):
        if flag(switch, arguments.get(switch, SWITCHES[switch][0])):
            names.append(node)
    protocol = arguments.get('protocol', '')
    if protocol:
        names.append('protocol')
    if arguments.get('foxglove_port', NOT_GIVEN) != NOT_GIVEN:
        names.append('foxglove_bridge')
    plan = []
    for name in names:
        parameters: dict[str, object] = dict(overrides(name, arguments))
        if name == 'protocol':
            parameters['protocol'] = protocol
        plan.append(LaunchedNode(name, parameters))
    robot_parameters: dict[str, object] = dict(overrides(CLOCK_NODE, arguments))
    robot_parameters['wait_for'] = [n for n in names if n not in VIEWERS]
    plan.append(LaunchedNode(CLOCK_NODE, robot_parameters, sim_time=False))
    return plan
