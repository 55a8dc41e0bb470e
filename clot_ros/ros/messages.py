"""Message builders and readers of the rig: stamps, clot shape, markers, camera info, images.

``/clot/shape`` is an organised sensor_msgs/PointCloud2 of ``height = n_rings`` rows ×
``width = n_sectors`` columns (see :class:`clot_ros.physics.clot_geometry.ClotShape`). Each
point is one grid cell with float32 fields:

- ``x``, ``y``, ``z``: the front surface point at the cell's centre (m, frame ``catheter``);
- ``x_back``: the rear face position along x (m);
- ``area``: the cell's cross-section area (m²).

The volume is ``Σ (x_back − x) · area``; the ring edges follow from the areas. RViz and
Foxglove draw the cloud as the clot's front face. The camera sees the clot only through it.
"""

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point
import numpy as np
from sensor_msgs.msg import CameraInfo, Image, PointCloud2, PointField
from std_msgs.msg import Header
from visualization_msgs.msg import Marker, MarkerArray

from clot_ros.physics.clot_geometry import ClotShape
from clot_ros.rig.scene import SceneItem
from clot_ros.units import NS_PER_S

if TYPE_CHECKING:  # the camera's modules load compiled kernels: only the camera imports them
    from clot_ros.camera.config import CameraConfig
    from clot_ros.camera.image_encoding import EncodedImage
    from clot_ros.camera.render import ViewGeometry

FIELD_NAMES = ('x', 'y', 'z', 'x_back', 'area')
_POINT_DTYPE = np.dtype([(name, '<f4') for name in FIELD_NAMES])


def time_msg(t_ns: int) -> TimeMsg:
    """builtin_interfaces/Time of ``t_ns`` nanoseconds."""
    sec, nanosec = divmod(t_ns, NS_PER_S)
    return TimeMsg(sec=sec, nanosec=nanosec)


def time_ns(stamp: TimeMsg) -> int:
    """Nanoseconds of a builtin_interfaces/Time."""
    return stamp.sec * NS_PER_S + stamp.nanosec


def diagnostic_array(t_ns: int, statuses: Sequence[DiagnosticStatus]) -> DiagnosticArray:
    """Return a DiagnosticArray stamped ``t_ns`` holding ``statuses``."""
    array = DiagnosticArray(status=list(statuses))
    array.header.stamp = time_msg(t_ns)
    return array


def diagnostic_value(value: object) -> str:
    """Return a diagnostic value's text: booleans ``true``/``false`` (one spelling), else str."""
    if isinstance(value, (bool, np.bool_)):
        return 'true' if value else 'false'
    return str(value)


def diagnostic_status(name: str, hardware_id: str, level: bytes, message: str,
                      values: Mapping[str, object] | None = None) -> DiagnosticStatus:
    """Return a DiagnosticStatus with ``values`` as its key/value pairs (name ``node: task``)."""
    return DiagnosticStatus(level=level, name=name, message=message, hardware_id=hardware_id,
                            values=[KeyValue(key=k, value=diagnostic_value(v))
                                    for k, v in (values or {}).items()])


def to_point_cloud(shape: ClotShape, header: Header) -> PointCloud2:
    """Encode ``shape`` as an organised PointCloud2 with ``header`` (frame ``catheter``)."""
    y, z = shape.cell_centres_yz_m()
    points = np.empty(shape.x_front_m.shape, dtype=_POINT_DTYPE)
    points['x'] = shape.x_front_m
    points['y'] = y
    points['z'] = z
    points['x_back'] = shape.x_back_m
    points['area'] = shape.cell_areas_m2()
    msg = PointCloud2()
    msg.header = header
    msg.height, msg.width = shape.n_rings, shape.n_sectors
    msg.fields = [PointField(name=name, offset=4 * i, datatype=PointField.FLOAT32, count=1)
                  for i, name in enumerate(FIELD_NAMES)]
    msg.is_bigendian = False
    msg.point_step = _POINT_DTYPE.itemsize
    msg.row_step = msg.point_step * msg.width
    msg.data = points.tobytes()
    msg.is_dense = True
    return msg


