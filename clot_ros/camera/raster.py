"""Compiled scene rasteriser: clot transmission and robot silhouette of every view at once.

The same computation as :func:`clot_ros.camera.render.clot_chord_m` (sub-pixel chord along
x through a difference array) and :func:`clot_ros.camera.render.robot_coverage` (anti-aliased
projected cylinders), fused into one numba loop over both views: the numpy path costs tens of
array calls per view, this one a single call. ``test/camera`` checks that both agree. Image
processing (blur, noise, segmentation) stays in scipy/numpy.
"""

import math

from numba import njit
import numpy as np
import numpy.typing as npt


@njit(cache=True)
def rasterise(base: npt.NDArray[np.float32], front: npt.NDArray[np.float64], x_back: float,
              rows: npt.NDArray[np.intp], cells: npt.NDArray[np.intp],
              weights: npt.NDArray[np.float64], row_lo: int, n_rows: int, x_left: float,
              pixel: float, mu: float, segments: npt.NDArray[np.float64], opacity: float,
              out: npt.NDArray[np.float32]) -> None:
    """Write ``base · exp(−μ·L) · T_robot`` of every view into ``out`` (views, rows, cols).

    ``rows`` index the stacked lumen rows (view k's rows are ``k·n_rows …``), ``cells`` the
    flat clot grid, ``weights`` the ray samples' lengths (m). ``segments`` is
    (views, parts, 5): start column, start row, end column, end row, radius (pixels);
    a radius ≤ 0 marks an absent part.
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
            for j in range(width):
                chord += diff[r, j]
                if chord > 0.0:
                    out[view, i, j] *= math.exp(-mu * chord)
    for view in range(segments.shape[0]):
        for part in range(segments.shape[1]):
            ac, ar, bc, br, radius = segments[view, part]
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
    """Compile (or load from numba's cache) :func:`rasterise` now rather than mid-run."""
    base = np.ones((1, 2, 2), dtype=np.float32)
    empty = np.zeros(0, dtype=np.intp)
    rasterise(base, np.zeros(1), 0.0, empty, empty, np.zeros(0), 0, 1, 0.0, 1.0, 0.0,
              np.zeros((1, 0, 5)), 1.0, np.empty_like(base))
