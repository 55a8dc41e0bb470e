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

import numpy as np
import numpy.typing as npt
from scipy import ndimage

from clot_ros.camera.config import CATHETER_INNER_RADIUS_M, CLOT_LENGTH_M, EstimatorConfig

M3_TO_MM3 = 1e9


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


def _fill_hidden(tau: npt.NDArray[np.float32], robot: npt.NDArray[np.bool_],
                 clot: npt.NDArray[np.bool_],
                 region: tuple[slice, slice] | None) -> tuple[npt.NDArray[np.float32],
                                                              npt.NDArray[np.bool_]]:
    """τ with robot pixels filled from the nearest visible pixel when that one is clot.

    On a (views, rows, cols) stack; ``region`` (rows, cols) holds every robot pixel of every
    view with a one-pixel border of visible ones. Returns the filled τ (0 where the robot
    hides only fluid) and the filled pixels. A column-wise linear interpolation across the
    robot was tried too; it overestimates more, because the robot sits in the deepest
    (thinnest) part of the crater it rubs.
    """
    tau_used = np.where(robot, np.float32(0.0), tau)
    filled = np.zeros_like(clot)
    if region is None:
        return tau_used, filled
    for i in range(robot.shape[0]):
        # This view's robot pixels with a one-pixel border, inside ``region``.
        hidden_region = robot[i][region]
        rows = _extent(hidden_region.any(axis=1))
        if rows is None:
            continue
        cols = _extent(hidden_region.any(axis=0))
        r0, c0 = region[0].start + rows[0], region[1].start + cols[0]
        box = (slice(max(r0 - 1, 0), region[0].start + rows[1] + 1),
               slice(max(c0 - 1, 0), region[1].start + cols[1] + 1))
        hidden = robot[i][box]
        # Index of the nearest pixel the robot does not hide, for every hidden pixel.
        near_r, near_c = ndimage.distance_transform_edt(hidden, return_distances=False,
                                                        return_indices=True)
        from_clot = clot[i][box][near_r, near_c] & hidden
        filled[i][box] = from_clot
        tau_box = tau_used[i][box]
        tau_box[from_clot] = tau[i][box][near_r, near_c][from_clot]
    return tau_used, filled


# Connectivity inside each view of a (views, rows, cols) stack, none across views.
_IN_VIEW = np.zeros((3, 3, 3), dtype=bool)
_IN_VIEW[1] = ndimage.generate_binary_structure(2, 1)


