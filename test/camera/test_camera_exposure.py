"""The compiled exposure (blur, noise, ADC) against scipy.ndimage and the normal law."""

import numpy as np
from scipy import ndimage

from clot_ros.camera import raster
from clot_ros.camera.render import gaussian_kernel


def test_noise_free_exposure_is_scipys_blur_and_rounding():
    rng = np.random.default_rng(3)
    scene = (rng.random((2, 72, 132)) * 15000.0).astype(np.float32)
    kernel = gaussian_kernel(0.8)
    out = np.empty(scene.shape, dtype=np.uint16)
    raster.expose(scene, kernel, np.zeros_like(scene), raster.normal_inverse_cdf(), 144.0,
                  0.0, 4095 / 20000, 4095, np.empty_like(scene), out)
    blurred = ndimage.correlate1d(ndimage.correlate1d(scene, kernel, axis=1, mode='nearest'),
                                  kernel, axis=2, mode='nearest')
    want = np.clip(np.rint(blurred * np.float32(4095 / 20000)), 0, 4095)
    diff = np.abs(out.astype(np.int64) - want.astype(np.int64))
    assert diff.max() <= 1 and np.count_nonzero(diff) < 10  # float rounding at .5 only


def test_noise_is_normal_with_shot_plus_read_variance():
    rng = np.random.default_rng(4)
    table = raster.normal_inverse_cdf()
    z = np.interp(rng.random(1_000_000) * (table.size - 1), np.arange(table.size),
                  table.astype(np.float64))
    assert abs(z.mean()) < 0.005 and abs(z.var() - 1.0) < 0.005
    assert abs(np.mean(z ** 4) / z.var() ** 2 - 3.0) < 0.05  # normal kurtosis
    flat = np.full((1, 400, 400), 10000.0, dtype=np.float32)
    out = np.empty(flat.shape, dtype=np.uint16)
    raster.expose(flat, np.ones(1, dtype=np.float32), rng.random(flat.shape, dtype=np.float32),
                  table, 144.0, 1.0, 1.0, 65535, np.empty_like(flat), out)
    assert abs(out.mean() - 10000.0) < 0.5
    assert abs(out.std() / np.sqrt(10000.0 + 144.0) - 1.0) < 0.01
