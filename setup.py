"""ament_python package definition for clot_ros."""

from glob import glob

from setuptools import find_packages, setup

PACKAGE_NAME = 'clot_ros'

# One console script per executable of ../shared/INTERFACE.md; colcon installs them in
# lib/clot_ros/ (setup.cfg) so that `ros2 run clot_ros <name>` finds them.
NODE_EXECUTABLES = {
    'sim_node': 'clot_ros.nodes.sim_node:main',
    'magnet_driver': 'clot_ros.nodes.magnet_driver_node:main',
    'syringe_pump': 'clot_ros.nodes.syringe_pump_node:main',
    'robot_sim': 'clot_ros.nodes.robot_sim_node:main',
    'virtual_camera': 'clot_ros.nodes.virtual_camera_node:main',
    'recorder': 'clot_ros.nodes.recorder_node:main',
    'replay': 'clot_ros.nodes.replay_node:main',
    'foxglove_bridge': 'clot_ros.nodes.foxglove_bridge_node:main',
    'protocol': 'clot_ros.nodes.protocol_node:main',
    'rate_controller': 'clot_ros.nodes.rate_controller_node:main',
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
        'console_scripts': [f'{name} = {target}' for name, target in NODE_EXECUTABLES.items()]
        + ['clot-ros = clot_ros.cli:main'],
    },
)
