"""Render what the two cameras of the rig see: back-lit catheter, translucent clot, opaque robot.

Two orthogonal views share one camera model (:class:`~clot_ros.camera.config.CameraConfig`):

- ``side``: camera on −y looking along +y at the xz-plane (the paper's Basler). Image
  columns run along +x, rows along −z (row 0 is the top, +z).
- ``top``: camera on +z looking down (−z) at the xy-plane (the paper's second camera).
  Columns run along +x, rows along −y (row 0 is +y).

In both, pixel ``(i, j)`` images the point ``x = x_left + (j + ½)·s``,
``v = v_top − (i + ½)·s`` (``v`` is z for the side view, y for the top view) with ``s`` the
object-side pixel size of the pinhole model. The projection is orthographic (weak
perspective, see the config). The signal in electrons is

    S = N · G(x, v) · T_wall(v) · exp(−μ_clot · L(x, v)) · T_robot(x, v)

with ``N`` the back light in the fluid, ``G`` the illumination gradient, ``T_wall`` the
catheter walls' transmission along the ray, ``L`` the chord length of the ray through the clot
(projected from the clot's polar grid, sub-pixel exact along x) and ``T_robot`` the robot's
anti-aliased silhouette. Then the optics blur it (Gaussian PSF), the sensor adds shot and read
noise and the ADC quantises it.
"""

from dataclasses import dataclass
import math
from typing import cast

import numpy as np
import numpy.typing as npt

from clot_ros.camera.config import CameraConfig
from clot_ros.camera.raster import expose, normal_inverse_cdf, rasterise
from clot_ros.physics.clot_geometry import ClotShape
from clot_ros.rig.frames import view_image_axes

FloatArray = npt.NDArray[np.float64]
VIEWS = ('side', 'top')
# Catheter-frame axes (x, y, z = 0, 1, 2) along each view's image columns and rows: the
# optical frames' x and y (clot_ros.rig.frames).
_VIEW_AXES = {name: view_image_axes(name) for name in VIEWS}
_INVERSE_CDF = normal_inverse_cdf()
# The robot's segments when there is none: no ends, no radii.
_NO_ROBOT = (np.zeros((0, 2, 3)), np.zeros(0))


@dataclass(frozen=True)
class RobotPose:
    """Head centre (m, frame ``catheter``) and unit vector of the body x axis (toward tail)."""

    position_m: FloatArray
    axis: FloatArray

    @classmethod
    def from_quaternion(cls, position_m: npt.ArrayLike, xyzw: npt.ArrayLike) -> 'RobotPose':
        """Return the pose of a robot at ``position_m`` rotated by quaternion (x, y, z, w)."""
        x, y, z, w = (float(c) for c in np.asarray(xyzw, dtype=np.float64))
        norm = np.sqrt(x * x + y * y + z * z + w * w)
        if not np.isfinite(norm) or norm == 0.0:
            raise ValueError('robot orientation quaternion is zero or not finite')
        x, y, z, w = x / norm, y / norm, z / norm, w / norm
        # First column of the rotation matrix: the body x axis in the catheter frame.
        axis = np.array([1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z),
                         2.0 * (x * z - w * y)])
        position = np.asarray(position_m, dtype=np.float64)
        if position.shape != (3,) or not np.all(np.isfinite(position)):
            raise ValueError('robot position must be 3 finite numbers')
        return cls(position_m=position, axis=axis)


@dataclass(frozen=True)
class ViewGeometry:
    """Where the ROI of one view lies in the catheter frame."""

    name: str
    x_left_m: float  # x of the left edge of column 0
    v_top_m: float  # transverse coordinate (z or y) of the top edge of row 0
    pixel_m: float
    width_px: int
    height_px: int

    @property
    def centre_x_m(self) -> float:
        """Catheter x of the ROI's centre (where its optical frame looks from)."""
        return self.x_left_m + 0.5 * self.width_px * self.pixel_m

    def column_centres_m(self) -> FloatArray:
        return self.x_left_m + (np.arange(self.width_px, dtype=np.float64) + 0.5) * self.pixel_m

    def row_centres_m(self) -> FloatArray:
        return self.v_top_m - (np.arange(self.height_px, dtype=np.float64) + 0.5) * self.pixel_m

    def to_pixel(self, x_m: FloatArray, v_m: FloatArray) -> tuple[FloatArray, FloatArray]:
        """Continuous (column, row) of points, pixel centres at integers."""
        return ((x_m - self.x_left_m) / self.pixel_m - 0.5,
                (self.v_top_m - v_m) / self.pixel_m - 0.5)


