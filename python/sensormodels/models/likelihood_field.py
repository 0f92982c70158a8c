"""The likelihood field model of range finders, [PR] Table 6.3
(``likelihood_field_range_finder_model``).

The lecture's "Scan-based Model": instead of following each beam, look only at its end point and
score it by the distance d to the closest obstacle::

    p(z | x, m) = z_hit prob(d, sigma_hit) + z_rand / z_max

with prob the zero-mean Gaussian density and d capped at ``max_distance``; max-range readings
are skipped. "Highly efficient, uses 2D tables only; smooth w.r.t. small changes in robot
position; allows gradient descent, scan matching." The field is precomputed once per grid, in the
Rust core, from the exact distance transform of the occupied cells, as a table of log p.

Choices where [PR] is silent, as options: ``unknown="free"`` scores end points in unknown cells
by the field (unknown is free space), ``"uniform"`` by 1 / z_max (Beluga's
``model_unknown_space``); ``off_map="far"`` scores end points off the map by the field at
``max_distance`` (as nav2_amcl), ``"uniform"`` by 1 / z_max. Like [PR], the field is not a
normalised density of the reading: compare scores under one model, not across models.
"""

from __future__ import annotations

from dataclasses import dataclass
from dataclasses import field as dataclass_field
from typing import Any

import numpy as np
import numpy.typing as npt

from .. import _core
from .._validation import as_float_array, as_pose, as_poses
from ..errors import InvalidArgumentError

LOOKUPS = ("nearest", "bilinear")


