"""Clot volume from the two views: morphological segmentation, Beer–Lambert integral, calibration.

Per view (:func:`segment_view`):

1. Optical depth against the flat field (back light + walls, no clot): ``τ = ln(F / I)``.
2. The robot is opaque: cores ``τ > robot_optical_depth`` grown by hysteresis into connected
   pixels ``τ > robot_optical_depth_low``, then by ``robot_margin_px`` over its blurred edge.
3. Clot candidates: ``τ > clot_optical_depth`` outside the robot; a binary opening (noise
   specks, thin bridges), optionally a binary closing (pinholes), then the largest
   connected component, connectivity taken through the robot (a robot lying across the
   clot in the image cuts it into parts that are one clot).
4. Where the robot hides the clot, τ is filled from the nearest visible pixel (Euclidean
   distance transform) when that pixel is clot, else left empty (the robot is in fluid).
5. The clot's optical-depth integral over the mask grown by ``rim_px``: ``Σ τ``. By
   Beer–Lambert ``Σ τ · s² = μ · V``, whatever the front's shape, concave craters included.

:class:`VolumeEstimator` calibrates ``V = k · Σ τ`` per view on the first frames against the
clot's known initial volume (as the paper calibrates each clot), then averages both views.
The ``silhouette`` method instead integrates elliptic disks of the two silhouettes' extents
per column (the visual hull): exact for a flat front, blind to concavities.
"""

from dataclasses import dataclass, field
from typing import cast

import numpy as np
import numpy.typing as npt
from scipy import ndimage

from clot_ros.camera.config import EstimatorConfig

# The paper's clot (Section III: 4 mm x 7.5 mm): its known length and diameter turn the
# calibration frames' extents into the pixel scales reported on /diagnostics.
CLOT_LENGTH_M = 7.5e-3
CLOT_DIAMETER_M = 4.0e-3



class NoClotInView(ValueError):
    """The segmentation found no clot in a view."""


@dataclass(frozen=True)
class ViewMeasurement:
    """What one view's segmentation measured (masks kept on the clot's box)."""

    optical_depth_sum: float  # Σ τ over the clot (pixels)
    box: tuple[slice, slice]  # where the masks lie in the image
    shape: tuple[int, int]  # image size
    clot_box: npt.NDArray[np.bool_]  # the clot (largest component, hidden parts filled)
    robot_box: npt.NDArray[np.bool_]
    filled_px: int  # clot pixels hidden by the robot and filled

    def _full(self, part: npt.NDArray[np.bool_]) -> npt.NDArray[np.bool_]:
        full = np.zeros(self.shape, dtype=bool)
        full[self.box] = part
        return full

    @property
    def mask(self) -> npt.NDArray[np.bool_]:
        return self._full(self.clot_box)

    @property
    def robot_mask(self) -> npt.NDArray[np.bool_]:
        return self._full(self.robot_box)

    @property
    def extent_px(self) -> npt.NDArray[np.float64]:
        """Clot extent across each column: first to last clot pixel (pinholes don't count)."""
        m = self.clot_box
        first = np.argmax(m, axis=0)
        last = m.shape[0] - np.argmax(m[::-1], axis=0)
        extent = np.zeros(self.shape[1])
        extent[self.box[1]] = np.where(m.any(axis=0), last - first, 0)
        return extent


def optical_depth(dn: npt.NDArray[np.uint16],
                  flat: npt.NDArray[np.float32]) -> npt.NDArray[np.float32]:
    """``ln(F / I)`` per pixel, with dark pixels clamped to half a digital number."""
    return np.log(flat / np.maximum(dn.astype(np.float32), np.float32(0.5)))


# Connectivity inside each view of a (views, rows, cols) stack, none across views.
_IN_VIEW = np.zeros((3, 3, 3), dtype=bool)
_IN_VIEW[1] = ndimage.generate_binary_structure(2, 1)
# Axes of the rows and the columns of a (views, rows, cols) stack.
_ROWS, _COLS = 1, 2
# First and one-past-last row, then column, where a mask is set.
Extents = tuple[tuple[int, int], tuple[int, int]]


def _any(mask: npt.NDArray[np.bool_], axis: int | tuple[int, ...]) -> npt.NDArray[np.bool_]:
    """Return ``mask.any(axis)`` of a mask with more axes than ``axis`` names (an array)."""
    # Fewer axes reduced than the array has: an array, never the np.bool that numpy's stubs
    # also allow (they do not know the number of dimensions).
    return cast(npt.NDArray[np.bool_], mask.any(axis=axis))


