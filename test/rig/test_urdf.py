"""The rig's URDF (clot_ros.rig.urdf), read by urdf_parser_py (ROS's Python URDF parser)."""

from pathlib import Path

import pytest
from urdf_parser_py.urdf import URDF

from clot_ros.physics.config import load_rig_config
from clot_ros.rig import frames
from clot_ros.rig.urdf import rig_urdf

SHIPPED = Path(__file__).resolve().parents[2] / 'urdf' / 'clot_rig.urdf'


def test_the_shipped_urdf_is_the_one_built_from_the_shipped_config():
    assert SHIPPED.read_text() == rig_urdf(load_rig_config()), \
        'regenerate it: python -m clot_ros.rig.urdf > urdf/clot_rig.urdf'


def test_links_and_joints_match_tf_static_and_the_joint_state_names():
    config = load_rig_config()
    robot = URDF.from_xml_string(rig_urdf(config, 0.05))
    assert robot.get_root() == 'catheter'
    assert {link.name for link in robot.links} == {
        'catheter', 'robot', 'magnet_1', 'magnet_2', 'magnet_1_base', 'magnet_2_base'}
    joints = {joint.child: joint for joint in robot.joints}
    # Fixed joints: exactly robot_sim's /tf_static transforms.
    for transform in frames.magnet_base_transforms(0.05):
        joint = joints[transform.child]
        assert (joint.type, joint.parent) == ('fixed', transform.parent)
        assert tuple(joint.origin.xyz) == pytest.approx(transform.translation_m)
        assert tuple(joint.origin.rpy) == pytest.approx((0.0, 0.0, 0.0))
    # Continuous joints named as /magnets/joint_states' joints, turning about x.
    for name in frames.MAGNET_NAMES:
        joint = joints[name]
        assert (joint.name, joint.type, joint.parent) == (name, 'continuous',
                                                          frames.magnet_base_frame(name))
        assert tuple(joint.axis) == (1.0, 0.0, 0.0)
    # The robot floats: robot_state_publisher skips it, /tf (robot_sim) places it.
    assert (joints['robot'].type, joints['robot'].parent) == ('floating', 'catheter')


def test_the_drawn_magnets_and_robot_have_the_configured_sizes():
    config = load_rig_config()
    robot = URDF.from_xml_string(rig_urdf(config))
    links = {link.name: link for link in robot.links}
    halves = links['magnet_1'].visuals
    assert [v.material.name for v in halves] == ['north', 'south']
    assert sum(v.geometry.length for v in halves) == pytest.approx(config.magnets.length_m)
    assert halves[0].geometry.radius == pytest.approx(0.5 * config.magnets.diameter_m)
    assert halves[0].origin.xyz[1] > 0.0  # north at the magnet's +y: the magnetisation
    head, tail = links['robot'].visuals
    assert head.geometry.radius == pytest.approx(0.5 * config.robot.head_diameter_m)
    tail_end = tail.origin.xyz[0] + 0.5 * tail.geometry.length
    assert tail_end == pytest.approx(0.5 * config.robot.head_length_m
                                     + config.robot.neck_length_m + config.robot.tail_length_m)
