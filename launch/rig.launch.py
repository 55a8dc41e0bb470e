"""The rig as separate processes (needs a full ROS 2 Jazzy install: ros2 launch).

    ros2 launch clot_ros rig.launch.py
    ros2 launch clot_ros rig.launch.py real_time_factor:=0.0 duration_s:=120.0 camera:=false

Starts magnet_driver, syringe_pump, robot_sim, virtual_camera, recorder and rate_controller
(idle unless control_mode:=seek|track) — the nodes that sim_node runs in one process — with
the default parameters of config/params.yaml (keyed by node name). robot_sim owns /clock;
every other node runs on simulated time.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from launch import LaunchDescription


def generate_launch_description() -> LaunchDescription:
    share = get_package_share_directory('clot_ros')
    params_file = LaunchConfiguration('params_file')
    sim_time = {'use_sim_time': True}
    arguments = [
        DeclareLaunchArgument('params_file',
                              default_value=os.path.join(share, 'config', 'params.yaml'),
                              description='node parameters, keyed by node name'),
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
        DeclareLaunchArgument('control_mode', default_value='off',
                              description='rate_controller: off, seek or track'),
    ]
    nodes = [
        Node(package='clot_ros', executable='magnet_driver', name='magnet_driver',
             output='screen', parameters=[params_file, sim_time,
                                          {'frequency_hz': LaunchConfiguration('frequency_hz')}]),
        Node(package='clot_ros', executable='syringe_pump', name='syringe_pump',
             output='screen', parameters=[params_file, sim_time]),
        Node(package='clot_ros', executable='robot_sim', name='robot_sim', output='screen',
             parameters=[params_file, {
                 'real_time_factor': LaunchConfiguration('real_time_factor'),
                 'duration_s': LaunchConfiguration('duration_s')}]),
        Node(package='clot_ros', executable='virtual_camera', name='virtual_camera',
             output='screen', parameters=[params_file, sim_time],
             condition=IfCondition(LaunchConfiguration('camera'))),
        Node(package='clot_ros', executable='recorder', name='recorder', output='screen',
             parameters=[params_file, sim_time],
             condition=IfCondition(LaunchConfiguration('record'))),
        Node(package='clot_ros', executable='rate_controller', name='rate_controller',
             output='screen', parameters=[params_file, sim_time, {
                 'control_mode': LaunchConfiguration('control_mode')}]),
    ]
    return LaunchDescription(arguments + nodes)
