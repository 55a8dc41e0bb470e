"""Compiled imaging: the scene of every view at once, then its optics, sensor and ADC.

:func:`rasterise` does what :func:`clot_ros.camera.render.clot_chord_m` (sub-pixel chord along
x through a difference array) and :func:`clot_ros.camera.render.robot_coverage` (anti-aliased
projected cylinders) do, fused into one numba loop over both views: the numpy path costs tens
of array calls per view, this one a single call. ``test/camera`` checks that both agree.
:func:`expose` blurs (separable Gaussian PSF, edges repeated as scipy's ``mode='nearest'``),
adds shot and read noise and quantises, in one pass instead of about ten array operations;
``test/camera`` checks it against scipy.ndimage and the normal distribution. Segmentation
stays in scipy.ndimage.
"""

import math

from numba import njit
import numpy as np
import numpy.typing as npt


@njit(cache=True, nogil=True)
def rasterise(base: npt.NDArray[np.float32], front: npt.NDArray[np.float64], x_back: float,
              rows: npt.NDArray[np.intp], cells: npt.NDArray[np.intp],
              weights: npt.NDArray[np.float64], row_lo: int, n_rows: int, x_left: float,
              v_top: float, pixel: float, mu: float, robot_ends: npt.NDArray[np.float64],
              robot_radii: npt.NDArray[np.float64], across_axes: npt.NDArray[np.intp],
              opacity: float, out: npt.NDArray[np.float32]) -> None:
    """Write ``base · exp(−μ·L) · T_robot`` of every view into ``out`` (views, rows, cols).

    ``rows`` index the stacked lumen rows (view k's rows are ``k·n_rows …``), ``cells`` the
    flat clot grid, ``weights`` the ray samples' lengths (m). The robot's parts are
    cylinders from ``robot_ends[part, 0]`` to ``robot_ends[part, 1]`` (x, y, z in metres) of
    radius ``robot_radii[part]`` (≤ 0: an absent part); view k images x along its columns
    and the axis ``across_axes[k]`` along its rows, every view from ``x_left``, ``v_top``
    with square pixels of ``pixel`` metres (as
    :meth:`clot_ros.camera.render.ViewGeometry.to_pixel`).
    """
    n_views, height, width = base.shape
    out[:] = base
    if rows.size > 0:
        diff = np.zeros((n_views * n_rows, width + 2))
        for k in range(rows.size):
            start = min(max((front[cells[k]] - x_left) / pixel, 0.0), float(width))
            stop = min(max((x_back - x_left) / pixel, 0.0), float(width))
            if stop <= start:
                continue
            w = weights[k]
            r = rows[k]
            j0 = int(math.floor(start))
            f0 = start - j0
            diff[r, j0] += w * (1.0 - f0)
            diff[r, j0 + 1] += w * f0
            k0 = int(math.floor(stop))
            g0 = stop - k0
            diff[r, k0] -= w * (1.0 - g0)
            diff[r, k0 + 1] -= w * g0
        for r in range(n_views * n_rows):
            view = r // n_rows
            i = row_lo + r % n_rows
            chord = 0.0
            # Past the last ray's front the chord stays the same up to the rear face: the
            # exponential is taken once per distinct chord, not once per pixel.
            last_chord, transmission = 0.0, 1.0
            for j in range(width):
                chord += diff[r, j]
                if chord > 0.0:
                    if chord != last_chord:
                        last_chord, transmission = chord, math.exp(-mu * chord)
                    out[view, i, j] *= transmission
    for view in range(n_views):
        v_axis = across_axes[view]
        for part in range(robot_radii.size):
            # Continuous (column, row) of the part's ends, pixel centres at integers.
            ac = (robot_ends[part, 0, 0] - x_left) / pixel - 0.5
            ar = (v_top - robot_ends[part, 0, v_axis]) / pixel - 0.5
            bc = (robot_ends[part, 1, 0] - x_left) / pixel - 0.5
            br = (v_top - robot_ends[part, 1, v_axis]) / pixel - 0.5
            radius = robot_radii[part] / pixel
            if radius <= 0.0:
                continue
            dc, dr = bc - ac, br - ar
            length = math.hypot(dc, dr)
            if length > 1e-9:
                tc, tr = dc / length, dr / length
            else:
                tc, tr = 1.0, 0.0
            c0 = max(int(min(ac, bc) - radius - 1.0), 0)
            c1 = min(int(max(ac, bc) + radius + 1.0) + 2, width)
            r0 = max(int(min(ar, br) - radius - 1.0), 0)
            r1 = min(int(max(ar, br) + radius + 1.0) + 2, height)
            for i in range(r0, r1):
                for j in range(c0, c1):
                    pc, pr = j - ac, i - ar
                    along = pc * tc + pr * tr
                    across = abs(pr * tc - pc * tr)
                    side = min(max(radius + 0.5 - across, 0.0), 1.0)
                    end = min(max(min(along, length - along) + 0.5, 0.0), 1.0)
                    out[view, i, j] *= 1.0 - opacity * side * end


