"""The rig's coordinate frames: names, where each lies, and the rotations between them.

One source of truth (no rclpy) for ``/tf`` and ``/tf_static`` (robot_sim, virtual_camera), the
URDF (:mod:`clot_ros.rig.urdf`), the markers (:mod:`clot_ros.rig.scene`) and the camera's view
axes (:mod:`clot_ros.camera.render`). The tree, every frame a child of ``catheter``:

- ``catheter`` (../shared/INTERFACE.md): origin on the centre line midway between the magnets,
  x along the catheter (toward the clot), z up.
- ``robot``: the robot's body frame, moving (``/tf``, the state of ``/robot/pose``): origin at
  the head's centre, x from the head toward the tail (the tail leads into the clot).
- ``magnet_1_base``, ``magnet_2_base``: static, at each magnet's centre (0, ±d, 0), axes of
  ``catheter``; ``magnet_1`` / ``magnet_2`` turn about their base's x axis by the joint angle φ
  of ``/magnets/joint_states`` (the URDF's continuous joints), so that the magnetisation,
  (0, cos φ, sin φ) in ``catheter``, is each magnet's own +y.
- ``camera_side_optical``, ``camera_top_optical``: static while the camera's ROI and settings
  stay; REP 103 optical axes (z forward, x right = image columns, y down = image rows), origin
  ``working_distance_m`` from the catheter axis, in front of the ROI's centre, so that the
  pinhole ``u = f·X/Z + cx``, ``v = f·Y/Z + cy`` of the published CameraInfo reproduces the
  camera's scaled orthographic model at the axis (``Z = working_distance_m``).
"""

from collections.abc import Sequence
from dataclasses import dataclass
import math

Vector3 = tuple[float, float, float]
Quaternion = tuple[float, float, float, float]  # x, y, z, w

CATHETER_FRAME = 'catheter'
ROBOT_FRAME = 'robot'
# Joint names of /magnets/joint_states, which are also the magnets' link (frame) names.
MAGNET_NAMES = ('magnet_1', 'magnet_2')
# magnet_1 at +y, magnet_2 at -y (INTERFACE.md lists (0, +d, 0) first; physics.magnets).
MAGNET_SIDES = {'magnet_1': 1.0, 'magnet_2': -1.0}
CAMERA_OPTICAL_FRAMES = {'side': 'camera_side_optical', 'top': 'camera_top_optical'}
IDENTITY: Quaternion = (0.0, 0.0, 0.0, 1.0)

# Each view's optical axes in the catheter frame: (x right, y down, z forward), REP 103.
# side: on -y looking along +y, columns along +x, rows down = -z.
# top: on +z looking down (-z), columns along +x, rows along -y.
OPTICAL_AXES: dict[str, tuple[Vector3, Vector3, Vector3]] = {
    'side': ((1.0, 0.0, 0.0), (0.0, 0.0, -1.0), (0.0, 1.0, 0.0)),
    'top': ((1.0, 0.0, 0.0), (0.0, -1.0, 0.0), (0.0, 0.0, -1.0)),
}


def magnet_base_frame(name: str) -> str:
    """Return the static frame at a magnet's centre (the parent of its continuous joint)."""
    return f'{name}_base'


@dataclass(frozen=True)
class FrameTransform:
    """Pose of frame ``child`` in frame ``parent``: p_parent = R(rotation) p_child + t."""

    parent: str
    child: str
    translation_m: Vector3
    rotation_xyzw: Quaternion = IDENTITY

    def apply(self, point_child: Sequence[float]) -> Vector3:
        """Return a point given in ``child`` coordinates in ``parent`` coordinates."""
        x, y, z = rotate(self.rotation_xyzw, point_child)
        tx, ty, tz = self.translation_m
        return (x + tx, y + ty, z + tz)

    def inverse_apply(self, point_parent: Sequence[float]) -> Vector3:
        """Return a point given in ``parent`` coordinates in ``child`` coordinates."""
        tx, ty, tz = self.translation_m
        return rotate_into(self.rotation_xyzw, (point_parent[0] - tx, point_parent[1] - ty,
                                                point_parent[2] - tz))


