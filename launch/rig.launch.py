"""The rig as separate processes (needs a full ROS 2 Jazzy install: ros2 launch).

    ros2 launch clot_ros rig.launch.py
    ros2 launch clot_ros rig.launch.py real_time_factor:=0.0 duration_s:=120.0 camera:=false
    ros2 launch clot_ros rig.launch.py namespace:=rigA    # every rig topic under /rigA
    ros2 launch clot_ros rig.launch.py rig_config:=my_rig.yaml  # one rig file, every node
    ros2 launch clot_ros rig.launch.py params_file:=my_params.yaml seed:=7 foxglove_port:=8765

Starts magnet_driver, syringe_pump, robot_sim, virtual_camera, recorder and rate_controller
(idle unless control_mode:=seek|track) — the nodes that sim_node runs in one process — with
the default parameters of config/params.yaml (keys /**/<node>: any namespace), and with
``protocol:=FILE`` the protocol node (it begins at the first /clock), with ``foxglove_port:=N``
the Foxglove bridge. robot_sim owns /clock; every other node runs on simulated time.
A parameter argument (real_time_factor, duration_s, seed, frequency_hz, control_mode,
rig_config, foxglove_port) reaches its node only when given, after the params file: a value in
``params_file:=`` holds unless the command line names it too (clot_ros.ros.launch_plan).
robot_sim waits (``wait_for``) until the other nodes run and are matched before its clock
starts, and when it finishes (``duration_s``) or exits, the whole launch shuts down. One rig per
ROS_DOMAIN_ID: /clock is domain-wide, and robot_sim refuses to start next to another one.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument, OpaqueFunction, RegisterEventHandler, Shutdown
from launch.event_handlers import OnProcessExit
from launch.launch_context import LaunchContext
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from clot_ros.ros.launch_plan import (
    CLOCK_NODE,
    NOT_GIVEN,
    PARAMETER_ARGUMENTS,
    PARAMETER_DESCRIPTIONS,
    SWITCHES,
    rig_plan,
)
from launch import LaunchDescription

OTHER_ARGUMENTS = ('params_file', 'namespace', 'protocol')


def rig_nodes(context: LaunchContext) -> list:
    """Return the rig's nodes for the given arguments, and the launch's end with robot_sim."""
    names = (*PARAMETER_ARGUMENTS, *SWITCHES, *OTHER_ARGUMENTS)
    arguments = {name: LaunchConfiguration(name).perform(context) for name in names}
    actions: list = []
    for launched in rig_plan(arguments):
        parameters: list = [arguments['params_file']]
        if launched.sim_time:
            parameters.append({'use_sim_time': True})
        if launched.parameters:
            parameters.append(launched.parameters)
        node = Node(package='clot_ros', executable=launched.name, name=launched.name,
                    namespace=arguments['namespace'], output='screen', parameters=parameters)
        actions.append(node)
        if launched.name == CLOCK_NODE:
            # robot_sim finished (duration_s), refused to start or failed: end the launch.
            actions.append(RegisterEventHandler(OnProcessExit(
                target_action=node, on_exit=[Shutdown(reason='robot_sim finished')])))
    return actions


def generate_launch_description() -> LaunchDescription:
    share = get_package_share_directory('clot_ros')
    arguments = [
        DeclareLaunchArgument('params_file',
                              default_value=os.path.join(share, 'config', 'params.yaml'),
                              description='node parameters, keyed by node name'),
        DeclareLaunchArgument('namespace', default_value='',
                              description='namespace of every node and rig topic (one rig '
                                          'per ROS_DOMAIN_ID all the same: /clock is global)'),
        DeclareLaunchArgument('protocol', default_value='',
                              description='protocol file to run (config/protocols/); '
                                          'empty = none'),
    ]
    arguments += [DeclareLaunchArgument(name, default_value=default, description=text)
                  for name, (default, text) in SWITCHES.items()]
    arguments += [DeclareLaunchArgument(
        name, default_value=NOT_GIVEN,
        description=f"{PARAMETER_DESCRIPTIONS[name]}; not given: the params file's value")
        for name in PARAMETER_ARGUMENTS]
    return LaunchDescription([*arguments, OpaqueFunction(function=rig_nodes)])