def view_geometries(cfg: CameraConfig, x_left_m: float) -> dict[str, ViewGeometry]:
    """Both views' ROIs: left edge at ``x_left_m``, centred on the catheter axis."""
    half_height = 0.5 * cfg.height_px * cfg.pixel_size_m
    return {name: ViewGeometry(name, float(x_left_m), half_height, cfg.pixel_size_m,
                               cfg.width_px, cfg.height_px) for name in VIEWS}


def roi_left_for_clot(cfg: CameraConfig, x_back_m: float) -> float:
    """Left edge of the ROI that puts the clot's rear face ``rear_margin_m`` from the right."""
    return float(x_back_m + cfg.rear_margin_m - cfg.width_px * cfg.pixel_size_m)


@dataclass(frozen=True)
class RayTable:
    """Ray samples of one view through the lumen: image row, clot grid cell, length (m)."""

    rows: npt.NDArray[np.intp]
    cells: npt.NDArray[np.intp]
    weight_m: FloatArray
    row_lo: int
    row_hi: int  # rows row_lo … row_hi − 1 cross the lumen


def _ray_table(view: ViewGeometry, edges: FloatArray, n_sectors: int,
               n_samples: int) -> RayTable:
    radius = float(edges[-1])
    v = view.row_centres_m()
    in_lumen = np.flatnonzero(np.abs(v) < radius)
    if in_lumen.size == 0:
        empty = np.zeros(0, dtype=np.intp)
        return RayTable(empty, empty, np.zeros(0), 0, 0)
    du = 2.0 * radius / n_samples
    u = -radius + (np.arange(n_samples) + 0.5) * du
    vv, uu = np.meshgrid(v[in_lumen], u, indexing='ij')
    rows = np.broadcast_to(in_lumen[:, None], vv.shape)
    # Side view: ray along y at height z = v. Top view: ray along z at y = v.
    y, z = (uu, vv) if view.name == 'side' else (vv, uu)
    r = np.hypot(y, z)
    inside = r < radius
    ring = np.clip(np.searchsorted(edges, r[inside], side='right') - 1, 0, edges.size - 2)
    theta = np.mod(np.arctan2(z[inside], y[inside]), 2.0 * np.pi)
    sector = np.clip((theta * n_sectors / (2.0 * np.pi)).astype(np.intp), 0, n_sectors - 1)
    row_lo, row_hi = int(in_lumen[0]), int(in_lumen[-1]) + 1
    return RayTable(rows=(rows[inside] - row_lo).astype(np.intp),
                     cells=(ring * n_sectors + sector).astype(np.intp),
                     weight_m=np.full(int(inside.sum()), du), row_lo=row_lo, row_hi=row_hi)


def clot_chord_m(view: ViewGeometry, table: RayTable, shape: ClotShape) -> FloatArray:
    """Chord length (m) through the clot of every ray of rows ``row_lo … row_hi − 1``.

    The clot spans ``[x_front, x_back]`` along x in each grid cell; a pixel column covers
    ``[x_left + j·s, x_left + (j + 1)·s]``. Each ray sample adds its length, weighted by the
    covered fraction of each column, through a difference array along x (exact sub-pixel
    coverage, O(samples + pixels)).
    """
    n_rows, width = table.row_hi - table.row_lo, view.width_px
    stride = width + 2
    front = shape.x_front_m.ravel()[table.cells]
    start = np.clip((front - view.x_left_m) / view.pixel_m, 0.0, width)
    stop = np.clip((shape.x_back_m - view.x_left_m) / view.pixel_m, 0.0, width)
    weight = table.weight_m * (stop > start)
    j0 = np.floor(start).astype(np.intp)
    f0 = start - j0
    k0 = int(np.floor(stop))
    g0 = stop - k0
    base = table.rows * stride
    index = np.concatenate((base + j0, base + j0 + 1, base + k0, base + k0 + 1))
    values = np.concatenate((weight * (1.0 - f0), weight * f0,
                             -weight * (1.0 - g0), -weight * g0))
    diff = np.bincount(index, values, minlength=n_rows * stride).reshape(n_rows, stride)
    # Weighted, bincount sums in float64 (numpy's stubs say intp whatever the weights).
    return cast(FloatArray, np.cumsum(diff, axis=1)[:, :width])


