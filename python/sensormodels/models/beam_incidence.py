"""The beam model per angle of incidence: "different models should be learned for different
angles at which the sensor beam hits the obstacle" (lecture, "Beam-based Proximity Model",
Implementation).

A beam's angle of incidence phi is the angle between the beam and the normal of the wall it is
expected to hit: 0 head-on, pi/2 grazing. The normal is the gradient of the map's distance
transform 1.5 cells in front of the expected end point (in free space, where the gradient points
away from the wall). Each bin of phi has its own :class:`~sensormodels.BeamParams` ([PR] Table
6.1, with the range law sigma = sigma_hit + sigma_hit_slope z* by default), so that
p(z | x, m) = prod_k p_bin(phi_k)(z_k | z*_k). Beams whose incidence is undefined (z* at max
range: no wall; or no gradient there) have a model of their own, ``unresolved``.

Why: at grazing incidence a small angular error of the pose or of the beam moves the reading
along the wall by z* tan(phi) times it, so the hit noise grows with phi as well as with range;
on the project's four logs the per-bin models score 0.03-0.07 nats a beam above the range law
alone on held-out scans (docs/transfer.md).

Deviation from [PR]: Table 6.1 has one parameter set for all beams; this is the lecture's
per-angle refinement of it.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from .._validation import as_float_array, as_vector, choice, count
from ..errors import InvalidArgumentError, ShapeError
from ..geometry import compose
from ..grid import OccupancyGrid
from ..raycast import RayCaster, distance_transform
from ..scan import LaserScan
from .beam import SIGMA_LAWS, BeamParams, fit_beam_em, scorable_readings
from .contract import Array, Beams, RangeModel

#: Bin edges of the angle of incidence (radians): finer towards grazing, where the noise grows
#: fastest (tan phi).
EDGES = tuple(float(v) for v in np.radians([0, 20, 40, 55, 65, 75, 90]))


def _edges(edges: Any) -> np.ndarray:
    """Bin edges as increasing angles >= 0, or an error naming them."""
    e = as_vector("edges", edges)
    if e.size < 2 or not (np.diff(e) > 0).all() or e[0] < 0:
        raise InvalidArgumentError(f"edges: {edges}; expected increasing angles >= 0")
    return e


class WallNormals:
    """The unit normals of the walls of ``grid``: the gradient of its distance transform
    (unknown cells count as walls, as a ray caster that stops at them sees them)."""

    def __init__(self, grid: OccupancyGrid) -> None:
        d = distance_transform(grid, unknown="occupied", max_distance=10 * grid.resolution)
        gy, gx = np.gradient(d.astype(np.float64))
        self.grid = grid
        self._gx, self._gy = np.asarray(gx), np.asarray(gy)

    def incidence(self, origins: Array, headings: Array, z_exp: Array, max_range: float) -> Array:
        """The angle of incidence in [0, pi/2] of beams from ``origins`` (M, 2) along
        ``headings`` (M,) whose expected range is ``z_exp`` (M,); NaN where it is undefined
        (z* at ``max_range``, off the map, or no gradient)."""
        g = self.grid
        ux, uy = np.cos(headings), np.sin(headings)
        back = z_exp - 1.5 * g.resolution
        x0, y0, _ = g.origin
        with np.errstate(invalid="ignore"):
            col = np.floor((origins[:, 0] + back * ux - x0) / g.resolution)
            row = np.floor((origins[:, 1] + back * uy - y0) / g.resolution)
        inside = (col >= 0) & (row >= 0) & (col < g.width) & (row < g.height)
        c, r = col[inside].astype(int), row[inside].astype(int)
        nx, ny = np.zeros_like(ux), np.zeros_like(uy)
        nx[inside], ny[inside] = self._gx[r, c], self._gy[r, c]
        norm = np.hypot(nx, ny)
        with np.errstate(invalid="ignore", divide="ignore"):
            cos = np.abs(ux * nx + uy * ny) / norm
        angle = np.arccos(np.clip(cos, 0.0, 1.0))
        angle[~inside | ~(z_exp < max_range) | ~(norm > 0)] = np.nan
        return angle


@dataclass(frozen=True)
class IncidenceParams:
    """One :class:`~sensormodels.BeamParams` a bin of incidence angle, and one for beams whose
    incidence is undefined; all of one max range and max-range convention.

    Parameters
    ----------
    edges : tuple of float
        Increasing bin edges (radians) from 0 to pi/2; a beam at phi falls in the bin
        ``edges[k] <= phi < edges[k + 1]`` (pi/2 in the last).
    bins : tuple of BeamParams
        One model a bin (``len(edges) - 1``).
    unresolved : BeamParams
        The model of beams without a defined incidence.
    """

    edges: tuple[float, ...]
    bins: tuple[BeamParams, ...]
    unresolved: BeamParams

    def __post_init__(self) -> None:
        e = _edges(self.edges)
        if not isinstance(self.bins, tuple | list):
            raise InvalidArgumentError(f"bins: {type(self.bins).__name__}; expected BeamParams")
        if len(self.bins) != e.size - 1:
            raise InvalidArgumentError(f"bins: {len(self.bins)} models for {e.size - 1} bins")
        models = (*self.bins, self.unresolved)
        if not all(isinstance(m, BeamParams) for m in models):
            raise InvalidArgumentError("bins, unresolved: expected BeamParams")
        if len({(m.max_range, m.z_small) for m in models}) != 1:
            raise InvalidArgumentError("bins, unresolved: expected one max_range and z_small")
        object.__setattr__(self, "edges", tuple(float(v) for v in e))
        object.__setattr__(self, "bins", tuple(self.bins))

    @property
    def max_range(self) -> float:
        return self.unresolved.max_range

    def bin_of(self, incidence: npt.ArrayLike) -> np.ndarray:
        """Each beam's bin index, -1 for an undefined (NaN) incidence."""
        phi = as_float_array("incidence", incidence)
        k = np.clip(np.searchsorted(self.edges, phi, side="right") - 1, 0, len(self.bins) - 1)
        return np.where(np.isnan(phi), -1, k)

    def logpdf(self, z: npt.ArrayLike, z_exp: npt.ArrayLike, incidence: npt.ArrayLike) -> Array:
        """log p(z | z*, phi), each beam under its bin's model (arrays of one shape)."""
        zz, ee = as_float_array("z", z), as_float_array("z_exp", z_exp)
        k = self.bin_of(incidence)
        if not (zz.shape == ee.shape == k.shape):
            raise ShapeError(f"z, z_exp, incidence: shapes {zz.shape}, {ee.shape}, {k.shape}")
        out = np.empty(zz.shape)
        for b, model in enumerate((*self.bins, self.unresolved)):
            at = k == (b if b < len(self.bins) else -1)
            if at.any():
                out[at] = model.logpdf(zz[at], ee[at])
        return out

    @classmethod
    def fit(
        cls,
        z: npt.ArrayLike,
        z_exp: npt.ArrayLike,
        incidence: npt.ArrayLike,
        max_range: float,
        edges: tuple[float, ...] = EDGES,
        sigma_law: str = "linear",
        min_beams: int = 2000,
    ) -> IncidenceParams:
        """One EM fit ([PR] Table 6.2, :func:`~sensormodels.models.beam.fit_beam_em`) a bin of
        incidence and one of the unresolved beams; a bin with fewer than ``min_beams`` readings
        takes the fit of all the readings instead (too few to learn from)."""
        zz, ee = as_float_array("z", z).ravel(), as_float_array("z_exp", z_exp).ravel()
        phi = as_float_array("incidence", incidence).ravel()
        if not (zz.size == ee.size == phi.size):
            raise ShapeError(f"z, z_exp, incidence: {zz.size}, {ee.size}, {phi.size} readings")
        law = choice("sigma_law", sigma_law, SIGMA_LAWS)
        least = count("min_beams", min_beams, 1)
        bins = len(_edges(edges)) - 1
        everything = fit_beam_em(zz, ee, max_range, sigma_law=law).params
        probe = cls(edges, (everything,) * bins, everything)
        k = probe.bin_of(phi)

        def one(at: np.ndarray) -> BeamParams:
            if at.sum() < least:
                return everything
            return fit_beam_em(zz[at], ee[at], max_range, sigma_law=law).params

        return cls(edges, tuple(one(k == b) for b in range(bins)), one(k == -1))

    def bind(self, grid: OccupancyGrid, *, caster: str = "marching") -> IncidenceBeamModel:
        """The measurement model on ``grid``: z* cast by a ``caster`` ray caster of the
        models' max range, the incidence from the grid's wall normals."""
        return IncidenceBeamModel(self, RayCaster(grid, caster, max_range=self.max_range))

    def describe(self) -> list[dict[str, Any]]:
        """Each bin's angle range (degrees), sigma_hit and slope, for reports."""
        rows = []
        for (low, high), m in zip(itertools.pairwise(self.edges), self.bins, strict=True):
            degrees = [round(float(np.degrees(v)), 1) for v in (low, high)]
            rows.append(
                {
                    "incidence_deg": degrees,
                    "sigma_hit": m.sigma_hit,
                    "sigma_hit_slope": m.sigma_hit_slope,
                }
            )
        return rows