def quaternion_multiply(a: Sequence[float], b: Sequence[float]) -> Quaternion:
    """Hamilton product ``a b`` of two quaternions (x, y, z, w)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
            aw * bw - ax * bx - ay * by - az * bz)


def rotate(q: Sequence[float], v: Sequence[float]) -> Vector3:
    """Rotate ``v`` by the unit quaternion ``q`` (x, y, z, w): R(q) v."""
    x, y, z, w = (float(c) for c in q)
    vx, vy, vz = (float(c) for c in v)
    # v + 2 w (u x v) + 2 u x (u x v), u = (x, y, z)
    cx, cy, cz = y * vz - z * vy, z * vx - x * vz, x * vy - y * vx
    return (vx + 2.0 * (w * cx + y * cz - z * cy),
            vy + 2.0 * (w * cy + z * cx - x * cz),
            vz + 2.0 * (w * cz + x * cy - y * cx))


def rotate_into(q: Sequence[float], v: Sequence[float]) -> Vector3:
    """Express ``v`` (parent axes) in the axes of a frame rotated by ``q``: R(q)ᵀ v."""
    return rotate((-float(q[0]), -float(q[1]), -float(q[2]), float(q[3])), v)


def all_into(q: Sequence[float], *vectors: Sequence[float]) -> list[float]:
    """Express each vector in the axes of a frame rotated by ``q``; all components, flat.

    Same as :func:`rotate_into` per vector, with the rotation matrix built once (robot_sim's
    two wrenches every tick).
    """
    x, y, z, w = (float(c) for c in q)
    # Rows of R(q)^T = columns of R(q).
    r00, r01, r02 = 1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z), 2.0 * (x * z - w * y)
    r10, r11, r12 = 2.0 * (x * y - w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z + w * x)
    r20, r21, r22 = 2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y)
    out: list[float] = []
    for vx, vy, vz in vectors:
        out += (r00 * vx + r01 * vy + r02 * vz, r10 * vx + r11 * vy + r12 * vz,
                r20 * vx + r21 * vy + r22 * vz)
    return out


def quaternion_from_axes(x_axis: Sequence[float], y_axis: Sequence[float],
                         z_axis: Sequence[float]) -> Quaternion:
    """Return the unit quaternion of the rotation whose matrix columns are the axes."""
    m00, m10, m20 = x_axis
    m01, m11, m21 = y_axis
    m02, m12, m22 = z_axis
    trace = m00 + m11 + m22
    if trace > 0.0:
        s = 2.0 * math.sqrt(trace + 1.0)
        q = ((m21 - m12) / s, (m02 - m20) / s, (m10 - m01) / s, 0.25 * s)
    elif m00 > m11 and m00 > m22:
        s = 2.0 * math.sqrt(1.0 + m00 - m11 - m22)
        q = (0.25 * s, (m01 + m10) / s, (m02 + m20) / s, (m21 - m12) / s)
    elif m11 > m22:
        s = 2.0 * math.sqrt(1.0 + m11 - m00 - m22)
        q = ((m01 + m10) / s, 0.25 * s, (m12 + m21) / s, (m02 - m20) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + m22 - m00 - m11)
        q = ((m02 + m20) / s, (m12 + m21) / s, 0.25 * s, (m10 - m01) / s)
    return q if q[3] >= 0.0 else (-q[0], -q[1], -q[2], -q[3])


def axis_angle(axis: Sequence[float], angle_rad: float) -> Quaternion:
    """Quaternion of a rotation by ``angle_rad`` about the unit vector ``axis``."""
    s = math.sin(0.5 * angle_rad)
    return (axis[0] * s, axis[1] * s, axis[2] * s, math.cos(0.5 * angle_rad))


# Rotation taking a cylinder's z axis (URDF, markers) onto x: the catheter, the robot's body.
Z_TO_X = quaternion_from_axes((0.0, 0.0, -1.0), (0.0, 1.0, 0.0), (1.0, 0.0, 0.0))
# ... and onto y: a magnet's cylinder (magnetisation) axis at φ = 0.
Z_TO_Y = quaternion_from_axes((1.0, 0.0, 0.0), (0.0, 0.0, -1.0), (0.0, 1.0, 0.0))


def robot_transform(position_m: Sequence[float],
                    orientation_xyzw: Sequence[float]) -> FrameTransform:
    """Return catheter → robot: the pose of ``/robot/pose``."""
    p = tuple(float(v) for v in position_m)
    q = tuple(float(v) for v in orientation_xyzw)
    return FrameTransform(CATHETER_FRAME, ROBOT_FRAME, (p[0], p[1], p[2]),
                          (q[0], q[1], q[2], q[3]))


def magnet_base_transforms(magnet_distance_m: float) -> list[FrameTransform]:
    """Return catheter → magnet_1_base, magnet_2_base: the magnets' centres (0, ±d, 0)."""
    return [FrameTransform(CATHETER_FRAME, magnet_base_frame(name),
                           (0.0, side * magnet_distance_m, 0.0))
            for name, side in MAGNET_SIDES.items()]


def magnet_joint_transform(name: str, angle_rad: float) -> FrameTransform:
    """Return magnet_N_base → magnet_N at joint angle φ: a turn by φ about x.

    What robot_state_publisher computes from the URDF's continuous joint.
    """
    return FrameTransform(magnet_base_frame(name), name, (0.0, 0.0, 0.0),
                          axis_angle((1.0, 0.0, 0.0), angle_rad))


def camera_optical_transform(view: str, roi_centre_x_m: float,
                             working_distance_m: float) -> FrameTransform:
    """Return catheter → camera_<view>_optical for a ROI centred at ``roi_centre_x_m``."""
    right, down, forward = OPTICAL_AXES[view]
    origin = (roi_centre_x_m - working_distance_m * forward[0],
              -working_distance_m * forward[1], -working_distance_m * forward[2])
    return FrameTransform(CATHETER_FRAME, CAMERA_OPTICAL_FRAMES[view], origin,
                          quaternion_from_axes(right, down, forward))


def view_image_axes(view: str) -> tuple[int, int]:
    """Catheter axes (0, 1, 2 = x, y, z) along a view's image columns and rows."""
    right, down, _ = OPTICAL_AXES[view]
    return (max(range(3), key=lambda i: abs(right[i])),
            max(range(3), key=lambda i: abs(down[i])))