def _extent(flags: npt.NDArray[np.bool_]) -> tuple[int, int] | None:
    """First and one-past-last index where ``flags`` (1-D) is set, or None."""
    where = flags.nonzero()[0]
    return (int(where[0]), int(where[-1]) + 1) if where.size else None


def _extents(mask: npt.NDArray[np.bool_]) -> Extents | None:
    """Rows and columns holding set pixels of a (views, rows, cols) mask (None: none)."""
    rows = _extent(_any(mask, (0, _COLS)))
    if rows is None:
        return None
    cols = _extent(_any(mask, (0, _ROWS)))
    assert cols is not None
    return rows, cols


def _box(extents: Extents, pad: int, shape: tuple[int, ...]) -> tuple[slice, slice]:
    """(rows, cols) slices of ``extents`` padded by ``pad`` pixels, clipped to ``shape``."""
    (r0, r1), (c0, c1) = extents
    return (slice(max(r0 - pad, 0), min(r1 + pad, shape[0])),
            slice(max(c0 - pad, 0), min(c1 + pad, shape[1])))


def _square_filter(mask: npt.NDArray[np.bool_], size: int, grow: bool) -> None:
    """Dilate (``grow``) or erode ``mask`` in place by a ``size`` square within each view.

    Two 1-D passes (the square is separable): ``ndimage.maximum_filter`` /
    ``minimum_filter`` with ``size=(1, size, size)``, without their per-call set-up (an
    output array given costs less than one made by name of its dtype).
    """
    pass_1d = ndimage.maximum_filter1d if grow else ndimage.minimum_filter1d
    along_rows = np.empty_like(mask)
    pass_1d(mask, size, axis=_ROWS, output=along_rows)
    pass_1d(along_rows, size, axis=_COLS, output=mask)


def _reach(size: int) -> int:
    """Return how far a square filter of ``size`` pixels reaches from its centre, either way."""
    return size // 2


def _robot_mask(tau: npt.NDArray[np.float32], cfg: EstimatorConfig) -> tuple[
        npt.NDArray[np.bool_], tuple[slice, slice] | None]:
    """Return the robot in a (views, rows, cols) stack of τ and a (rows, cols) box holding it.

    Opaque cores ``τ > robot_optical_depth``, grown by hysteresis into the connected pixels
    ``τ > robot_optical_depth_low`` (a thin, blurred tail may not reach the high threshold
    everywhere), then by ``robot_margin_px``, all within ``robot_margin_px + 2`` pixels of
    the cores' box. The returned box holds the robot with a one-pixel border; it is None
    when there is no robot.
    """
    robot = tau > cfg.robot_optical_depth
    cores = _extents(robot)
    if cores is None:
        return robot, None
    grow = cfg.robot_margin_px + 2
    region = (slice(None), *_box(cores, grow, tau.shape[1:]))
    labels, n_low = ndimage.label(tau[region] > cfg.robot_optical_depth_low,
                                  structure=_IN_VIEW)
    has_core = np.zeros(n_low + 1, dtype=bool)
    has_core[labels[robot[region]]] = True  # cores lie above the low threshold: never label 0
    grown = has_core[labels]
    if cfg.robot_margin_px > 0:
        _square_filter(grown, 2 * cfg.robot_margin_px + 1, grow=True)
    robot[region] = grown
    return robot, _box(cores, grow + 1, tau.shape[1:])


def _open_and_close(kept: npt.NDArray[np.bool_],
                    cfg: EstimatorConfig) -> tuple[slice, slice] | None:
    """Open, then close ``kept`` (views, rows, cols) in place with square elements.

    Only on the box of its set pixels, padded by what the filters reach: outside it the
    result is empty as on the whole image, and inside it identical. Returns that (rows,
    cols) box, which holds every pixel left set (None when none is set).
    """
    opening = cfg.opening_px if cfg.opening_px > 1 else 0
    closing = cfg.closing_px if cfg.closing_px > 1 else 0
    extents = _extents(kept)
    if extents is None:
        return None
    # The closing's erosion sees the dilation's reach beyond the mask and its own beyond that.
    box = _box(extents, _reach(opening) + 2 * _reach(closing), kept.shape[1:])
    part = kept[:, box[0], box[1]]
    if opening:
        _square_filter(part, opening, grow=False)
        _square_filter(part, opening, grow=True)
    if closing:
        _square_filter(part, closing, grow=True)
        _square_filter(part, closing, grow=False)
    return box


