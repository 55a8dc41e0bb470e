"""What /rig/markers draws (clot_ros.rig.scene), as plain geometry."""

import math

import numpy as np
import pytest

from clot_ros.physics.clot_geometry import ClotShape
from clot_ros.rig.scene import FIELD_ARROW_M_PER_T, quaternion_multiply, rig_scene

SHAPE = ClotShape.cylinder(0.002, 0.006, 0.0075, 12, 24)
SHAPE_VOLUME_MM3 = SHAPE.volume_mm3()


def _rotate(q, v):
    """Rotate vector ``v`` by the unit quaternion ``q`` (x, y, z, w)."""
    x, y, z, _ = quaternion_multiply(quaternion_multiply(q, (*v, 0.0)),
                                     (-q[0], -q[1], -q[2], q[3]))
    return np.array([x, y, z])


def _scene(volume_mm3=SHAPE_VOLUME_MM3, orientation=(0.0, 0.0, 0.0, 1.0),
           field=(0.0, 5.5e-3, 0.0)):
    items = rig_scene(SHAPE, volume_mm3, (0.001, 0.0002, -0.0001), orientation, field,
                      1e-3, 1e-3)
    return {item.name: item for item in items}


def test_clot_cylinder_holds_the_clot_volume_against_its_rear_face():
    clot = _scene(volume_mm3=50.0)['clot']
    length = clot.scale_m[2]
    assert math.pi * 0.002 ** 2 * length * 1e9 == pytest.approx(50.0)
    assert clot.position_m[0] + 0.5 * length == pytest.approx(SHAPE.x_back_m)
    axis = _rotate(clot.orientation_xyzw, (0.0, 0.0, 1.0))  # a cylinder's axis is its z
    np.testing.assert_allclose(axis, [1.0, 0.0, 0.0], atol=1e-12)


def test_robot_cylinder_follows_the_robot_body_x_axis():
    # The robot turned 90 degrees about z: its body x points along catheter y.
    turn = (0.0, 0.0, math.sqrt(0.5), math.sqrt(0.5))
    robot = _scene(orientation=turn)['robot']
    np.testing.assert_allclose(_rotate(robot.orientation_xyzw, (0.0, 0.0, 1.0)),
                               [0.0, 1.0, 0.0], atol=1e-12)
    assert robot.position_m == (0.001, 0.0002, -0.0001)


def test_field_arrow_starts_at_the_robot_and_scales_with_the_field():
    start, end = _scene(field=(0.0, 5.5e-3, 0.0))['field'].points_m
    assert start == (0.001, 0.0002, -0.0001)
    assert np.subtract(end, start) == pytest.approx((0.0, FIELD_ARROW_M_PER_T * 5.5e-3, 0.0))


def test_empty_clot_is_still_drawn():
    assert _scene(volume_mm3=0.0)['clot'].scale_m[2] > 0.0


def test_robot_tail_is_the_helix_posed_with_the_robot():
    """The whole robot is drawn: the helix's centre line moves and turns with the head."""
    from clot_ros.physics.config import load_rig_config
    from clot_ros.physics.model import helix

    tail = helix(load_rig_config())
    body = tail.point(np.linspace(0.0, 2 * math.pi * tail.turns, 50))
    turn = (0.0, 0.0, math.sqrt(0.5), math.sqrt(0.5))  # body x -> catheter y
    position = (0.001, 0.0002, -0.0001)
    items = {item.name: item for item in rig_scene(SHAPE, SHAPE_VOLUME_MM3, position, turn,
                                                   (0.0, 5.5e-3, 0.0), 1e-3, 1e-3, body,
                                                   2e-4)}
    strip = items['robot_tail']
    assert strip.kind == 'line_strip' and strip.scale_m[0] == 2e-4
    points = np.array(strip.points_m)
    for drawn, own in zip(points, body):
        np.testing.assert_allclose(drawn, np.add(position, _rotate(turn, own)), atol=1e-12)
    # The tail extends along catheter y (the turned body x), from the head's rear face.
    assert points[:, 1].min() - position[1] == pytest.approx(tail.start_x_m, abs=1e-9)
    assert np.ptp(points[:, 1]) == pytest.approx(tail.axial_length_m, rel=1e-6)
    assert 'robot' in items  # and the head
