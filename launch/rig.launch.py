"""The rig as separate processes (needs a full ROS 2 Jazzy install: ros2 launch).

    ros2 launch clot_ros rig.launch.py
    ros2 launch clot_ros rig.launch.py real_time_factor:=0.0 duration_s:=120.0 camera:=false
    ros2 launch clot_ros rig.launch.py namespace:=rigA    # every rig topic under /rigA
    ros2 launch clot_ros rig.launch.py rig_config:=my_rig.yaml  # one rig file, every node

Starts magnet_driver, syringe_pump, robot_sim, virtual_camera, recorder and rate_controller
(idle unless control_mode:=seek|track) — the nodes that sim_node runs in one process — with
the default parameters of config/params.yaml (keys /**/<node>: any namespace), and with
``protocol:=FILE`` the protocol node (it begins at the first /clock). robot_sim owns /clock;
every other node runs on simulated time.
robot_sim waits (``wait_for``) until the other nodes run and are matched before its clock
starts, and when it finishes (``duration_s``) or exits, the whole launch shuts down. One rig per
ROS_DOMAIN_ID: /clock is domain-wide, and robot_sim refuses to start next to another one.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument, OpaqueFunction, RegisterEventHandler, Shutdown
from launch.conditions import IfCondition, LaunchConfigurationNotEquals
from launch.event_handlers import OnProcessExit
from launch.launch_context import LaunchContext
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from launch import LaunchDescription

# robot_sim's peers: (node, launch argument that starts it, or None: always started).
PEERS = (('magnet_driver', None), ('syringe_pump', None), ('virtual_camera', 'camera'),
         ('recorder', 'record'), ('rate_controller', None))


def robot_sim_and_shutdown(context: LaunchContext) -> list:
    """robot_sim waiting for the peers this launch starts, and the launch's end with it."""
    wait_for = [name for name, argument in PEERS
                if argument is None or IfCondition(LaunchConfiguration(argument)).evaluate(
                    context)]
    if LaunchConfiguration('protocol').perform(context):
        wait_for.append('protocol')
    robot_sim = Node(
        package='clot_ros', executable='robot_sim', name='robot_sim', output='screen',
        namespace=LaunchConfiguration('namespace'),
        parameters=[LaunchConfiguration('params_file'), {
            'real_time_factor': LaunchConfiguration('real_time_factor'),
            'duration_s': LaunchConfiguration('duration_s'),
            'rig_config': LaunchConfiguration('rig_config'),
            'wait_for': wait_for}])
    # robot_sim finished (duration_s), refused to start or failed: end the whole launch.
    shutdown = RegisterEventHandler(OnProcessExit(
        target_action=robot_sim,
        on_exit=[Shutdown(reason='robot_sim finished')]))
    return [robot_sim, shutdown]


def generate_launch_description() -> LaunchDescription:
    share = get_package_share_directory('clot_ros')
    params_file = LaunchConfiguration('params_file')
    namespace = LaunchConfiguration('namespace')
    sim_time = {'use_sim_time': True}
    rig = {'rig_config': LaunchConfiguration('rig_config')}  # one rig file for every node
    arguments = [
        DeclareLaunchArgument('params_file',
                              default_value=os.path.join(share, 'config', 'params.yaml'),
                              description='node parameters, keyed by node name'),
        DeclareLaunchArgument('namespace', default_value='',
                              description='namespace of every node and rig topic (one rig '
                                          'per ROS_DOMAIN_ID all the same: /clock is global)'),
        DeclareLaunchArgument('rig_config', default_value='',
                              description='rig model file (may extend another); empty = '
                                          "the package's config/rig.yaml"),
        DeclareLaunchArgument('real_time_factor', default_value='1.0',
                              description='robot_sim: 0 = as fast as possible'),
        DeclareLaunchArgument('duration_s', default_value='0.0',
                              description='robot_sim: simulated seconds, 0 = until stopped'),
        DeclareLaunchArgument('frequency_hz', default_value='35.0',
                              description='magnet_driver: set point (Hz)'),
        DeclareLaunchArgument('camera', default_value='true',
                              description='start the virtual camera'),
        DeclareLaunchArgument('record', default_value='true',
                              description='start the MCAP recorder'),
        DeclareLaunchArgument('protocol', default_value='',
                              description='protocol file to run (config/protocols/); '
                                          'empty = none'),
        DeclareLaunchArgument('control_mode', default_value='off',
                              description='rate_controller: off, seek or track'),
    ]
    nodes = [
        Node(package='clot_ros', executable='magnet_driver', name='magnet_driver',
             namespace=namespace, output='screen',
             parameters=[params_file, sim_time, rig,
                         {'frequency_hz': LaunchConfiguration('frequency_hz')}]),
        Node(package='clot_ros', executable='syringe_pump', name='syringe_pump',
             namespace=namespace, output='screen', parameters=[params_file, sim_time]),
        Node(package='clot_ros', executable='virtual_camera', name='virtual_camera',
             namespace=namespace, output='screen', parameters=[params_file, sim_time, rig],
             condition=IfCondition(LaunchConfiguration('camera'))),
        Node(package='clot_ros', executable='recorder', name='recorder', namespace=namespace,
             output='screen', parameters=[params_file, sim_time, rig],
             condition=IfCondition(LaunchConfiguration('record'))),
        Node(package='clot_ros', executable='protocol', name='protocol',
             namespace=namespace, output='screen',
             parameters=[sim_time, {'protocol': LaunchConfiguration('protocol')}],
             condition=LaunchConfigurationNotEquals('protocol', '')),
        Node(package='clot_ros', executable='rate_controller', name='rate_controller',
             namespace=namespace, output='screen',
             parameters=[params_file, sim_time, {
                 'control_mode': LaunchConfiguration('control_mode')}]),
        OpaqueFunction(function=robot_sim_and_shutdown),
    ]
    return LaunchDescription(arguments + nodes)
