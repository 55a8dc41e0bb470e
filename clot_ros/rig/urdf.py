"""The rig as a URDF (``/robot_description``): catheter, the two spinning magnets, the robot.

Built from :mod:`clot_ros.rig.frames` and the rig configuration, so it cannot drift from
``/tf_static``: links ``catheter`` (the root), ``magnet_1_base``/``magnet_2_base`` (fixed joints
at (0, ±d, 0)), ``magnet_1``/``magnet_2`` (continuous joints named like the joints of
``/magnets/joint_states``, axis x: robot_state_publisher turns them from that topic) and
``robot`` (a floating joint: robot_state_publisher skips floating joints, robot_sim broadcasts
catheter → robot on ``/tf``). The magnets are drawn as their 19 mm cylinders, north half red,
south half blue, so that the turning shows; the robot as head, neck and tail cylinders along
body x. ``urdf/clot_rig.urdf`` (installed in share/clot_ros/urdf/) is this for the shipped
config/rig.yaml (``python -m clot_ros.rig.urdf > urdf/clot_rig.urdf``; a test checks that
they agree).
"""

import math
import sys
import xml.etree.ElementTree as ET

from clot_ros.physics.config import RigConfig, load_rig_config
from clot_ros.rig.frames import (
    CATHETER_FRAME,
    MAGNET_NAMES,
    ROBOT_FRAME,
    FrameTransform,
    magnet_base_frame,
    magnet_base_transforms,
)

ROBOT_NAME = 'clot_rig'
ROBOT_JOINT = 'robot_floating'
# Drawn catheter segment: from the clot's rear face + overhang back toward the magnets.
CATHETER_DRAWN_LENGTH_M = 0.03
CATHETER_OVERHANG_M = 0.005
MATERIALS = {'catheter': (0.7, 0.8, 0.9, 0.25), 'north': (0.8, 0.1, 0.1, 1.0),
             'south': (0.1, 0.2, 0.8, 1.0), 'robot': (0.3, 0.3, 0.35, 1.0)}


def _xyz(v: tuple[float, float, float]) -> str:
    return ' '.join(repr(float(c)) for c in v)


def _rpy(q: tuple[float, float, float, float]) -> str:
    """URDF roll-pitch-yaw (fixed axes x, y, z) of a quaternion (x, y, z, w)."""
    x, y, z, w = q
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return _xyz((roll, pitch, yaw))


# Cylinder axes (URDF cylinders lie along z): along x, and along y.
_ALONG_X = (0.0, 0.5 * math.pi, 0.0)
_ALONG_Y = (-0.5 * math.pi, 0.0, 0.0)


def _cylinder(link: ET.Element, centre: tuple[float, float, float],
              rpy: tuple[float, float, float], diameter_m: float, length_m: float,
              material: str) -> None:
    visual = ET.SubElement(link, 'visual')
    ET.SubElement(visual, 'origin', xyz=_xyz(centre), rpy=_xyz(rpy))
    geometry = ET.SubElement(visual, 'geometry')
    ET.SubElement(geometry, 'cylinder', radius=repr(0.5 * diameter_m), length=repr(length_m))
    ET.SubElement(visual, 'material', name=material)


def _joint(robot: ET.Element, name: str, kind: str, transform: FrameTransform) -> ET.Element:
    joint = ET.SubElement(robot, 'joint', name=name, type=kind)
    ET.SubElement(joint, 'parent', link=transform.parent)
    ET.SubElement(joint, 'child', link=transform.child)
    ET.SubElement(joint, 'origin', xyz=_xyz(transform.translation_m),
                  rpy=_rpy(transform.rotation_xyzw))
    return joint


def rig_urdf(config: RigConfig, magnet_distance_m: float | None = None) -> str:
    """Return the rig's URDF (``magnet_distance_m``: the driver's, default the config's)."""
    distance = config.magnets.distance_m if magnet_distance_m is None else magnet_distance_m
    robot = ET.Element('robot', name=ROBOT_NAME)
    for name, rgba in MATERIALS.items():
        material = ET.SubElement(robot, 'material', name=name)
        ET.SubElement(material, 'color', rgba=_xyz(rgba[:3]) + f' {rgba[3]!r}')

    catheter = ET.SubElement(robot, 'link', name=CATHETER_FRAME)
    x_back = config.clot.front_x_m + config.clot.length_m
    _cylinder(catheter, (x_back + CATHETER_OVERHANG_M - 0.5 * CATHETER_DRAWN_LENGTH_M, 0.0, 0.0),
              _ALONG_X, config.catheter.inner_diameter_m, CATHETER_DRAWN_LENGTH_M, 'catheter')

    magnets = config.magnets
    half = 0.5 * magnets.length_m
    for name, base in zip(MAGNET_NAMES, magnet_base_transforms(distance), strict=True):
        ET.SubElement(robot, 'link', name=base.child)
        _joint(robot, base.child, 'fixed', base)
        link = ET.SubElement(robot, 'link', name=name)
        # Magnetised along its cylinder axis, the magnet's own +y (frames): north half at +y.
        _cylinder(link, (0.0, 0.5 * half, 0.0), _ALONG_Y, magnets.diameter_m, half, 'north')
        _cylinder(link, (0.0, -0.5 * half, 0.0), _ALONG_Y, magnets.diameter_m, half, 'south')
        joint = _joint(robot, name, 'continuous',
                       FrameTransform(magnet_base_frame(name), name, (0.0, 0.0, 0.0)))
        ET.SubElement(joint, 'axis', xyz='1.0 0.0 0.0')

    body = config.robot
    link = ET.SubElement(robot, 'link', name=ROBOT_FRAME)
    _cylinder(link, (0.0, 0.0, 0.0), _ALONG_X, body.head_diameter_m, body.head_length_m,
              'robot')
    tail_start = 0.5 * body.head_length_m
    tail_length = body.neck_length_m + body.tail_length_m  # neck drawn at the tail's diameter
    _cylinder(link, (tail_start + 0.5 * tail_length, 0.0, 0.0), _ALONG_X,
              body.tail_outer_diameter_m, tail_length, 'robot')
    _joint(robot, ROBOT_JOINT, 'floating',
           FrameTransform(CATHETER_FRAME, ROBOT_FRAME, (0.0, 0.0, 0.0)))
    ET.indent(robot)
    return '<?xml version="1.0"?>\n' + ET.tostring(robot, encoding='unicode') + '\n'


def main() -> int:
    """Print the URDF of the shipped config/rig.yaml (regenerates urdf/clot_rig.urdf)."""
    sys.stdout.write(rig_urdf(load_rig_config()))
    return 0


if __name__ == '__main__':
    sys.exit(main())
