"""The rig's frames (clot_ros.rig.frames): REP 103 optical axes, magnets, camera projection."""

import math

import numpy as np
import pytest
from std_msgs.msg import Header

from clot_ros.camera.config import default_camera_config
from clot_ros.camera.render import roi_left_for_clot, view_geometries
from clot_ros.rig import frames
from clot_ros.ros.messages import camera_info


def _matrix(q):
    return np.array([frames.rotate(q, e) for e in np.eye(3)]).T  # columns: images of x, y, z


@pytest.mark.parametrize('view', ['side', 'top'])
def test_optical_frames_follow_rep_103_and_look_at_the_catheter_axis(view):
    t = frames.camera_optical_transform(view, 0.03, 0.175)
    r = _matrix(t.rotation_xyzw)
    assert np.allclose(r.T @ r, np.eye(3)) and np.linalg.det(r) == pytest.approx(1.0)
    # x right = image columns run along the catheter's +x (toward the clot) in both views.
    assert np.allclose(r[:, 0], (1.0, 0.0, 0.0))
    # z forward: from the camera to the axis point in front of it, 175 mm away.
    axis_point = np.array([0.03, 0.0, 0.0])
    to_axis = axis_point - np.array(t.translation_m)
    assert np.linalg.norm(to_axis) == pytest.approx(0.175)
    assert np.allclose(r[:, 2], to_axis / 0.175)
    # y down: the side camera's image top is +z (up), the top camera's is +y.
    up = {'side': (0.0, 0.0, 1.0), 'top': (0.0, 1.0, 0.0)}[view]
    assert np.allclose(r[:, 1], -np.array(up))


def _pinhole(info, point_optical):
    """Return pixel (u, v) of an optical-frame point through CameraInfo's P.

    Pixel centres at integers, as in image_geometry's PinholeCameraModel.
    """
    p = np.array(info.p).reshape(3, 4)
    u, v, w = p @ np.array([*point_optical, 1.0])
    return u / w, v / w


@pytest.mark.parametrize('view', ['side', 'top'])
def test_a_point_projects_through_tf_and_camera_info_where_the_camera_model_draws_it(view):
    """Points on the plane through the axis (Z = working distance): pinhole = camera model."""
    cfg = default_camera_config()
    geometry = view_geometries(cfg, roi_left_for_clot(cfg, 0.0335))[view]
    info = camera_info(geometry, cfg, Header(frame_id=frames.CAMERA_OPTICAL_FRAMES[view]))
    tf = frames.camera_optical_transform(view, geometry.centre_x_m, cfg.working_distance_m)
    rng = np.random.default_rng(3)
    for _ in range(50):
        x = geometry.x_left_m + rng.uniform(0.0, geometry.width_px * geometry.pixel_m)
        v = rng.uniform(-0.0025, 0.0025)  # z for the side view, y for the top view
        point = (x, 0.0, v) if view == 'side' else (x, v, 0.0)
        u_px, v_px = _pinhole(info, tf.inverse_apply(point))
        column, row = geometry.to_pixel(np.array(x), np.array(v))
        assert u_px == pytest.approx(float(column), abs=1e-6)
        assert v_px == pytest.approx(float(row), abs=1e-6)


def test_a_magnet_frame_turns_its_y_axis_onto_the_magnetisation():
    for phi in (0.0, 0.4, 2.0, -1.1):
        t = frames.magnet_joint_transform('magnet_1', phi)
        assert np.allclose(t.apply((0.0, 1.0, 0.0)), (0.0, math.cos(phi), math.sin(phi)))


def test_magnet_bases_sit_at_plus_and_minus_d_with_the_catheter_axes():
    d = 0.05
    bases = {t.child: t for t in frames.magnet_base_transforms(d)}
    assert bases['magnet_1_base'].translation_m == (0.0, d, 0.0)
    assert bases['magnet_2_base'].translation_m == (0.0, -d, 0.0)
    assert all(t.parent == 'catheter' and t.rotation_xyzw == frames.IDENTITY
               for t in bases.values())


def test_rotate_into_undoes_rotate_and_robot_frame_expresses_vectors_in_body_axes():
    rng = np.random.default_rng(1)
    for _ in range(20):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        v = tuple(rng.normal(size=3))
        assert np.allclose(frames.rotate_into(q, frames.rotate(q, v)), v)
        t = frames.robot_transform((0.001, 0.0, 0.0), q)
        assert np.allclose(t.apply(t.inverse_apply(v)), v)
        w = [tuple(rng.normal(size=3)) for _ in range(4)]
        assert np.allclose(frames.all_into(q, *w),
                           [c for vec in w for c in frames.rotate_into(q, vec)])
    # A robot turned 90 degrees about z: its body x is the catheter's y.
    q = frames.axis_angle((0.0, 0.0, 1.0), 0.5 * math.pi)
    assert np.allclose(frames.rotate_into(q, (0.0, 2.0, 0.0)), (2.0, 0.0, 0.0))


def test_quaternion_from_axes_round_trips_every_branch():
    rng = np.random.default_rng(2)
    for _ in range(200):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        m = _matrix(q)
        back = frames.quaternion_from_axes(m[:, 0], m[:, 1], m[:, 2])
        assert np.allclose(_matrix(back), m)
        assert back[3] >= 0.0