@dataclass(frozen=True, eq=False)
class LikelihoodFieldModel:
    """[PR] Table 6.3 bound to one grid, like a frozen scipy distribution.

    Parameters
    ----------
    grid : OccupancyGrid
    z_hit, z_rand : float
        Weights of the hit (Gaussian in d) and random parts, >= 0, summing to 1 within 1e-9
        (or pass ``normalize=True``). Max-range readings are skipped, so [PR]'s z_max plays no
        part in the score.
    sigma_hit : float
        Standard deviation of the hit Gaussian, metres.
    max_range : float
        The sensor's maximum range z_max, metres: readings at or beyond it are skipped, and the
        random part is 1 / max_range.
    max_distance : float
        Distances are capped here, metres (nav2's ``laser_likelihood_max_dist``, default 2).
    unknown, off_map : str
        How end points in unknown cells (``"free"`` or ``"uniform"``) and off the map (``"far"``
        or ``"uniform"``) are scored; see the module notes.
    """

    grid: Any
    z_hit: float
    z_rand: float
    sigma_hit: float
    max_range: float
    max_distance: float = 2.0
    unknown: str = "free"
    off_map: str = "far"
    normalize: bool = False
    _core: Any = dataclass_field(init=False, repr=False)

    def __post_init__(self) -> None:
        from ..grid import OccupancyGrid

        if not isinstance(self.grid, OccupancyGrid):
            raise InvalidArgumentError(
                f"grid: expected an OccupancyGrid, got {type(self.grid).__name__}"
            )
        w = [float(self.z_hit), float(self.z_rand)]
        if self.normalize and all(np.isfinite(w)) and min(w) >= 0 and sum(w) > 0:
            w = [v / sum(w) for v in w]
        object.__setattr__(self, "z_hit", w[0])
        object.__setattr__(self, "z_rand", w[1])
        for name in ("sigma_hit", "max_range", "max_distance"):
            object.__setattr__(self, name, float(getattr(self, name)))
        # Validation (naming the parameter) and the field live in the core.
        core = _core.LikelihoodField(
            self.grid.core,
            [self.z_hit, self.z_rand, self.sigma_hit, self.max_range, self.max_distance],
            self.unknown,
            self.off_map,
        )
        object.__setattr__(self, "_core", core)

    @property
    def field(self) -> np.ndarray:
        """log p of an end point in each cell, ``(height, width)``, row 0 at the bottom."""
        return self._core.table()[1:-1, 1:-1]

    @property
    def distance(self) -> np.ndarray:
        """Distance (metres, capped at max_distance) from each cell to the nearest occupied
        cell, ``(height, width)``."""
        return self._core.distance()

    def log_likelihood(
        self,
        scan: Any,
        poses: npt.ArrayLike,
        sensor_pose: npt.ArrayLike = (0.0, 0.0, 0.0),
        max_beams: int | None = None,
        tempering: float = 1.0,
        return_counts: bool = False,
    ) -> Any:
        """Sum over the scan's end points of log p for each of N poses ``(N, 3)`` (the cell each
        end point falls in), in Rust with the GIL released; NaN for a non-finite pose.

        Max-range, invalid and too-close readings are not scored (REP-117 classes); with
        ``return_counts`` a dict of how many beams were scored and left out is returned too.
        ``max_beams`` keeps that many beams evenly spread; ``tempering`` multiplies the
        log-likelihood (both against the overconfidence of independent beams, not [PR]).
        """
        ranges, angles, counts = self._beams(scan, max_beams)
        p = as_poses("poses", poses, finite=False)
        mount = list(as_pose("sensor_pose", sensor_pose))
        values, scored = self._core.score(p, mount, angles, ranges)
        if not (np.isfinite(tempering) and tempering > 0):
            raise InvalidArgumentError(f"tempering: {tempering}; expected a positive exponent")
        counts["scored"] = scored
        if tempering != 1.0:
            values = values * float(tempering)
        return (values, counts) if return_counts else values

    def value_and_gradient(
        self, scan: Any, pose: npt.ArrayLike, sensor_pose: npt.ArrayLike = (0.0, 0.0, 0.0)
    ) -> tuple[float, np.ndarray]:
        """The bilinear (``lookup="bilinear"``) sum of log p at one robot pose and its gradient
        with respect to (x, y, theta), analytic: the field interpolated between cell centres."""
        ranges, angles, _ = self._beams(scan, None)
        value, grad = self._core.value_gradient(
            list(as_pose("pose", pose)), list(as_pose("sensor_pose", sensor_pose)), angles, ranges
        )
        return float(value), np.asarray(grad)

    def nav2_weights(
        self,
        scan: Any,
        poses: npt.ArrayLike,
        sensor_pose: npt.ArrayLike = (0.0, 0.0, 0.0),
        max_beams: int = 60,
    ) -> np.ndarray:
        """nav2_amcl's likelihood field scoring reproduced, for comparison: the factor
        ``p = 1 + sum pz^3`` (``pz = z_hit exp(-z^2 / 2 sigma^2) + z_rand / max_range``) that
        multiplies a particle's weight, over every ``(K - 1) // (max_beams - 1)``-th beam with
        max-range and NaN readings skipped, end points located by nav2's rounding (a half-cell
        shift), z the capped distance map (``max_distance`` off the map). The cube sum has no
        probabilistic meaning; nav2's own comment calls it ad hoc."""
        from ..scan import LaserScan

        if not isinstance(scan, LaserScan):
            raise InvalidArgumentError(f"scan: expected a LaserScan, got {type(scan).__name__}")
        ranges = np.where(scan.ranges <= scan.range_min, np.inf, scan.ranges)
        return self._core.nav2_weights(
            as_poses("poses", poses, finite=False),
            list(as_pose("sensor_pose", sensor_pose)),
            np.ascontiguousarray(scan.angles),
            np.ascontiguousarray(ranges),
            int(max_beams),
        )

    @classmethod
    def fit(
        cls,
        grid: Any,
        distances: npt.ArrayLike,
        max_range: float,
        max_distance: float = 2.0,
        **options: Any,
    ) -> Any:
        """Learn z_hit, z_rand and sigma_hit by EM from end-point distances of a real log
        (:func:`sensormodels.learning.end_point_distances`); returns a
        :class:`~sensormodels.fit.FitResult` whose ``model`` is the fitted field on ``grid``.
        ``options`` go to the model (unknown, off_map). See
        :func:`sensormodels.fit.fit_likelihood_field_em` for the mixture the distances follow.
        """
        from ..fit import FitResult, fit_likelihood_field_em

        z_hit, z_rand, sigma, converged, iterations, trace = fit_likelihood_field_em(
            distances, max_distance
        )
        model = cls(grid, z_hit, z_rand, sigma, max_range, max_distance, normalize=True, **options)
        return FitResult(model, converged, iterations, trace)

    def _beams(
        self, scan: Any, max_beams: int | None
    ) -> tuple[np.ndarray, np.ndarray, dict[str, int]]:
        """The ranges and bearings of the readings to score (valid and below max_range), and
        the counts of what was left out."""
        from ..scan import BeamClass, LaserScan, spread

        if not isinstance(scan, LaserScan):
            raise InvalidArgumentError(f"scan: expected a LaserScan, got {type(scan).__name__}")
        kind = scan.classify()
        valid = kind == BeamClass.VALID
        below = valid & (np.nan_to_num(scan.ranges, nan=np.inf) < self.max_range)
        use = np.flatnonzero(below)
        counts = {
            "invalid": int((~valid & (kind != BeamClass.NO_RETURN)).sum()),
            "max_range": int((kind == BeamClass.NO_RETURN).sum() + (valid & ~below).sum()),
            "max_beams": 0,
        }
        use, counts["max_beams"] = spread(use, max_beams)
        ranges = as_float_array("ranges", scan.ranges[use])
        return np.ascontiguousarray(ranges), np.ascontiguousarray(scan.angles[use]), counts
