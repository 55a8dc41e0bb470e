"""ament_python package definition for clot_ros."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE_NAME = 'clot_ros'

# One console script per executable of ../shared/INTERFACE.md (name: module of clot_ros.nodes);
# colcon installs them in lib/clot_ros/ (setup.cfg) so that `ros2 run clot_ros <name>` finds
# them. Each goes through clot_ros.ros.entry, which catches Ctrl-C before the imports.
NODE_EXECUTABLES = {
    'sim_node': 'sim_node',
    'magnet_driver': 'magnet_driver_node',
    'syringe_pump': 'syringe_pump_node',
    'robot_sim': 'robot_sim_node',
    'virtual_camera': 'virtual_camera_node',
    'recorder': 'recorder_node',
    'replay': 'replay_node',
    'foxglove_bridge': 'foxglove_bridge_node',
    'protocol': 'protocol_node',
    'rate_controller': 'rate_controller_node',
}

setup(
    name=PACKAGE_NAME,
    version='0.1.0',
    packages=find_packages(exclude=['test', 'test.*', 'bench']),
    package_data={PACKAGE_NAME: ['py.typed']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE_NAME]),
        ('share/' + PACKAGE_NAME, ['package.xml']),
        ('share/' + PACKAGE_NAME + '/config', glob('config/*.yaml') + glob('config/*.json')),
        ('share/' + PACKAGE_NAME + '/launch', glob('launch/*.launch.py')),
        ('share/' + PACKAGE_NAME + '/config/protocols', glob('config/protocols/*.yaml')),
        ('share/' + PACKAGE_NAME + '/urdf', glob('urdf/*.urdf')),
        # clot-ros on PATH in a sourced workspace: colcon's hooks put <prefix>/bin on PATH.
        ('bin', ['scripts/clot-ros']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='clot_ros maintainers',
    maintainer_email='maintainers@clot-ros.org',
    description='Simulated magnetic actuation rig for rubbing blood clots with helical robots.',
    license='Apache-2.0',
    extras_require={'test': ['pytest', 'hypothesis']},
    entry_points={
        'console_scripts': [f'{name} = clot_ros.ros.entry:{module}'
                            for name, module in NODE_EXECUTABLES.items()]
        + ['clot-ros = clot_ros.cli:entry'],
    },
)
