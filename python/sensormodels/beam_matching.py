"""Scan-to-map matching at the noise bound: the pose that maximises the beam model's likelihood
of a scan, p(z | x, m) = prod_k p(z_k | z*_k(x)) ([PR] eq. 6.2 with Table 6.1's mixture).

The likelihood field's matcher (:class:`~sensormodels.matching.ScanMatcher`) scores end points
against the occupied cells' centres, half a cell behind the faces the beams stop at, and takes
the outliers as hits: on simulated scans with exact truth it ends 4-5 cm off, 9-70x the
Cramér-Rao bound (docs/matcher_bound.md). The beam model is the scan's own density, so its
maximum-likelihood pose is the efficient estimator the bound (:mod:`sensormodels.cramer_rao`)
is about: the same exact cast of z*, the same mixture.

:class:`BeamMatcher` keeps the field's correlative search and its refinement for the basin of
convergence (a window of +-0.5 m / 20 deg), then climbs the beam likelihood from there by
Fisher scoring: the step solves ``(sum_k J(z*_k) g_k g_k^T) dx = sum_k s_k g_k``, with s_k the
exact score d log p(z_k | z*) / d z* of the mixture (all four causes; the short density's
normaliser included, its edge at z = z* left out as in :mod:`sensormodels.cramer_rao`), g_k the
expected range's pose gradient and J the expected information per reading, the bound's own.
Its fixed points are the likelihood's stationary points; the expected information keeps the
step well posed where the readings' responsibilities say little (far from the maximum, EM's
hit weights as the curvature let a step run off: measured while choosing). The expected
ranges' pose gradients are central differences of the caster's cast (piecewise linear in the
pose away from a cell's corner). The hit Gaussian's sigma is first widened 4x and narrowed in
stages to the learned one (:data:`WIDENING`): from 4 cm off, the learned model would call most
readings short or random and stop. The likelihood of a grid map is rough (the expected range
jumps where a beam passes a stair-stepped wall's corner), so the climb starts twice, from the
search's refined pose and from its best candidate, and keeps the likelier end.

Measured (docs/matcher_bound.md, simulated scans at the logs' corrected poses, walls at the
cells' faces, 100 scans a row, two seeds): the median translation error over the bound's,
Intel 1.07 / 1.15x at 1 cm noise and 1.05 / 1.10x at the learned beam model's, FR079 1.19 /
1.38x and 1.15 / 1.29x (the field's matcher 56-72x and 8-11x). Started at the truth itself the
climb ended 1.12-1.32x off on FR079 (before the bound's one-sided slopes): what is left there
is mostly the bound's, which takes the expected range as smooth where the grid's
stair-stepped walls make it jump, not the start. About 40 ms a 180-beam Intel scan and 100 ms
a 360-beam FR079 scan (CPU, one thread).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import numpy.typing as npt

from ._validation import as_pose
from .cramer_rao import density_slope, range_gradients, range_information
from .errors import InvalidArgumentError
from .grid import OccupancyGrid
from .matching import MatchResult, ScanMatcher
from .models.beam import BeamParams
from .models.likelihood_field import LikelihoodFieldModel, LikelihoodFieldParams
from .raycast import RayCaster
from .scan import BeamClass, LaserScan

#: The hit Gaussian's sigma, as multiples of the learned one, one climb each (see the notes).
#: Six stages rather than three (4, 2, 1): on 100 simulated FR079 scans at 1 cm noise the
#: median error fell from 1.29x the bound to 1.14x with both starts (Intel 1.05x either way).
WIDENING = (4.0, 3.0, 2.0, 1.5, 1.2, 1.0)

#: Fisher-scoring steps a climb at most; a climb ends when no coordinate moves by more than
#: ``STOP`` (m, m, rad).
ITERATIONS = 30
STOP = 1e-7

#: Expected ranges J(z*) is tabulated at (evenly over (0, max_range)).
TABLE = 256

#: The longest step, in the climb's sigma_hit (translation) and sigma_hit per metre
#: (rotation): from far off a full step can leave the basin.
STEP_CAP = 1.0


class BeamMatcher:
    """Scan-to-map matching of ``params``' beam model on ``grid``: z* by a ``caster``
    (:class:`~sensormodels.RayCaster` method, exact or marching: the same answers to 1e-9 of a
    cell), the basin found by a :class:`~sensormodels.matching.ScanMatcher` on a likelihood
    field of sigma ``max(sigma_hit, resolution)``."""

    def __init__(
        self, grid: OccupancyGrid, params: BeamParams, caster: str = "marching", depth: int = 7
    ) -> None:
        if not isinstance(params, BeamParams):
            raise InvalidArgumentError(f"params: expected BeamParams, got {type(params).__name__}")
        if caster not in ("exact", "marching"):
            raise InvalidArgumentError(
                f"caster: {caster!r}; expected 'exact' or 'marching' (the climb differentiates "
                "the expected ranges)"
            )
        self.params = params
        self.caster = RayCaster(grid, caster, max_range=params.max_range)
        sigma = max(params.sigma_hit, grid.resolution)
        field = LikelihoodFieldParams(0.9, 0.1, sigma, params.max_range, 1.0)
        self.search = ScanMatcher(LikelihoodFieldModel(grid, field), depth)
        self._climbs = [_Climb(_widened(params, w)) for w in WIDENING]

    def match(
        self,
        scan: LaserScan,
        guess: npt.ArrayLike,
        sensor_pose: npt.ArrayLike = (0.0, 0.0, 0.0),
        linear: float = 0.5,
        angular: float = np.radians(20),
    ) -> MatchResult:
        """Match ``scan`` around robot pose ``guess`` (the search window +-``linear`` m,
        +-``angular`` rad), then climb the beam likelihood from the search's refined pose and
        from its best candidate, keeping the likelier end: the result's ``pose`` and
        ``covariance`` (the inverse of the Fisher information there) are that climb's, its
        ``iterations`` its steps; the rest is the search's."""
        found = self.search.match(scan, guess, sensor_pose, linear, angular)
        climbs, failure = [], None
        for start in (found.pose, found.correlative_pose):
            try:
                climbs.append(self.refine(scan, start, sensor_pose))
            except InvalidArgumentError as exc:  # a start inside a wall: every beam expects 0
                failure = exc
        if not climbs:
            raise failure or InvalidArgumentError("scan: no start to climb from")
        best = max(climbs, key=lambda c: self.log_likelihood(scan, c[0], sensor_pose))
        pose, information, steps = best
        return dataclasses.replace(
            found, pose=pose, covariance=np.linalg.pinv(information), iterations=steps
        )

    def log_likelihood(
        self, scan: LaserScan, pose: npt.ArrayLike, sensor_pose: npt.ArrayLike = (0.0, 0.0, 0.0)
    ) -> float:
        """log p(z | x, m) of ``scan``'s valid readings at robot pose ``pose``."""
        valid = scan.classify() == BeamClass.VALID
        robot = as_pose("pose", pose)
        expected = self.caster.cast([robot], scan.angles[valid], sensor_pose=sensor_pose)[0]
        return float(self.params.logpdf(scan.ranges[valid], expected).sum())

    def refine(
        self, scan: LaserScan, guess: npt.ArrayLike, sensor_pose: npt.ArrayLike = (0.0, 0.0, 0.0)
    ) -> tuple[np.ndarray, np.ndarray, int]:
        """The beam likelihood's maximum near robot pose ``guess``: the pose, the curvature
        (the Fisher information, 3 x 3) at it, and the steps taken."""
        if not isinstance(scan, LaserScan):
            raise InvalidArgumentError(f"scan: expected a LaserScan, got {type(scan).__name__}")
        valid = scan.classify() == BeamClass.VALID
        z, angles = scan.ranges[valid], scan.angles[valid]
        sensor = as_pose("sensor_pose", sensor_pose)
        pose, steps = as_pose("guess", guess).copy(), 0
        information = np.zeros((3, 3))
        for climb in self._climbs:
            for _ in range(ITERATIONS):
                step, information = self._step(climb, z, angles, pose, sensor)
                step = _capped(step, climb.model.sigma_hit)
                pose, steps = pose + step, steps + 1
                if np.abs(step).max() < STOP:
                    break
        return pose, information, steps

    def _step(
        self, climb: _Climb, z: np.ndarray, angles: np.ndarray, pose: np.ndarray,
        sensor: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
        """One Fisher-scoring step of ``climb`` from ``pose`` and the information there."""
        model = climb.model
        expected, gradients = range_gradients(self.caster, pose, angles, sensor)
        seen = (expected > 0) & (expected < model.max_range)
        if seen.sum() < 3:
            raise InvalidArgumentError(
                "scan: fewer than 3 valid readings whose beams meet the map within max_range"
            )
        z, expected, g = z[seen], expected[seen], gradients[seen]
        density = np.maximum(model.pdf(z, expected), 1e-300)
        score = density_slope(model, z, expected) / density
        information = (g * climb.information(expected)[:, None]).T @ g
        step = np.linalg.lstsq(information, g.T @ score, rcond=None)[0]
        return step, information


@dataclasses.dataclass(frozen=True)
class _Climb:
    """One climb's model and its Fisher information per reading J(z*)
    (:func:`~sensormodels.cramer_rao.range_information`), tabulated on :data:`TABLE` expected
    ranges and interpolated: J varies slowly with z* (the short normaliser, the range law),
    and its quadrature costs a millisecond a reading."""

    model: BeamParams
    table: tuple[np.ndarray, np.ndarray] = dataclasses.field(init=False)

    def __post_init__(self) -> None:
        e = np.linspace(0.0, self.model.max_range, TABLE + 2)[1:-1]
        object.__setattr__(self, "table", (e, range_information(self.model, e)))

    def information(self, expected: np.ndarray) -> np.ndarray:
        return np.interp(expected, *self.table)


def _widened(params: BeamParams, widening: float) -> BeamParams:
    """``params`` with the hit Gaussian's sigma (and its range law) ``widening`` times wider."""
    return dataclasses.replace(
        params,
        sigma_hit=params.sigma_hit * widening,
        sigma_hit_slope=params.sigma_hit_slope * widening,
    )


def _capped(step: np.ndarray, sigma: float) -> np.ndarray:
    """``step`` scaled down to at most :data:`STEP_CAP` sigma of translation and sigma per
    metre of rotation.

    Why not a line search: the expected range of a grid map jumps where a beam passes a
    stair-stepped wall's corner, so the likelihood is rough on the scale of a millimetre at
    small noise and a search that refuses every step lowering it stops at the first kink
    (measured while choosing, 100 simulated FR079 scans at 1 cm noise: 1.40x the bound from
    the search's pose with a halving search, 1.24x with capped steps); a capped step steps
    over them."""
    move = max(np.hypot(step[0], step[1]) / sigma, abs(step[2]) / sigma) / STEP_CAP
    return step / move if move > 1 else step