def _overlap(a: tuple[slice, slice], b: tuple[slice, slice]) -> bool:
    """Tell whether two (rows, cols) boxes share a pixel."""
    return all(p.start < q.stop and q.start < p.stop for p, q in zip(a, b))


def _robot_only(labels: npt.NDArray[np.int32], n_labels: int, kept: npt.NDArray[np.bool_],
                robot: npt.NDArray[np.bool_], region: tuple[slice, slice] | None) -> int:
    """Count the components of clot and robot that hold robot pixels but no clot pixel.

    A component holding both has a clot pixel next to a robot pixel, so within ``region``
    (every robot pixel with a one-pixel border): only that region is looked at. None: no
    robot pixel lies next to a clot pixel.
    """
    if region is None:
        return 0
    where = (slice(None), *region)
    near = labels[where]
    robot_only = np.zeros(n_labels + 1, dtype=bool)
    robot_only[near[robot[where]]] = True
    robot_only[near[kept[where]]] = False
    return int(np.count_nonzero(robot_only))


def _fill_hidden(tau: npt.NDArray[np.float32], robot: npt.NDArray[np.bool_],
                 mask: npt.NDArray[np.bool_], region: tuple[slice, slice]) -> list[int]:
    """Fill τ under the robot from the nearest visible pixel when that one is clot.

    On a (views, rows, cols) stack, in place: ``mask`` (the clot) gains the filled pixels,
    τ becomes 0 where the robot hides only fluid. ``region`` (rows, cols) holds every robot
    pixel of every view with a one-pixel border of visible ones. Returns the number of
    filled pixels per view. A column-wise linear interpolation across the robot was tried
    too; it overestimates more, because the robot sits in the deepest (thinnest) part of
    the crater it rubs.
    """
    n_filled = [0] * robot.shape[0]
    for i in range(robot.shape[0]):
        in_region = robot[i:i + 1, region[0], region[1]]
        extents = _extents(in_region)
        if extents is None:
            continue
        # This view's robot pixels with a one-pixel border (in ``region``).
        part = _box(extents, 1, in_region.shape[1:])
        box = (slice(region[0].start + part[0].start, region[0].start + part[0].stop),
               slice(region[1].start + part[1].start, region[1].start + part[1].stop))
        hidden = robot[i][box]
        # Index of the nearest pixel the robot does not hide, for every pixel (itself when
        # visible, so that visible pixels keep their τ below).
        near_r, near_c = ndimage.distance_transform_edt(hidden, return_distances=False,
                                                        return_indices=True)
        mask_box = mask[i][box]
        filled = mask_box[near_r, near_c]
        filled &= hidden
        tau_box = tau[i][box]
        # Visible and filled pixels take τ at their nearest visible pixel, the others (fluid
        # behind the robot) 0.
        np.multiply(tau_box[near_r, near_c], filled | ~hidden, out=tau_box)
        mask_box |= filled
        n_filled[i] = int(np.count_nonzero(filled))
    return n_filled


