"""Geometry of the clot inside the catheter: a front surface over a polar grid.

The clot fills the catheter (radius ``R``) from its front surface ``x_front(r, θ)`` to a flat
rear face at ``x_back``. The cross-section is cut into ``n_rings`` annuli (edges
``ring_edges_m``, 0 … R) and ``n_sectors`` equal sectors; sector ``j`` spans
θ ∈ [2πj/n, 2π(j+1)/n), θ measured from +y toward +z (frame ``catheter``). A cell whose
front has reached the rear face (``x_front == x_back``) holds no clot.

This is the state the clot model (eqs. 17–18) evolves, the shape ``robot_sim`` publishes on
``/clot/shape`` and the object the virtual camera renders.
"""

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from clot_ros.units import MM3_PER_M3

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class ClotShape:
    """Clot front surface on a polar grid (all lengths in metres, frame ``catheter``)."""

    ring_edges_m: FloatArray  # (n_rings + 1,), strictly increasing, from 0 to the catheter radius
    x_front_m: FloatArray  # (n_rings, n_sectors) front surface position along x
    x_back_m: float  # rear face position along x

    def __post_init__(self) -> None:
        edges = np.asarray(self.ring_edges_m, dtype=np.float64)
        front = np.asarray(self.x_front_m, dtype=np.float64)
        if edges.ndim != 1 or edges.size < 2 or edges[0] != 0.0 or np.any(np.diff(edges) <= 0):
            raise ValueError('ring_edges_m must increase strictly from 0')
        if front.ndim != 2 or front.shape[0] != edges.size - 1 or front.shape[1] < 1:
            raise ValueError(
                f'x_front_m must have shape (n_rings={edges.size - 1}, n_sectors); '
                f'got {front.shape}')
        if not (np.all(np.isfinite(front)) and np.isfinite(self.x_back_m)):
            raise ValueError('clot shape has non-finite positions')
        if np.any(front > self.x_back_m + 1e-12):
            raise ValueError('clot front lies behind its rear face')
        object.__setattr__(self, 'ring_edges_m', edges)
        object.__setattr__(self, 'x_front_m', front)

    @classmethod
    def cylinder(cls, radius_m: float, x_front_m: float, length_m: float,
                 n_rings: int, n_sectors: int) -> 'ClotShape':
        """Return an intact cylindrical clot filling the catheter (uniform rings in area)."""
        edges = radius_m * np.sqrt(np.linspace(0.0, 1.0, n_rings + 1))
        front = np.full((n_rings, n_sectors), float(x_front_m))
        return cls(ring_edges_m=edges, x_front_m=front, x_back_m=float(x_front_m + length_m))

    @property
    def n_rings(self) -> int:
        return int(self.x_front_m.shape[0])

    @property
    def n_sectors(self) -> int:
        return int(self.x_front_m.shape[1])

    @property
    def radius_m(self) -> float:
        return float(self.ring_edges_m[-1])

    def cell_areas_m2(self) -> FloatArray:
        """Cross-section area of each cell, shape (n_rings, n_sectors)."""
        ring_areas = np.pi * np.diff(self.ring_edges_m ** 2)
        return np.repeat((ring_areas / self.n_sectors)[:, None], self.n_sectors, axis=1)

    def cell_centres_r_theta(self) -> tuple[FloatArray, FloatArray]:
        """Area-centred radius of each ring (n_rings,) and centre angle of each sector."""
        r_in, r_out = self.ring_edges_m[:-1], self.ring_edges_m[1:]
        radius = np.sqrt(0.5 * (r_in ** 2 + r_out ** 2))
        theta = 2.0 * np.pi * (np.arange(self.n_sectors) + 0.5) / self.n_sectors
        return radius, theta

    def cell_centres_yz_m(self) -> tuple[FloatArray, FloatArray]:
        """Return y and z of each cell centre, each of shape (n_rings, n_sectors)."""
        radius, theta = self.cell_centres_r_theta()
        return radius[:, None] * np.cos(theta)[None, :], radius[:, None] * np.sin(theta)[None, :]

    def thickness_m(self) -> FloatArray:
        """Clot length along x in each cell (0 where the clot is gone)."""
        return self.x_back_m - self.x_front_m

    def volume_mm3(self) -> float:
        return float(np.sum(self.thickness_m() * self.cell_areas_m2()) * MM3_PER_M3)
