"""``/clot/shape``: the clot's shape as an organised sensor_msgs/PointCloud2.

The cloud is organised as ``height = n_rings`` rows × ``width = n_sectors`` columns
(see :class:`clot_ros.physics.clot_geometry.ClotShape`). Each point is one grid cell with
float32 fields:

- ``x``, ``y``, ``z``: the front surface point at the cell's centre (m, frame ``catheter``);
- ``x_back``: the rear face position along x (m);
- ``area``: the cell's cross-section area (m²).

The volume is ``Σ (x_back − x) · area``; the ring edges follow from the areas. RViz and
Foxglove draw the cloud as the clot's front face. The camera sees the clot only through it.
"""

import numpy as np
from sensor_msgs.msg import PointCloud2, PointField
from std_msgs.msg import Header

from clot_ros.physics.clot_geometry import ClotShape

FIELD_NAMES = ('x', 'y', 'z', 'x_back', 'area')
_POINT_DTYPE = np.dtype([(name, '<f4') for name in FIELD_NAMES])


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