def from_point_cloud(msg: PointCloud2) -> ClotShape:
    """Decode a ``/clot/shape`` cloud; raise ValueError naming what is wrong with it."""
    names = tuple(f.name for f in msg.fields)
    if names != FIELD_NAMES or any(f.datatype != PointField.FLOAT32 for f in msg.fields):
        raise ValueError(f'clot shape fields must be float32 {FIELD_NAMES}, got {names}')
    if msg.height < 1 or msg.width < 1:
        raise ValueError(f'clot shape cloud is empty ({msg.height}x{msg.width})')
    if msg.point_step != _POINT_DTYPE.itemsize or msg.is_bigendian:
        raise ValueError('clot shape cloud has an unexpected point layout')
    expected = msg.height * msg.width * msg.point_step
    if len(msg.data) != expected or msg.row_step != msg.width * msg.point_step:
        raise ValueError(f'clot shape cloud holds {len(msg.data)} bytes, expected {expected}')
    points = np.frombuffer(bytes(msg.data), dtype=_POINT_DTYPE).reshape(msg.height, msg.width)
    ring_areas = points['area'].astype(np.float64).sum(axis=1)
    if not np.all(np.isfinite(ring_areas)) or np.any(ring_areas <= 0.0):
        raise ValueError('clot shape cloud has non-positive cell areas')
    edges = np.sqrt(np.concatenate(([0.0], np.cumsum(ring_areas) / np.pi)))
    return ClotShape(ring_edges_m=edges, x_front_m=points['x'].astype(np.float64),
                     x_back_m=float(points['x_back'].astype(np.float64).max()))


_MARKER_TYPES = {'cylinder': Marker.CYLINDER, 'arrow': Marker.ARROW,
                 'line_strip': Marker.LINE_STRIP}


def rig_markers(items: Sequence[SceneItem], stamp: TimeMsg, frame_id: str) -> MarkerArray:
    """Return the ``/rig/markers`` MarkerArray of a scene (from :func:`rig_scene`)."""
    header = Header(stamp=stamp, frame_id=frame_id)
    markers = []
    for item in items:
        m = Marker(header=header, ns=item.name, id=0, type=_MARKER_TYPES[item.kind],
                   action=Marker.ADD)
        m.color.r, m.color.g, m.color.b, m.color.a = item.rgba
        m.frame_locked = True
        p, o = m.pose.position, m.pose.orientation
        p.x, p.y, p.z = item.position_m
        o.x, o.y, o.z, o.w = item.orientation_xyzw
        m.scale.x, m.scale.y, m.scale.z = item.scale_m
        m.points = [Point(x=x, y=y, z=z) for x, y, z in item.points_m]
        markers.append(m)
    return MarkerArray(markers=markers)


def camera_info(view: 'ViewGeometry', cfg: 'CameraConfig', header: Header) -> CameraInfo:
    """CameraInfo of one view's ROI: pinhole intrinsics, principal point at the ROI centre."""
    info = CameraInfo()
    info.header = header
    info.width, info.height = view.width_px, view.height_px
    f = cfg.focal_length_px
    cx, cy = 0.5 * (view.width_px - 1), 0.5 * (view.height_px - 1)
    info.distortion_model = 'plumb_bob'
    info.d = [0.0] * 5
    info.k = [f, 0.0, cx, 0.0, f, cy, 0.0, 0.0, 1.0]
    info.r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    info.p = [f, 0.0, cx, 0.0, 0.0, f, cy, 0.0, 0.0, 0.0, 1.0, 0.0]
    return info


def encoded_image_message(image: 'EncodedImage', header: Header) -> Image:
    """sensor_msgs/Image of an :class:`~clot_ros.camera.image_encoding.EncodedImage`."""
    msg = Image()
    msg.header = header
    msg.height, msg.width = image.height_px, image.width_px
    msg.is_bigendian = 0
    msg.encoding = image.encoding
    msg.step = image.step
    msg.data = image.data
    return msg
