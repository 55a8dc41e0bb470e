"""The camera's pure modules on real rendered images: rendering, segmentation, volume, rate."""

from dataclasses import replace

import numpy as np
import pytest

from clot_ros.camera.config import (
    CameraConfig,
    EstimatorConfig,
    default_camera_config,
    default_estimator_config,
)
from clot_ros.camera.estimate import NoClotInView, VolumeEstimator, segment_view
from clot_ros.camera.pipeline import VirtualCamera
from clot_ros.camera.rate import RemovalRateEstimator
from clot_ros.camera.render import Renderer, RobotPose, clot_chord_m, roi_left_for_clot
from clot_ros.camera.synthetic import ErosionScenario, _erode, eroding_clot
from clot_ros.physics.clot_geometry import ClotShape

RADIUS_M, FRONT_M, LENGTH_M = 0.002, 0.006, 0.0075
INTACT = ClotShape.cylinder(RADIUS_M, FRONT_M, LENGTH_M, 12, 24)


def crater(depth_m: float = 2e-3, centre_yz=(0.5e-3, -0.3e-3)) -> ClotShape:
    """Return a non-axisymmetric crater off the axis, as the robot leaves it."""
    y, z = INTACT.cell_centres_yz_m()
    r2 = (y - centre_yz[0]) ** 2 + (z - centre_yz[1]) ** 2
    dip = depth_m * np.exp(-r2 / (2 * 0.7e-3 ** 2))
    return ClotShape(INTACT.ring_edges_m, INTACT.x_front_m + dip, INTACT.x_back_m)


def robot_in(shape: ClotShape, centre_yz=(0.5e-3, -0.3e-3)) -> RobotPose:
    """Robot with its tail tip at the bottom of ``shape``'s front near ``centre_yz``."""
    y, z = shape.cell_centres_yz_m()
    tip = shape.x_front_m.ravel()[np.argmin((y - centre_yz[0]) ** 2 + (z - centre_yz[1]) ** 2)]
    return RobotPose(np.array([tip - default_camera_config().robot.tip_offset_m, *centre_yz]),
                     np.array([1.0, 0.0, 0.0]))


def calibrated(cfg: CameraConfig | None = None, est: EstimatorConfig | None = None,
               pose: RobotPose | None = None) -> tuple[Renderer, VolumeEstimator]:
    cfg, est = cfg or default_camera_config(), est or default_estimator_config()
    renderer = Renderer(cfg, roi_left_for_clot(cfg, INTACT.x_back_m))
    flat = VolumeEstimator.flat_field([renderer.render(None, None)
                                       for _ in range(est.flat_field_frames)])
    estimator = VolumeEstimator(est, flat)
    for _ in range(est.calibration_frames):
        estimator.update(renderer.render(INTACT, pose), INTACT.volume_mm3())
    assert estimator.calibration is not None
    return renderer, estimator


def test_pixel_scale_follows_the_pinhole_model():
    cfg = default_camera_config()
    assert cfg.pixel_size_m == pytest.approx(cfg.pixel_pitch_m * cfg.working_distance_m
                                             / cfg.focal_length_m)
    _, estimator = calibrated()
    # Calibrated from the clot's known length in the side view.
    assert estimator.calibration.pixel_scale_x_m == pytest.approx(cfg.pixel_size_m, rel=0.05)


@pytest.mark.parametrize('shape', [INTACT, crater()], ids=['intact', 'crater'])
def test_projected_chords_integrate_to_the_clot_volume(shape):
    cfg = default_camera_config()
    renderer = Renderer(cfg, roi_left_for_clot(cfg, shape.x_back_m))
    for name, view in renderer.views.items():
        chord = clot_chord_m(view, renderer.ray_table(shape, name), shape)
        volume_mm3 = chord.sum() * view.pixel_m ** 2 * 1e9
        assert volume_mm3 == pytest.approx(shape.volume_mm3(), rel=0.01), name


def test_compiled_rasteriser_matches_the_numpy_path():
    shape = crater()
    cfg = default_camera_config()
    renderer = Renderer(cfg, roi_left_for_clot(cfg, shape.x_back_m))
    pose = robot_in(shape)
    compiled = renderer.scene_e(shape, pose, density=1.01)
    numpy_path = np.stack([renderer.signal_e(n, shape, pose, density=1.01)
                           for n in renderer.views])
    np.testing.assert_allclose(compiled, numpy_path, rtol=1e-5, atol=1e-2)


