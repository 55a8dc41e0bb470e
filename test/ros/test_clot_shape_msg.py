"""The /clot/shape PointCloud2 encoding round-trips and rejects malformed clouds."""

import numpy as np
import pytest
from std_msgs.msg import Header

from clot_ros.physics.clot_geometry import ClotShape
from clot_ros.ros.messages import from_point_cloud, to_point_cloud


def test_round_trip_keeps_volume_and_grid():
    shape = ClotShape.cylinder(0.002, 0.003, 0.0075, n_rings=6, n_sectors=12)
    front = shape.x_front_m.copy()
    front[2, 3] += 0.001  # an eroded cell
    shape = ClotShape(shape.ring_edges_m, front, shape.x_back_m)
    decoded = from_point_cloud(to_point_cloud(shape, Header(frame_id='catheter')))
    assert decoded.volume_mm3() == pytest.approx(shape.volume_mm3(), rel=1e-6)
    np.testing.assert_allclose(decoded.ring_edges_m, shape.ring_edges_m, atol=1e-9)
    np.testing.assert_allclose(decoded.x_front_m, shape.x_front_m, atol=1e-9)


def test_intact_clot_volume_matches_paper():
    volume_mm3 = ClotShape.cylinder(0.002, 0.0, 0.0075, 4, 8).volume_mm3()
    assert volume_mm3 == pytest.approx(94.25, abs=0.01)


def test_truncated_cloud_is_rejected_with_reason():
    msg = to_point_cloud(ClotShape.cylinder(0.002, 0.0, 0.0075, 4, 8), Header())
    msg.data = msg.data[:-4]
    with pytest.raises(ValueError, match='bytes'):
        from_point_cloud(msg)