def segment_views(dn: npt.NDArray[np.uint16], flat: npt.NDArray[np.float32],
                  cfg: EstimatorConfig,
                  dark_below: npt.NDArray[np.float32] | None = None) -> list[ViewMeasurement]:
    """Segment the clot in a (views, rows, cols) stack of images (module docstring).

    Every operation runs once on the whole stack; structuring elements and connectivity are
    confined to each view. ``dark_below`` is ``flat · exp(−clot_optical_depth)`` (the DN
    below which a pixel is a clot candidate), when the caller keeps it. Raises NoClotInView
    naming the first view without a clot.
    """
    n_views = dn.shape[0]
    if dark_below is None:
        dark_below = flat * np.float32(np.exp(-cfg.clot_optical_depth))
    # τ > clot_optical_depth ⇔ DN < F·exp(−clot_optical_depth): no logarithm outside the box.
    dark = dn < dark_below
    dark_cols = _any(dark, _ROWS)
    present = _any(dark_cols, 1)
    for i in range(n_views):
        if not present[i]:
            raise NoClotInView(f'no clot pixels in view {i}')
    # Work on the box of everything darker than the fluid (clot and robot) in any view,
    # padded so the morphology sees the same neighbourhood as on the whole image.
    pad = _reach(max(cfg.opening_px, cfg.closing_px)) + max(cfg.robot_margin_px, cfg.rim_px) + 1
    rows, cols = _extent(_any(dark, (0, _COLS))), _extent(_any(dark_cols, 0))
    assert rows is not None and cols is not None  # every view has dark pixels
    box = _box((rows, cols), pad, dn.shape[1:])
    tau = np.maximum(dn[:, box[0], box[1]], np.float32(0.5))  # float32, as optical_depth()
    np.divide(flat[:, box[0], box[1]], tau, out=tau)
    np.log(tau, out=tau)  # optical depth, as optical_depth()
    robot, robot_box = _robot_mask(tau, cfg)
    kept = tau > cfg.clot_optical_depth
    if robot_box is not None:  # no robot pixel lies outside its box
        region = (slice(None), *robot_box)
        kept[region] &= ~robot[region]
    clot_box = _open_and_close(kept, cfg)
    if cfg.closing_px > 1:
        kept &= ~robot
    has_clot = _any(kept, (1, 2))
    for i in range(n_views):
        if not has_clot[i]:
            raise NoClotInView(f'no clot left in view {i} after morphological filtering')
    assert clot_box is not None  # every view holds clot
    # Components of clot and robot together: a robot lying across the clot in the image cuts
    # it in parts that are still one clot; fragments away from both stay apart.
    if robot_box is not None and _overlap(robot_box, clot_box):
        where = (slice(None), slice(None), slice(None))
        labels, n_labels = ndimage.label(kept | robot, structure=_IN_VIEW)
        touch_box = robot_box  # where robot pixels may touch clot pixels
    else:
        # No robot pixel touches a clot pixel: the components are the clot's own.
        where = (slice(None), *clot_box)
        labels, n_labels = ndimage.label(kept[where], structure=_IN_VIEW)
        touch_box = None
    # As many components as views: one in each (each holds clot), so none is robot-only.
    others = n_labels > n_views and (
        n_labels - _robot_only(labels, n_labels, kept, robot, touch_box) > n_views)
    if others:
        np.multiply(labels, kept[where], out=labels)  # the robot's pixels do not count
        largest = np.zeros((n_views, 1, 1), dtype=labels.dtype)
        for i in range(n_views):
            sizes = np.bincount(labels[i].ravel(), minlength=n_labels + 1)
            sizes[0] = 0
            largest[i] = np.argmax(sizes)
        mask = np.zeros_like(kept)
        mask[where] = labels == largest
        rest = kept & ~mask  # the other components (the filling below adds to ``mask``)
    else:
        # Every view holds clot in exactly one component: the clot is all of it.
        mask = kept
    if touch_box is not None:
        n_filled = _fill_hidden(tau, robot, mask, touch_box)
    else:
        # No clot pixel in the robot's box: the nearest visible pixel of every hidden one (in
        # that box) is fluid, so nothing is filled and τ under the robot is 0.
        n_filled = [0] * n_views
        if robot_box is not None:
            tau_box = tau[:, robot_box[0], robot_box[1]]
            tau_box[robot[:, robot_box[0], robot_box[1]]] = 0.0
    # Integrate over the whole box (the blurred rim and sub-threshold edges count; fluid
    # and walls add only zero-mean noise) except the other components and their rims.
    if others:
        if cfg.rim_px > 0:
            rest_extents = _extents(rest)
            assert rest_extents is not None
            # The rims lie inside this box, as on the whole image.
            rim = _box(rest_extents, cfg.rim_px, rest.shape[1:])
            _square_filter(rest[:, rim[0], rim[1]], 2 * cfg.rim_px + 1, grow=True)
        tau[rest] = 0.0
    sums = tau.sum(axis=(1, 2), dtype=np.float64)
    return [ViewMeasurement(optical_depth_sum=float(sums[i]), box=box, shape=dn.shape[1:],
                            clot_box=mask[i], robot_box=robot[i], filled_px=n_filled[i])
            for i in range(n_views)]


def segment_view(dn: npt.NDArray[np.uint16], flat: npt.NDArray[np.float32],
                 cfg: EstimatorConfig) -> ViewMeasurement:
    """Segment the clot in one image (see :func:`segment_views`)."""
    return segment_views(dn[None], flat[None], cfg)[0]