def _robot_segments(cfg: CameraConfig, pose: RobotPose) -> tuple[FloatArray, FloatArray]:
    """3-D segments of the robot, head then neck + tail: ends (parts, 2, xyz) and radii (m)."""
    geo = cfg.robot
    # A handful of numbers, once per frame: Python floats cost less than numpy calls on them
    # (and round the same: ``norm`` is what ``np.linalg.norm`` computes).
    norm = math.sqrt(pose.axis.dot(pose.axis))
    axis = [a / norm for a in pose.axis.tolist()]
    # Back of the head, its front end and the tail tip, along the axis from the head's centre.
    back, head_end, tip = ([p + d * a for p, a in zip(pose.position_m.tolist(), axis)]
                           for d in (-0.5 * geo.head_length_m, 0.5 * geo.head_length_m,
                                     geo.tip_offset_m))
    return (np.array([[back, head_end], [head_end, tip]]),
            np.array([0.5 * geo.head_diameter_m, 0.5 * geo.tail_diameter_m]))


def robot_coverage(view: ViewGeometry, cfg: CameraConfig,
                   pose: RobotPose) -> list[tuple[tuple[slice, slice], FloatArray]]:
    """Anti-aliased fraction of each pixel covered by each part of the robot, on its box.

    Each cylinder projects to a rectangle (flat ends drawn square; the tail drawn as its
    opaque helix envelope). Returns ``((rows, cols), coverage in [0, 1])`` for the parts
    inside the ROI.
    """
    keep = _VIEW_AXES[view.name]
    parts = []
    for (start, end), radius_m in zip(*_robot_segments(cfg, pose)):
        a = np.array(view.to_pixel(start[keep[0]], start[keep[1]]))
        b = np.array(view.to_pixel(end[keep[0]], end[keep[1]]))
        radius = radius_m / view.pixel_m
        lo, hi = np.minimum(a, b) - radius - 1.0, np.maximum(a, b) + radius + 1.0
        c0, r0 = max(int(lo[0]), 0), max(int(lo[1]), 0)
        c1, r1 = min(int(hi[0]) + 2, view.width_px), min(int(hi[1]) + 2, view.height_px)
        if c1 <= c0 or r1 <= r0:
            continue
        d = b - a
        length = float(np.hypot(d[0], d[1]))
        tx, ty = (d / length) if length > 1e-9 else (1.0, 0.0)
        px = np.arange(c0, c1, dtype=np.float64)[None, :] - a[0]
        py = np.arange(r0, r1, dtype=np.float64)[:, None] - a[1]
        along = px * tx + py * ty
        across = np.abs(py * tx - px * ty)
        cover = (np.clip(radius + 0.5 - across, 0.0, 1.0)
                 * np.clip(np.minimum(along, length - along) + 0.5, 0.0, 1.0))
        parts.append(((slice(r0, r1), slice(c0, c1)), cover))
    return parts


def gaussian_kernel(sigma_px: float,
                    truncate: float = 3.0) -> npt.NDArray[np.float32] | None:
    """Normalised 1-D Gaussian PSF sampled at whole pixels (None for no blur)."""
    if sigma_px <= 0.0:
        return None
    radius = max(int(truncate * sigma_px + 0.5), 1)
    x = np.arange(-radius, radius + 1, dtype=np.float64)
    kernel = np.exp(-0.5 * (x / sigma_px) ** 2)
    return (kernel / kernel.sum()).astype(np.float32)