def _extent(flags: npt.NDArray[np.bool_]) -> tuple[int, int] | None:
    """First and one-past-last index where ``flags`` (1-D) is set, or None."""
    where = np.flatnonzero(flags)
    return None if where.size == 0 else (int(where[0]), int(where[-1]) + 1)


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
    present = dark.any(axis=(1, 2))
    for i in range(n_views):
        if not present[i]:
            raise NoClotInView(f'no clot pixels in view {i}')
    # Work on the box of everything darker than the fluid (clot and robot) in any view,
    # padded so the morphology sees the same neighbourhood as on the whole image.
    pad = max(cfg.opening_px, cfg.closing_px) // 2 + max(cfg.robot_margin_px, cfg.rim_px) + 1
    (r0, r1), (c0, c1) = _extent(dark.any(axis=(0, 2))), _extent(dark.any(axis=(0, 1)))
    height, width = dn.shape[1:]
    box = (slice(max(r0 - pad, 0), min(r1 + pad, height)),
           slice(max(c0 - pad, 0), min(c1 + pad, width)))
    tau = dn[:, box[0], box[1]].astype(np.float32)
    np.maximum(tau, np.float32(0.5), out=tau)
    np.divide(flat[:, box[0], box[1]], tau, out=tau)
    np.log(tau, out=tau)  # optical depth, as optical_depth()
    robot = tau > cfg.robot_optical_depth
    rows = _extent(robot.any(axis=(0, 2)))
    fill_region = None
    if rows is not None:
        cols = _extent(robot.any(axis=(0, 1)))
        grow = cfg.robot_margin_px + 2
        bh, bw = tau.shape[1:]
        robot_box = (slice(max(rows[0] - grow, 0), min(rows[1] + grow, bh)),
                     slice(max(cols[0] - grow, 0), min(cols[1] + grow, bw)))
        fill_region = (slice(max(robot_box[0].start - 1, 0), min(robot_box[0].stop + 1, bh)),
                       slice(max(robot_box[1].start - 1, 0), min(robot_box[1].stop + 1, bw)))
        region = (slice(None), *robot_box)
        # Hysteresis: grow the opaque cores into connected pixels above the low threshold
        # (a thin, blurred tail may not reach the high one everywhere).
        low = tau[region] > cfg.robot_optical_depth_low
        labels, n_low = ndimage.label(low, structure=_IN_VIEW)
        cores = np.zeros(n_low + 1, dtype=bool)
        cores[labels[robot[region]]] = True
        cores[0] = False
        grown = cores[labels]
        if cfg.robot_margin_px > 0:
            size = (1, 2 * cfg.robot_margin_px + 1, 2 * cfg.robot_margin_px + 1)
            grown = ndimage.maximum_filter(grown, size=size)
        robot[region] = grown
    kept = tau > cfg.clot_optical_depth
    kept &= ~robot
    # Opening then closing with square structuring elements (separable 1-D passes).
    if cfg.opening_px > 1:
        size = (1, cfg.opening_px, cfg.opening_px)
        kept = ndimage.maximum_filter(ndimage.minimum_filter(kept, size=size), size=size)
    if cfg.closing_px > 1:
        size = (1, cfg.closing_px, cfg.closing_px)
        kept = ndimage.minimum_filter(ndimage.maximum_filter(kept, size=size), size=size)
        kept &= ~robot
    # Components of clot and robot together: a robot lying across the clot in the image cuts
    # it in parts that are still one clot; fragments away from both stay apart.
    labels, n_labels = ndimage.label(kept | robot, structure=_IN_VIEW)
    labels[~kept] = 0
    largest = np.zeros((n_views, 1, 1), dtype=labels.dtype)
    others = False
    for i in range(n_views):
        sizes = np.bincount(labels[i].ravel(), minlength=n_labels + 1)
        sizes[0] = 0
        if not sizes.any():
            raise NoClotInView(f'no clot left in view {i} after morphological filtering')
        largest[i] = np.argmax(sizes)
        others = others or np.count_nonzero(sizes) > 1
    clot = labels == largest
    tau_used, filled = _fill_hidden(tau, robot, clot, fill_region)
    mask = clot | filled
    # Integrate over the whole box (the blurred rim and sub-threshold edges count; fluid
    # and walls add only zero-mean noise) except the other components and their rims.
    if others:
        rest = kept & ~clot
        if cfg.rim_px > 0:
            rest = ndimage.maximum_filter(rest, size=(1, 2 * cfg.rim_px + 1,
                                                      2 * cfg.rim_px + 1))
        tau_used[rest] = 0.0
    sums = tau_used.sum(axis=(1, 2), dtype=np.float64)
    n_filled = np.count_nonzero(filled, axis=(1, 2))
    return [ViewMeasurement(optical_depth_sum=float(sums[i]), box=box, shape=dn.shape[1:],
                            clot_box=mask[i], robot_box=robot[i], filled_px=int(n_filled[i]))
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
        meas = segment_views(np.stack([frames[n] for n in names]), flat, self.cfg, dark_below)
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
        return float(np.mean([cal.gains[n] * m.optical_depth_sum for n, m in meas.items()]))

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
            pixel_scale_v_m={n: 2.0 * CATHETER_INNER_RADIUS_M / max(d, 1.0)
                             for n, d in diam_px.items()})
