"""Scan-to-map refinement on the signed distance to the occupied squares: the surface an exact ray
cast ends on (:class:`~sensormodels.RayCaster`'s ``exact`` and ``marching`` return the distance
to the first blocked cell's face).

The likelihood field ([PR] Table 6.3, :class:`~sensormodels.LikelihoodFieldModel`) measures an
end point against the centres of the occupied cells, half a cell behind their faces; a pose
refined on it is biased by that much against scans of the faces (``docs/matcher_bound.md``:
4-5 cm on the Intel map at 5 cm cells, where the bound is 0.1-0.5 cm). Here an end point's
residual is its signed distance to the occupied squares themselves: outside, the distance to the
nearest point of the nearest occupied cell's square; inside, minus the distance to the nearest
free square. The candidate squares are the nearest cells, by the exact Euclidean feature
transform of the occupied (and of the free) cells (``scipy.ndimage.distance_transform_edt``), of
the 3 x 3 cells around the end point's own: the nearest centre need not hold the nearest square
(checked against brute force on random grids: exact within one cell of the squares, the
refinement's default reach; beyond, rarely, an over-estimate: 5 of 70,000 points within two
cells). The pose
minimises the sum of squared residuals within ``reach`` (Gauss-Newton): the maximum-likelihood
pose for Gaussian noise across the surface. Start it within about a cell of the answer (after
the correlative search of :class:`~sensormodels.matching.ScanMatcher`): beyond ``reach`` an end
point pulls nothing.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from scipy import ndimage

from ._validation import as_pose, positive
from .errors import InvalidArgumentError
from .grid import CellState, OccupancyGrid
from .scan import LaserScan, robot_end_points

Array = npt.NDArray[np.float64]

#: The 3 x 3 neighbourhood searched around the feature transform's nearest cell.
_AROUND = [(di, dj) for dj in (-1, 0, 1) for di in (-1, 0, 1)]


class SquareDistance:
    """The signed distance to the blocked cells' squares of ``grid`` (unknown cells blocking, as
    the ray caster's default, unless ``unknown="free"``)."""

    def __init__(self, grid: OccupancyGrid, unknown: str = "occupied") -> None:
        if unknown not in ("occupied", "free"):
            raise InvalidArgumentError(f"unknown: {unknown!r}; expected 'occupied' or 'free'")
        blocked = grid.state == CellState.OCCUPIED
        if unknown == "occupied":
            blocked |= grid.state == CellState.UNKNOWN
        if not blocked.any() or blocked.all():
            raise InvalidArgumentError("grid: needs both blocked and free cells")
        self.grid = grid
        self.blocked = blocked
        # Per cell, the row and column of the nearest blocked (and nearest free) cell.
        self._to_blocked = ndimage.distance_transform_edt(~blocked, return_indices=True)[1]
        self._to_free = ndimage.distance_transform_edt(blocked, return_indices=True)[1]

    def signed(self, points: npt.ArrayLike) -> tuple[Array, Array]:
        """Signed distances (N,) of world points (N, 2) and their gradients (N, 2)."""
        p = np.asarray(points, dtype=float).reshape(-1, 2)
        g = self.grid
        i = np.clip(np.floor((p[:, 0] - g.origin[0]) / g.resolution), 0, g.width - 1).astype(int)
        j = np.clip(np.floor((p[:, 1] - g.origin[1]) / g.resolution), 0, g.height - 1).astype(int)
        inside = self.blocked[j, i]
        out, out_grad = self._to_squares(p, i, j, self._to_blocked, self.blocked)
        into, into_grad = self._to_squares(p, i, j, self._to_free, ~self.blocked)
        distance = np.where(inside, -into, out)
        return distance, np.where(inside[:, None], -into_grad, out_grad)

    def _to_squares(
        self, p: Array, i: np.ndarray, j: np.ndarray, nearest: np.ndarray, which: np.ndarray
    ) -> tuple[Array, Array]:
        """Distance from each point (in cell (i, j)) to the nearest square of ``which``, and its
        gradient (the unit vector away from it): the candidates are the feature transform's
        nearest cells (``nearest``: rows, columns per cell) of the 3 x 3 cells around the
        point's own; the nearest centre of its own cell alone can be a tie's wrong one."""
        g, half = self.grid, self.grid.resolution / 2
        best, grad = np.full(len(p), np.inf), np.zeros((len(p), 2))
        for di, dj in _AROUND:
            ci, cj = np.clip(i + di, 0, g.width - 1), np.clip(j + dj, 0, g.height - 1)
            jj, ii = nearest[0, cj, ci], nearest[1, cj, ci]
            centre = np.column_stack([ii + 0.5, jj + 0.5]) * g.resolution + g.origin[:2]
            gap = np.maximum(np.abs(p - centre) - half, 0.0)
            d = np.where(which[jj, ii], np.hypot(gap[:, 0], gap[:, 1]), np.inf)
            closer = d < best
            unit = np.sign(p - centre) * gap / np.where(d > 0, d, 1.0)[:, None]
            best = np.where(closer, d, best)
            grad = np.where(closer[:, None], unit, grad)
        return best, grad

    def refine(
        self,
        scan: LaserScan,
        guess: npt.ArrayLike,
        sensor_pose: npt.ArrayLike = (0.0, 0.0, 0.0),
        reach: float | None = None,
        iterations: int = 30,
    ) -> Array:
        """The robot pose near ``guess`` that minimises the squared signed distances of the
        scan's valid end points within ``reach`` m of the squares (default one cell, where the
        distances are exact; Gauss-Newton)."""
        reach = self.grid.resolution if reach is None else positive("reach", reach)
        points, _ = robot_end_points(scan, as_pose("sensor_pose", sensor_pose))
        pose = as_pose("guess", guess).copy()
        for _ in range(int(iterations)):
            c, s = np.cos(pose[2]), np.sin(pose[2])
            rotated = points @ np.array([[c, s], [-s, c]])
            distance, grad = self.signed(rotated + pose[:2])
            near = np.abs(distance) < reach
            if near.sum() < 3:
                raise InvalidArgumentError("scan: fewer than 3 end points near the map's squares")
            # d(world point) / d theta = (-y, x) of the rotated point.
            turn = grad[:, 0] * -rotated[:, 1] + grad[:, 1] * rotated[:, 0]
            jacobian = np.column_stack([grad, turn])[near]
            step = np.linalg.lstsq(jacobian, -distance[near], rcond=None)[0]
            pose += step
            if np.abs(step).max() < 1e-9:
                break
        return pose
