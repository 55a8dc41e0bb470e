"""What ``/rig/markers`` draws: the catheter, the clot, the robot and the field (frame catheter).

The robot is its magnetic head (a cylinder along body x) and its helical tail (a line strip
of the helix's centre line, as wide as the wire), both posed by the robot's pose.

Plain geometry (no rclpy): :func:`rig_scene` returns :class:`SceneItem`s, which
:func:`clot_ros.ros.messages.rig_markers` turns into a visualization_msgs/MarkerArray.
The clot is drawn as the cylinder of its current volume against its rear face; cylinders
(whose axis is a marker's z) are turned onto the catheter's x axis (frame geometry:
:mod:`clot_ros.rig.frames`).
"""

from collections.abc import Sequence
from dataclasses import dataclass
import math

import numpy as np
import numpy.typing as npt

from clot_ros.physics.clot_geometry import ClotShape
from clot_ros.rig.frames import IDENTITY, Z_TO_X, Quaternion, quaternion_multiply

Vector3 = tuple[float, float, float]
# A vector given as numbers: a tuple, or a numpy array (the simulation's state).
Floats = Sequence[float] | npt.NDArray[np.float64]

CATHETER_LENGTH_M = 0.03  # drawn length of the catheter segment
CATHETER_OVERHANG_M = 0.005  # drawn beyond the clot's rear face
CLOT_RADIUS_FRACTION = 0.98  # the clot drawn just inside the catheter wall
FIELD_ARROW_M_PER_T = 0.3  # 5.5 mT -> a 1.65 mm arrow
FIELD_ARROW_SCALE_M = (1e-4, 2e-4, 3e-4)  # shaft diameter, head diameter, head length
MIN_CLOT_LENGTH_M = 1e-6
CATHETER_RGBA = (0.7, 0.8, 0.9, 0.25)
CLOT_RGBA = (0.6, 0.05, 0.05, 0.9)
ROBOT_RGBA = (0.3, 0.3, 0.35, 1.0)
FIELD_RGBA = (0.1, 0.4, 1.0, 1.0)


@dataclass(frozen=True)
class SceneItem:
    """One drawn object: a cylinder, an arrow or a line strip.

    A cylinder has its centre, orientation and scale (diameters x and y, length z); an arrow
    its start and end (``points_m``); a line strip its points (``points_m``, frame catheter)
    and its width (``scale_m[0]``).
    """

    name: str
    kind: str  # 'cylinder' or 'arrow'
    position_m: Vector3
    orientation_xyzw: Quaternion
    scale_m: Vector3
    rgba: tuple[float, float, float, float]
    points_m: tuple[Vector3, ...] = ()


def rotate_points(q: Sequence[float], points: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """Rotate ``points`` (N, 3) by the unit quaternion ``q`` (x, y, z, w)."""
    x, y, z, w = (float(v) for v in q)
    matrix = np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])
    return np.asarray(points, dtype=np.float64) @ matrix.T


def rig_scene(shape: ClotShape, clot_volume_mm3: float, robot_position_m: Floats,
              robot_orientation_xyzw: Floats, field_at_robot_t: Floats,
              head_diameter_m: float, head_length_m: float,
              helix_body_m: npt.NDArray[np.float64] | None = None,
              wire_diameter_m: float = 0.0) -> list[SceneItem]:
    """Catheter, clot (equal-volume cylinder), robot head and tail, and field arrow.

    ``helix_body_m`` (N, 3): the tail's centre line in the robot's body frame
    (:meth:`clot_ros.physics.rft.HelixGeometry.point`), drawn ``wire_diameter_m`` wide.
    """
    radius = shape.radius_m
    catheter = SceneItem(
        'catheter', 'cylinder',
        (shape.x_back_m - 0.5 * CATHETER_LENGTH_M + CATHETER_OVERHANG_M, 0.0, 0.0), Z_TO_X,
        (2.0 * radius, 2.0 * radius, CATHETER_LENGTH_M), CATHETER_RGBA)
    length = max(clot_volume_mm3 * 1e-9 / (math.pi * radius ** 2), MIN_CLOT_LENGTH_M)
    clot_diameter = 2.0 * radius * CLOT_RADIUS_FRACTION
    clot = SceneItem('clot', 'cylinder', (shape.x_back_m - 0.5 * length, 0.0, 0.0), Z_TO_X,
                     (clot_diameter, clot_diameter, length), CLOT_RGBA)
    p = (float(robot_position_m[0]), float(robot_position_m[1]), float(robot_position_m[2]))
    q = tuple(float(v) for v in robot_orientation_xyzw)
    robot = SceneItem('robot', 'cylinder', p, quaternion_multiply(q, Z_TO_X),
                      (head_diameter_m, head_diameter_m, head_length_m), ROBOT_RGBA)
    end = (p[0] + FIELD_ARROW_M_PER_T * float(field_at_robot_t[0]),
           p[1] + FIELD_ARROW_M_PER_T * float(field_at_robot_t[1]),
           p[2] + FIELD_ARROW_M_PER_T * float(field_at_robot_t[2]))
    arrow = SceneItem('field', 'arrow', (0.0, 0.0, 0.0), IDENTITY, FIELD_ARROW_SCALE_M,
                      FIELD_RGBA, (p, end))
    items = [catheter, clot, robot, arrow]
    if helix_body_m is not None and len(helix_body_m):
        points = rotate_points(q, helix_body_m) + np.asarray(p)
        items.insert(3, SceneItem('robot_tail', 'line_strip', (0.0, 0.0, 0.0), IDENTITY,
                                  (wire_diameter_m, 0.0, 0.0), ROBOT_RGBA,
                                  tuple((float(a), float(b), float(c)) for a, b, c in points)))
    return items
