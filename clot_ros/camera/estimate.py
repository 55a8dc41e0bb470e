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


def _grow(mask: npt.NDArray[np.bool_], px: int) -> npt.NDArray[np.bool_]:
    """Dilate ``mask`` by ``px`` pixels (square structuring element)."""
    if px <= 0:
        return mask
    return ndimage.maximum_filter(mask, size=2 * px + 1)


def _bounding_box(mask: npt.NDArray[np.bool_], pad: int) -> tuple[slice, slice] | None:
    rows = np.flatnonzero(mask.any(axis=1))
    if rows.size == 0:
        return None
    cols = np.flatnonzero(mask.any(axis=0))
    return (slice(max(int(rows[0]) - pad, 0), int(rows[-1]) + pad + 1),
            slice(max(int(cols[0]) - pad, 0), int(cols[-1]) + pad + 1))


def _fill_hidden(tau: npt.NDArray[np.float32], robot: npt.NDArray[np.bool_],
                 clot: npt.NDArray[np.bool_]) -> tuple[npt.NDArray[np.float32],
                                                       npt.NDArray[np.bool_]]:
    """τ with robot pixels filled from the nearest visible pixel when that one is clot.

    Returns the filled τ (0 where the robot hides only fluid) and the filled pixels. A
    column-wise linear interpolation across the robot was tried too; it overestimates more,
    because the robot sits in the deepest (thinnest) part of the crater it rubs.
    """
    tau_used = np.where(robot, np.float32(0.0), tau)
    filled = np.zeros_like(clot)
    box = _bounding_box(robot, 1)
    if box is None:
        return tau_used, filled
    hidden = robot[box]
    # Index of the nearest pixel the robot does not hide, for every hidden pixel.
    near_r, near_c = ndimage.distance_transform_edt(hidden, return_distances=False,
                                                    return_indices=True)
    from_clot = clot[box][near_r, near_c] & hidden
    filled[box] = from_clot
    tau_box = tau_used[box]
    tau_box[from_clot] = tau[box][near_r, near_c][from_clot]
    return tau_used, filled


# Connectivity inside each view of a (views, rows, cols) stack, none across views.
_IN_VIEW = np.zeros((3, 3, 3), dtype=bool)
_IN_VIEW[1] = ndimage.generate_binary_structure(2, 1)


def segment_views(dn: npt.NDArray[np.uint16], flat: npt.NDArray[np.float32],
                  cfg: EstimatorConfig) -> list[ViewMeasurement]:
    """Segment the clot in a (views, rows, cols) stack of images (module docstring).

    Every operation runs once on the whole stack; structuring elements and connectivity are
    confined to each view. Raises NoClotInView naming the first view without a clot.
    """
    n_views = dn.shape[0]
    tau_full = optical_depth(dn, flat)
    dark = tau_full > cfg.clot_optical_depth
    for i in range(n_views):
        if not dark[i].any():
            raise NoClotInView(f'no clot pixels in view {i}')
    # Work on the box of everything darker than the fluid (clot and robot) in any view,
    # padded so the morphology sees the same neighbourhood as on the whole image.
    pad = max(cfg.opening_px, cfg.closing_px) // 2 + max(cfg.robot_margin_px, cfg.rim_px) + 1
    box = _bounding_box(dark.any(axis=0), pad)
    assert box is not None
    tau = tau_full[:, box[0], box[1]]
    robot = tau > cfg.robot_optical_depth
    robot_box = _bounding_box(robot.any(axis=0), cfg.robot_margin_px + 2)
    if robot_box is not None:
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
    kept = (tau > cfg.clot_optical_depth) & ~robot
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
    out = []
    for i in range(n_views):
        sizes = np.bincount(labels[i].ravel(), minlength=n_labels + 1)
        sizes[0] = 0
        if not sizes.any():
            raise NoClotInView(f'no clot left in view {i} after morphological filtering')
        clot = labels[i] == int(np.argmax(sizes))
        tau_used, filled = _fill_hidden(tau[i], robot[i], clot)
        mask = clot | filled
        # Integrate over the whole box (the blurred rim and sub-threshold edges count; fluid
        # and walls add only zero-mean noise) except the other components and their rims.
        if np.count_nonzero(sizes) > 1:
            tau_used[_grow(kept[i] & ~clot, cfg.rim_px)] = 0.0
        out.append(ViewMeasurement(
            optical_depth_sum=float(tau_used.sum()), box=box, shape=dn.shape[1:],
            clot_box=mask, robot_box=robot[i], filled_px=int(np.count_nonzero(filled))))
    return out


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
    _flat_stacks: dict[tuple[str, ...], npt.NDArray[np.float32]] = field(default_factory=dict)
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
        if names not in self._flat_stacks:
            self._flat_stacks[names] = np.stack([self.flat[n] for n in names])
        meas = segment_views(np.stack([frames[n] for n in names]), self._flat_stacks[names],
                             self.cfg)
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