class Renderer:
    """Render both views of the rig with one camera model and one seeded noise stream."""

    def __init__(self, cfg: CameraConfig, x_left_m: float) -> None:
        self.cfg = cfg
        self.views = view_geometries(cfg, x_left_m)
        self._rng = np.random.default_rng(cfg.seed)
        self._tables: dict[tuple[bytes, int], dict[str, RayTable]] = {}
        self._merged: dict[tuple[bytes, int, tuple[str, ...]], RayTable | None] = {}
        self._base = {name: self._background_e(view) for name, view in self.views.items()}
        self._view_stacks: dict[tuple[str, ...], tuple[npt.NDArray[np.float32],
                                                       npt.NDArray[np.intp]]] = {}
        # No blur is a one-tap kernel (the compiled exposure always convolves).
        kernel = gaussian_kernel(cfg.blur_sigma_px)
        self._kernel = np.ones(1, dtype=np.float32) if kernel is None else kernel
        self._inverse_cdf = _INVERSE_CDF
        self._uniforms = np.empty((0, 0, 0), dtype=np.float32)
        self._blurred = self._uniforms

    def _background_e(self, view: ViewGeometry) -> npt.NDArray[np.float32]:
        """Back light through fluid and walls, no clot, no robot (electrons)."""
        cfg = self.cfg
        x = view.column_centres_m()
        v = view.row_centres_m()
        x_mid = view.x_left_m + 0.5 * view.width_px * view.pixel_m
        half_w = 0.5 * view.width_px * view.pixel_m
        half_h = 0.5 * view.height_px * view.pixel_m
        gain = ((1.0 + 0.5 * cfg.illumination_gradient_v * v / half_h)[:, None]
                * (1.0 + 0.5 * cfg.illumination_gradient_x * (x - x_mid) / half_w)[None, :])
        r_in = cfg.catheter_inner_radius_m
        r_out = r_in + cfg.catheter_wall_thickness_m
        wall_chord = 2.0 * (np.sqrt(np.clip(r_out ** 2 - v ** 2, 0.0, None))
                            - np.sqrt(np.clip(r_in ** 2 - v ** 2, 0.0, None)))
        wall = np.exp(-cfg.wall_attenuation_per_m * wall_chord)[:, None]
        return (cfg.exposure_fill * cfg.full_well_e * gain * wall).astype(np.float32)

    def ray_table(self, shape: ClotShape, name: str) -> RayTable:
        """Return the rays of view ``name`` through the clot grid of ``shape`` (cached)."""
        key = (shape.ring_edges_m.tobytes(), shape.n_sectors)
        if key not in self._tables:
            if len(self._tables) > 8:
                self._tables.clear()
                self._merged.clear()
            self._tables[key] = {
                n: _ray_table(v, shape.ring_edges_m, shape.n_sectors, self.cfg.ray_samples)
                for n, v in self.views.items()}
        return self._tables[key][name]

    def _merged_table(self, shape: ClotShape,
                      names: tuple[str, ...]) -> RayTable | None:
        """Return the views' ray tables stacked (view k's rows from k·n_rows), or None."""
        key = (shape.ring_edges_m.tobytes(), shape.n_sectors, names)
        if key not in self._merged:
            tables = [self.ray_table(shape, name) for name in names]
            first = tables[0]
            if any((t.row_lo, t.row_hi) != (first.row_lo, first.row_hi) for t in tables) \
                    or first.row_hi <= first.row_lo:
                self._merged[key] = None
            else:
                rows = first.row_hi - first.row_lo
                self._merged[key] = RayTable(
                    rows=np.concatenate([t.rows + k * rows for k, t in enumerate(tables)]),
                    cells=np.concatenate([t.cells for t in tables]),
                    weight_m=np.concatenate([t.weight_m for t in tables]),
                    row_lo=first.row_lo, row_hi=first.row_hi)
        return self._merged[key]

    def _view_stack(self, names: tuple[str, ...]) -> tuple[npt.NDArray[np.float32],
                                                         npt.NDArray[np.intp]]:
        """Return the views' background (views, rows, cols) and row axes, kept per tuple."""
        if names not in self._view_stacks:
            self._view_stacks[names] = (
                np.stack([self._base[n] for n in names]),
                np.array([_VIEW_AXES[n][1] for n in names], dtype=np.intp))
        return self._view_stacks[names]

    def scene_e(self, shape: ClotShape | None, pose: RobotPose | None,
                density: float = 1.0,
                names: tuple[str, ...] = VIEWS) -> npt.NDArray[np.float32]:
        """Noise-free, unblurred signal of the views ``names``, (views, rows, cols), electrons.

        One compiled call (:func:`clot_ros.camera.raster.rasterise`); the numpy path
        (:meth:`signal_e`) gives the same result and serves unusual grids.
        """
        table = None if shape is None else self._merged_table(shape, names)
        if shape is not None and table is None:
            return np.stack([self.signal_e(name, shape, pose, density) for name in names])
        view = self.views[names[0]]
        base, across_axes = self._view_stack(names)
        out = np.empty_like(base)
        if table is None:
            empty = np.zeros(0, dtype=np.intp)
            rows, cells, weights, row_lo, n_rows = empty, empty, np.zeros(0), 0, 1
            front, x_back = np.zeros(1), 0.0
        else:
            assert shape is not None  # a table is only made for a shape
            rows, cells, weights = table.rows, table.cells, table.weight_m
            row_lo, n_rows = table.row_lo, table.row_hi - table.row_lo
            front, x_back = shape.x_front_m.ravel(), shape.x_back_m
        ends, radii = _NO_ROBOT if pose is None else _robot_segments(self.cfg, pose)
        rasterise(base, front, float(x_back), rows, cells, weights, row_lo, n_rows,
                  view.x_left_m, view.v_top_m, view.pixel_m,
                  self.cfg.clot_attenuation_per_m * density, ends, radii, across_axes,
                  1.0 - self.cfg.robot_transmittance, out)
        return out

    def signal_e(self, name: str, shape: ClotShape | None, pose: RobotPose | None,
                 density: float = 1.0) -> npt.NDArray[np.float32]:
        """Noise-free, unblurred signal of one view (electrons), numpy path."""
        view = self.views[name]
        signal = self._base[name].copy()
        if shape is not None:
            table = self.ray_table(shape, name)
            if table.row_hi > table.row_lo:
                chord = clot_chord_m(view, table, shape)
                mu = np.float32(-self.cfg.clot_attenuation_per_m * density)
                signal[table.row_lo:table.row_hi] *= np.exp(mu * chord.astype(np.float32))
        if pose is not None:
            opacity = 1.0 - self.cfg.robot_transmittance
            for box, cover in robot_coverage(view, self.cfg, pose):
                signal[box] *= (1.0 - opacity * cover).astype(np.float32)
        return signal

    def render(self, shape: ClotShape | None, pose: RobotPose | None,
               names: tuple[str, ...] = VIEWS) -> dict[str, npt.NDArray[np.uint16]]:
        """One frame of the views ``names``: blurred, noisy, quantised digital numbers.

        The views are one (views, height, width) stack: the scene is rasterised by one
        compiled call, then blurred (along each view's own rows and columns, never across
        views), given shot and read noise and quantised by another
        (:func:`clot_ros.camera.raster.expose`), from one seeded stream of uniform draws.
        """
        cfg = self.cfg
        density = 1.0
        if shape is not None and cfg.clot_density_jitter > 0.0 and cfg.noise_scale > 0.0:
            density = max(0.0, 1.0 + cfg.noise_scale * cfg.clot_density_jitter
                          * float(self._rng.standard_normal()))
        stack = self.scene_e(shape, pose, density, names)
        if self._uniforms.shape != stack.shape:
            self._uniforms = np.empty_like(stack)
            self._blurred = np.empty_like(stack)
        if cfg.noise_scale > 0.0:
            self._rng.random(dtype=np.float32, out=self._uniforms)
        dn = np.empty(stack.shape, dtype=np.uint16)
        expose(stack, self._kernel, self._uniforms, self._inverse_cdf,
               cfg.read_noise_e ** 2, cfg.noise_scale, 1.0 / cfg.electrons_per_dn, cfg.max_dn,
               self._blurred, dn)
        return {name: dn[i] for i, name in enumerate(names)}