def warm_up() -> None:
    """Compile (or load from numba's cache) the kernels now rather than mid-run."""
    base = np.ones((1, 2, 2), dtype=np.float32)
    empty = np.zeros(0, dtype=np.intp)
    rasterise(base, np.zeros(1), 0.0, empty, empty, np.zeros(0), 0, 1, 0.0, 1.0, 1.0, 0.0,
              np.zeros((0, 2, 3)), np.zeros(0), np.zeros(1, dtype=np.intp), 1.0,
              np.empty_like(base))
    table = np.array([-1.0, 1.0], dtype=np.float32)
    expose(base, np.ones(1, dtype=np.float32), np.zeros_like(base), table, 1.0, 1.0, 1.0, 1,
           np.empty_like(base), np.empty(base.shape, dtype=np.uint16))


@njit(cache=True, nogil=True, fastmath=True)
def expose(scene: npt.NDArray[np.float32], kernel: npt.NDArray[np.float32],
           uniforms: npt.NDArray[np.float32], inverse_cdf: npt.NDArray[np.float32],
           read_variance_e2: float, noise_scale: float, dn_per_electron: float, max_dn: int,
           blurred: npt.NDArray[np.float32], out: npt.NDArray[np.uint16]) -> None:
    """Optics, sensor and ADC of every view: blur, shot + read noise, quantisation.

    ``scene`` (views, rows, cols) is the noise-free signal (electrons). The PSF is the
    separable ``kernel`` along rows then columns of each view, edges repeated (what
    ``scipy.ndimage.correlate1d(mode='nearest')`` computes). Noise: ``noise_scale ·
    sqrt(S + σ_read²) · z`` with ``z`` standard normal, drawn by inverse-transform sampling
    from ``uniforms`` in [0, 1) through ``inverse_cdf`` (Φ⁻¹ tabulated at ``k / n``,
    k = 0 … n, interpolated linearly; see :func:`normal_inverse_cdf`). ``blurred`` is
    scratch of the shape of ``scene``; ``out`` receives the digital numbers.
    """
    n_views, height, width = scene.shape
    taps = kernel.size
    radius = taps // 2
    n_table = inverse_cdf.size - 1
    row = np.empty(width + 2 * radius, dtype=np.float32)
    # One image row at a time, each step its own loop over the row so that it vectorises.
    signal = np.empty(width, dtype=np.float32)
    z = np.zeros(width)  # standard normal draws of the row (none without noise)
    # Index and interpolate in single precision, the table's: the loop then vectorises.
    cells = np.float32(n_table)
    last_cell = np.int32(n_table - 1)
    gain = np.float32(dn_per_electron)
    read = np.float32(read_variance_e2)
    scale = np.float32(noise_scale)
    for v in range(n_views):
        for i in range(height):
            for j in range(width):
                blurred[v, i, j] = 0.0
            for k in range(taps):
                ii = min(max(i + k - radius, 0), height - 1)
                w = kernel[k]
                for j in range(width):
                    blurred[v, i, j] += w * scene[v, ii, j]
        for i in range(height):
            for j in range(width):
                row[radius + j] = blurred[v, i, j]
            for j in range(radius):
                row[j] = blurred[v, i, 0]
                row[radius + width + j] = blurred[v, i, width - 1]
            for j in range(width):
                signal[j] = 0.0
            for k in range(taps):
                w = kernel[k]
                for j in range(width):
                    signal[j] += w * row[j + k]
            if noise_scale > 0.0:
                for j in range(width):
                    u = uniforms[v, i, j] * cells
                    cell = min(np.int32(u), last_cell)
                    lo = inverse_cdf[cell]
                    z[j] = lo + (u - np.float32(cell)) * (inverse_cdf[cell + 1] - lo)
            for j in range(width):
                s = signal[j]
                noisy = s + scale * math.sqrt(max(s, np.float32(0.0)) + read) * z[j]
                dn = int(np.rint(noisy * gain))
                out[v, i, j] = min(max(dn, 0), max_dn)


def normal_inverse_cdf(n: int = 4096) -> npt.NDArray[np.float32]:
    """Φ⁻¹ of the standard normal at ``k / n``, k = 0 … n, for :func:`expose`.

    The two end points (±∞) are replaced by the values that give each end interval the
    mean of the normal's tail beyond it (no infinite draw, the mean stays 0); the draws then
    have the normal's variance within 0.1 % and are exact inside 3.5 σ up to the linear
    interpolation (< 10⁻³ σ at n = 4096).
    """
    from scipy import special, stats

    q = special.ndtri(np.arange(n + 1) / n)
    edge = float(q[1])
    # Tail beyond the first interior point: its conditional mean is −φ(a)/Φ(a); a linear
    # segment from a to q0 has mean (a + q0) / 2, matched to it.
    tail_mean = -stats.norm.pdf(edge) / stats.norm.cdf(edge)
    q[0] = 2.0 * tail_mean - edge
    q[-1] = -q[0]
    return q.astype(np.float32)