def test_same_seed_same_images_and_noise_is_present():
    cfg = default_camera_config(seed=7)
    pose = robot_in(INTACT)
    a = Renderer(cfg, 0.0).render(INTACT, pose)
    b = Renderer(cfg, 0.0).render(INTACT, pose)
    c = Renderer(replace(cfg, seed=8), 0.0).render(INTACT, pose)
    np.testing.assert_array_equal(a['side'], b['side'])
    assert np.any(a['side'] != c['side'])
    assert a['side'].max() <= cfg.max_dn


def test_image_shows_walls_clot_robot_and_gradient():
    cfg = default_camera_config(noise_scale=0.0)
    renderer = Renderer(cfg, roi_left_for_clot(cfg, INTACT.x_back_m))
    pose = RobotPose(np.array([FRONT_M - 3.5e-3, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]))
    side = renderer.render(INTACT, pose)['side'].astype(float)
    view = renderer.views['side']
    col = lambda x: int((x - view.x_left_m) / view.pixel_m)  # noqa: E731
    row = lambda z: int((view.v_top_m - z) / view.pixel_m)  # noqa: E731
    fluid = side[row(1.2e-3), col(FRONT_M - 1.0e-3)]  # lumen, beside the robot
    assert side[row(0.0), col(FRONT_M + 3e-3)] < 0.5 * fluid  # clot, thickest chord
    assert side[row(0.0), col(FRONT_M - 1.0e-3)] < 0.05 * fluid  # robot tail (blurred)
    assert side[row(2.2e-3), col(FRONT_M - 1.0e-3)] < 0.9 * fluid  # wall band
    outside = side[1, :]  # back light above the catheter: the gradient along x
    assert outside[-1] / outside[0] == pytest.approx((1 + 0.1) / (1 - 0.1), rel=0.05)


def test_static_clot_within_two_percent_at_default_noise():
    renderer, estimator = calibrated()
    errors = [estimator.update(renderer.render(INTACT, None), 0.0) / INTACT.volume_mm3() - 1
              for _ in range(30)]
    assert np.max(np.abs(errors)) < 0.02


def test_robot_overlapping_a_crater_is_handled():
    shape = crater()
    pose = robot_in(shape)
    renderer, estimator = calibrated()
    meas = estimator.measure(renderer.render(shape, pose))
    assert meas['side'].filled_px > 0  # the robot does hide clot in the side view
    assert not np.any(meas['side'].mask & ~meas['side'].robot_mask
                      & (renderer.render(shape, pose)['side'] < 5))  # robot not taken as clot
    errors = [estimator.update(renderer.render(shape, pose), 0.0) / shape.volume_mm3() - 1
              for _ in range(20)]
    assert abs(np.mean(errors)) < 0.02 and np.max(np.abs(errors)) < 0.03


def test_silhouette_method_misses_a_crater_that_optical_depth_sees():
    shape = crater(depth_m=3e-3, centre_yz=(0.0, 0.0))
    renderer, estimator = calibrated(cfg=default_camera_config(noise_scale=0.0))
    frames = renderer.render(shape, None)
    by_depth = estimator.volume_mm3(estimator.measure(frames))
    estimator.cfg = replace(estimator.cfg, method='silhouette')
    by_silhouette = estimator.volume_mm3(estimator.measure(frames))
    truth = shape.volume_mm3()
    assert abs(by_depth / truth - 1) < 0.01
    assert by_silhouette / truth - 1 > 0.03  # the hull cannot see into the crater


def test_only_the_clot_component_is_measured():
    renderer, estimator = calibrated(cfg=default_camera_config(noise_scale=0.0))
    frames = renderer.render(INTACT, None)
    clean = estimator.volume_mm3(estimator.measure(frames))
    # A dark fragment drifting in the fluid in front of the clot (a separate component).
    view = renderer.views['side']
    spoiled = {k: v.copy() for k, v in frames.items()}
    r0 = int(view.height_px / 2)
    c0 = int((FRONT_M - 2.0e-3 - view.x_left_m) / view.pixel_m)
    spoiled['side'][r0 - 3:r0 + 3, c0 - 3:c0 + 3] //= 2
    meas = estimator.measure(spoiled)
    assert not meas['side'].mask[r0, c0]
    assert estimator.volume_mm3(meas) == pytest.approx(clean, rel=0.002)


