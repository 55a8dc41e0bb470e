"""The camera's hand-made wire bytes equal what rclpy serialises (no DDS needed)."""

from geometry_msgs.msg import PoseStamped
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import CameraInfo, Image
from std_msgs.msg import Header

from clot_ros.camera.config import default_camera_config
from clot_ros.camera.image_encoding import encode_image, image_payload
from clot_ros.camera.render import view_geometries
from clot_ros.ros.cdr import StampedCdr, pose_from_cdr
from clot_ros.ros.messages import camera_info, encoded_image_message


@pytest.mark.parametrize('frame_id', ['', 'c', 'catheter', 'catheter_frame_x'])
def test_pose_read_from_the_wire_bytes_as_rclpy_does(frame_id):
    msg = PoseStamped()
    msg.header.frame_id = frame_id
    msg.header.stamp.sec, msg.header.stamp.nanosec = 12, 345
    values = (1.5e-3, -2.0e-4, 3.0e-4, 0.1, -0.2, 0.3, 0.9)
    p, q = msg.pose.position, msg.pose.orientation
    p.x, p.y, p.z, q.x, q.y, q.z, q.w = values
    assert pose_from_cdr(serialize_message(msg)) == values
    assert pose_from_cdr(b'\x00\x00\x00\x00' + bytes(60)) is None  # big-endian: not read


@pytest.mark.parametrize('bit_depth', [8, 12])
def test_image_and_info_bytes_deserialise_to_the_messages(bit_depth):
    rng = np.random.default_rng(1)
    dn = rng.integers(0, 1 << bit_depth, (72, 132)).astype(np.uint16)
    header = Header(frame_id='camera_side_optical')
    template = StampedCdr(encoded_image_message(encode_image(dn, bit_depth), header),
                          len(image_payload(dn, bit_depth)))
    assert template.ok
    got = deserialize_message(template.pack(7, 123456789, image_payload(dn, bit_depth)), Image)
    want = encoded_image_message(encode_image(dn, bit_depth),
                                 Header(frame_id='camera_side_optical'))
    want.header.stamp.sec, want.header.stamp.nanosec = 7, 123456789
    assert got == want
    cfg = default_camera_config()
    view = view_geometries(cfg, 0.0)['side']
    info = StampedCdr(camera_info(view, cfg, Header(frame_id='camera_side_optical')))
    assert info.ok
    got = deserialize_message(info.pack(3, 4), CameraInfo)
    want = camera_info(view, cfg, Header(frame_id='camera_side_optical'))
    want.header.stamp.sec, want.header.stamp.nanosec = 3, 4
    assert got == want