class IncidenceBeamModel(RangeModel):
    """:class:`IncidenceParams` as a measurement model: p(z | x, m) with z* cast on the map from
    each pose and each beam scored by the model of its angle of incidence (see the module
    notes); readings as :class:`~sensormodels.BeamModel` reads them (valid and no-return
    beams, no-returns as max readings)."""

    def __init__(self, params: IncidenceParams, caster: RayCaster) -> None:
        if not isinstance(params, IncidenceParams):
            raise InvalidArgumentError(
                f"params: expected IncidenceParams, got {type(params).__name__}"
            )
        if not isinstance(caster, RayCaster):
            raise InvalidArgumentError(f"caster: expected a RayCaster, got {type(caster).__name__}")
        self.params = params
        self.caster = caster
        self.normals = WallNormals(caster.grid)

    def __repr__(self) -> str:
        return f"IncidenceBeamModel({len(self.params.bins)} bins, {self.caster!r})"

    def _scorable(self, scan: LaserScan) -> tuple[np.ndarray, Array, dict[str, int]]:
        return scorable_readings(scan)

    def _score(self, beams: Beams, poses: Array, sensor_pose: Array) -> tuple[Array, int]:
        finite = np.isfinite(poses).all(axis=1)
        out = np.full(len(poses), np.nan)
        at = poses[finite]
        z_exp = self.caster.cast(at, beams.angles, sensor_pose)
        sensor = compose(at, sensor_pose)
        headings = sensor[:, 2:3] + beams.angles[None, :]
        origins = np.repeat(sensor[:, :2], beams.angles.size, axis=0)
        phi = self.normals.incidence(
            origins, headings.ravel(), z_exp.ravel(), self.params.max_range
        ).reshape(z_exp.shape)
        z = np.broadcast_to(np.minimum(beams.ranges, self.params.max_range), z_exp.shape)
        out[finite] = self.params.logpdf(z, z_exp, phi).sum(axis=1)
        return out, beams.ranges.size