@dataclass
class Calibration:
    """Per-clot calibration: gains per view and the measured pixel scale."""

    volume_mm3: float
    gains: dict[str, float]  # mm³ per unit of Σ τ, per view
    silhouette_gain: float  # mm³ per unit of the raw visual-hull sum
    pixel_scale_x_m: float  # from the clot's length in the side view
    pixel_scale_v_m: dict[str, float]  # from the clot's diameter in each view


@dataclass
class VolumeEstimator:
    """Segment each frame's two views, calibrate on the first frames, then return volumes."""

    cfg: EstimatorConfig
    flat: dict[str, npt.NDArray[np.float32]]
    calibration: Calibration | None = None
    _pending: list[dict[str, ViewMeasurement]] = field(default_factory=list)
    _flat_stacks: dict[tuple[tuple[str, ...], float],
                       tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]]] = field(
        default_factory=dict)
    _latest: dict[str, ViewMeasurement] = field(default_factory=dict)

    @staticmethod
    def flat_field(frames: list[dict[str, npt.NDArray[np.uint16]]]) -> dict[
            str, npt.NDArray[np.float32]]:
        """Average frames of the empty catheter into a flat field per view."""
        return {name: np.mean([f[name] for f in frames], axis=0).astype(np.float32)
                for name in frames[0]}

    def measure(self, frames: dict[str, npt.NDArray[np.uint16]]) -> dict[str, ViewMeasurement]:
        """Segment every view of one frame (raises NoClotInView)."""
        names = tuple(frames)
        key = (names, self.cfg.clot_optical_depth)
        if key not in self._flat_stacks:
            flat = np.stack([self.flat[n] for n in names])
            self._flat_stacks[key] = (
                flat, flat * np.float32(np.exp(-self.cfg.clot_optical_depth)))
        flat, dark_below = self._flat_stacks[key]
        # np.array stacks the equal-shaped views as np.stack would, at less set-up cost.
        meas = segment_views(np.array([frames[n] for n in names]), flat, self.cfg, dark_below)
        return dict(zip(names, meas))

    @staticmethod
    def _visual_hull(meas: dict[str, ViewMeasurement]) -> float:
        """Σ over columns of π/4 · h · w (pixels³): elliptic disks of the two silhouettes."""
        side, top = meas['side'].extent_px, meas['top'].extent_px
        return float(np.sum(0.25 * np.pi * side * top))

    def update(self, frames: dict[str, npt.NDArray[np.uint16]],
               calibration_volume_mm3: float) -> float | None:
        """Return the clot volume (mm³) seen in ``frames``; None while calibrating.

        ``frames`` may hold only some views (the top camera runs slower): the others count
        with their latest measurement. Raises NoClotInView when a view holds no clot (the
        frame is skipped).
        """
        meas = {**self._latest, **self.measure(frames)}
        self._latest = meas
        if self.calibration is None:
            self._pending.append(meas)
            if len(self._pending) < self.cfg.calibration_frames:
                return None
            self.calibration = self._calibrate(self._pending, calibration_volume_mm3)
            self._pending = []
        return self.volume_mm3(meas)

    def volume_mm3(self, meas: dict[str, ViewMeasurement]) -> float:
        cal = self.calibration
        assert cal is not None
        if self.cfg.method == 'silhouette':
            return cal.silhouette_gain * self._visual_hull(meas)
        return sum(cal.gains[n] * m.optical_depth_sum for n, m in meas.items()) / len(meas)

    def _calibrate(self, pending: list[dict[str, ViewMeasurement]],
                   volume_mm3: float) -> Calibration:
        names = pending[0].keys()
        gains = {n: volume_mm3 / float(np.mean([m[n].optical_depth_sum for m in pending]))
                 for n in names}
        hull = float(np.mean([self._visual_hull(m) for m in pending]))
        length_px = float(np.mean([np.count_nonzero(m['side'].extent_px) for m in pending]))
        diam_px = {n: float(np.mean([m[n].extent_px.max() for m in pending])) for n in names}
        return Calibration(
            volume_mm3=volume_mm3, gains=gains, silhouette_gain=volume_mm3 / hull,
            pixel_scale_x_m=CLOT_LENGTH_M / max(length_px, 1.0),
            pixel_scale_v_m={n: CLOT_DIAMETER_M / max(d, 1.0)
                             for n, d in diam_px.items()})