def test_no_clot_in_view_raises():
    gone = ClotShape(INTACT.ring_edges_m, np.full_like(INTACT.x_front_m, INTACT.x_back_m),
                     INTACT.x_back_m)
    renderer, estimator = calibrated()
    with pytest.raises(NoClotInView):
        segment_view(renderer.render(gone, None)['side'], estimator.flat['side'],
                     estimator.cfg)


def test_bad_camera_settings_are_refused_with_the_key():
    with pytest.raises(ValueError, match='image of 0x72 px is too small'):
        default_camera_config(width_px=0)
    with pytest.raises(ValueError, match='width_px = 5000 is out of range'):
        default_camera_config(width_px=5000)
    with pytest.raises(ValueError, match='frame_rate_hz'):
        default_camera_config(frame_rate_hz=float('nan'))
    with pytest.raises(ValueError, match='method'):
        default_estimator_config(method='guess')


def test_theil_sen_rate_ignores_outliers_and_obeys_minimum_data():
    rng = np.random.default_rng(3)
    est = RemovalRateEstimator(window_s=120.0, min_samples=50, min_span_s=30.0, bins=60)
    assert est.rate_mm3_per_min() is None
    t = np.arange(0.0, 200.0, 0.1)
    v = 94.0 - 0.885 / 60.0 * t + rng.normal(0.0, 0.3, t.size)
    v[::37] += 15.0  # occasional outlier frames
    for k, (ti, vi) in enumerate(zip(t, v)):
        est.add(ti, vi)
        if k == 40:
            assert est.rate_mm3_per_min() is None  # too few samples
        if k == 250:
            assert est.rate_mm3_per_min() is None  # a 25 s span: under rate_min_span_s
        if k == 320:  # 32 s: a rate from the growing window, before it reaches 120 s
            assert est.rate_mm3_per_min() == pytest.approx(-0.885, rel=0.5)
    assert est.rate_mm3_per_min() == pytest.approx(-0.885, rel=0.05)
    assert est.n_samples == pytest.approx(1200, abs=2)  # only the window is kept


def test_erosion_is_exact_in_volume():
    shape = _erode(INTACT, (0.5e-3, 0.2e-3), 0.7e-3, 5.0)
    assert shape.volume_mm3() == pytest.approx(INTACT.volume_mm3() - 5.0, abs=1e-6)


def test_rubbing_run_rate_within_ten_percent():
    """Ten simulated minutes at the paper's 35 Hz rate, non-axisymmetric front, robot in view.

    2 frames/s keep the test short; the benchmark runs the default 10 frames/s.
    """
    scenario = ErosionScenario()
    camera = VirtualCamera(default_camera_config(frame_rate_hz=2.0),
                           default_estimator_config(rate_window_s=600.0, rate_min_samples=100))
    rates, truth = [], []
    for t, shape, pose in eroding_clot(scenario, 0.5, 600.0):
        result = camera.frame(t, shape, pose)
        truth.append(shape.volume_mm3())
        if result.rate_mm3_per_min is not None:
            rates.append(result.rate_mm3_per_min)
        assert result.skipped in (None, 'calibrating')
    assert truth[-1] == pytest.approx(truth[0] + scenario.rate_mm3_per_min * 10.0, rel=1e-6)
    assert rates[-1] == pytest.approx(scenario.rate_mm3_per_min, rel=0.10)


def test_robot_in_the_fluid_is_not_clot():
    renderer, estimator = calibrated(cfg=default_camera_config(noise_scale=0.0))
    clear = estimator.volume_mm3(estimator.measure(renderer.render(INTACT, None)))
    # Head out of the ROI, only the thin tail in view, 0.5 mm short of the clot face.
    tip_offset_m = default_camera_config().robot.tip_offset_m
    pose = RobotPose(np.array([FRONT_M - 0.5e-3 - tip_offset_m, 0.4e-3, 0.0]),
                     np.array([1.0, 0.0, 0.0]))
    with_robot = estimator.volume_mm3(estimator.measure(renderer.render(INTACT, pose)))
    assert with_robot == pytest.approx(clear, rel=0.003)
    gone = ClotShape(INTACT.ring_edges_m, np.full_like(INTACT.x_front_m, INTACT.x_back_m),
                     INTACT.x_back_m)
    with pytest.raises(NoClotInView):
        estimator.measure(renderer.render(gone, pose))
