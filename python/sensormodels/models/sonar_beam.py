"""The beam model of sonar: [PR] Table 6.1's mixture around the cone's z*.

A sonar reading z of a transducer whose cone's nearest echoing obstacle is z* away follows the
beam mixture of :mod:`sensormodels.models.beam` (hit, short, max, rand) with z* from
:class:`~sensormodels.sonar.SonarCone` instead of one ray: the lecture's "Typical Ultrasound
Scan" and [PR] 6.3's note that sonar measures the nearest object in a cone. With specular walls
(``critical_angle``) z* is the nearest surface that echoes back; where none does, z* is the
max reading or the mirror path of one bounce (``beyond``), so that lost pings and long readings
are part of z* rather than left to the max and random causes. The mixture is fitted by the
same EM ([PR] Table 6.2, with the corrections of :mod:`sensormodels.models.beam`) to readings
and their cone z*.

:class:`SonarBeamParams` holds the mixture and the cone's parameters (opening, critical angle,
what lies beyond it); :class:`SonarBeamModel` binds them to a grid and scores a
:class:`~sensormodels.sonar.SonarScan` from poses (the contract of
:mod:`sensormodels.models.contract`): each transducer's cone is cast from the pose composed with
its mounting pose.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from .. import _core
from .._validation import as_pose, as_poses, choice, real
from ..errors import InvalidArgumentError
from ..fit import FitResult
from ..geometry import compose
from ..grid import OccupancyGrid
from ..scan import BeamClass
from ..sonar.cone import BEYOND, SonarCone
from ..sonar.ring import OPENING, SonarScan, check_opening
from .beam import BeamParams
from .contract import Array, Beams, RangeModel


@dataclass(frozen=True)
class SonarBeamParams:
    """The sonar beam model's parameters: the beam ``mixture`` (its ``max_range`` the
    transducer's), the cone's full ``opening`` (radians), and the specular rule
    (``critical_angle`` radians or None for every surface echoing; ``beyond`` "lost" or
    "bounce")."""

    mixture: BeamParams
    opening: float = OPENING
    critical_angle: float | None = None
    beyond: str = "lost"

    def __post_init__(self) -> None:
        if not isinstance(self.mixture, BeamParams):
            raise InvalidArgumentError(
                f"mixture: expected BeamParams, got {type(self.mixture).__name__}"
            )
        object.__setattr__(self, "opening", check_opening(self.opening))
        if self.critical_angle is not None:
            c = real("critical_angle", self.critical_angle)
            if not (0 < c <= np.pi / 2):
                raise InvalidArgumentError(
                    f"critical_angle: {np.degrees(c):.6g} deg; expected an angle in (0, 90] deg"
                )
            object.__setattr__(self, "critical_angle", c)
        choice("beyond", self.beyond, BEYOND)

    @property
    def max_range(self) -> float:
        """The transducer's maximum range, metres."""
        return self.mixture.max_range

    def cone(
        self, grid: OccupancyGrid, *, theta_bins: int | None = None, **options: Any
    ) -> SonarCone:
        """The cone of these parameters on ``grid`` (``options`` as :class:`SonarCone`)."""
        return SonarCone(
            grid,
            self.opening,
            self.max_range,
            critical_angle=self.critical_angle,
            beyond=self.beyond,
            theta_bins=theta_bins,
            **options,
        )

    def bind(self, grid: OccupancyGrid, *, theta_bins: int | None = None) -> SonarBeamModel:
        """The measurement model of these parameters on ``grid``."""
        return SonarBeamModel(self, self.cone(grid, theta_bins=theta_bins))

    @classmethod
    def fit(
        cls,
        scans: Sequence[SonarScan],
        poses: npt.ArrayLike,
        grid: OccupancyGrid,
        *,
        opening: float = OPENING,
        critical_angle: float | None = None,
        beyond: str = "lost",
        sensor_pose: npt.ArrayLike = (0.0, 0.0, 0.0),
        **options: Any,
    ) -> FitResult[SonarBeamParams]:
        """EM fit of the mixture to ``scans`` taken at ``poses`` ``(N, 3)`` on ``grid``, z*
        from the cone of ``opening`` and the specular rule; ``options`` go to
        :meth:`BeamParams.fit` (z_small, start, ...). Invalid readings are dropped and
        counted in ``skipped``."""
        max_range = _ring_range(scans)
        cone = SonarCone(grid, opening, max_range, critical_angle=critical_angle, beyond=beyond)
        z, z_exp = readings_and_cone(scans, poses, cone, sensor_pose)
        result = BeamParams.fit(z, z_exp, max_range, **options)
        params = cls(result.params, opening, critical_angle, beyond)
        return FitResult(
            params, result.converged, result.iterations, result.log_likelihood_trace, result.skipped
        )


def _ring_range(scans: Sequence[SonarScan]) -> float:
    """The max range of the one ring all ``scans`` come from."""
    if not isinstance(scans, Sequence) or len(scans) == 0:
        raise InvalidArgumentError("scans: expected a non-empty sequence of SonarScan")
    if not all(isinstance(s, SonarScan) for s in scans):
        raise InvalidArgumentError("scans: expected a non-empty sequence of SonarScan")
    ring = scans[0].ring
    for k, s in enumerate(scans):
        same = s.ring is ring or (
            np.array_equal(s.ring.mounts, ring.mounts) and s.ring.max_range == ring.max_range
        )
        if not same:
            raise InvalidArgumentError(f"scans: scan {k} is of another ring than scan 0")
    return ring.max_range


def readings_and_cone(
    scans: Sequence[SonarScan],
    poses: npt.ArrayLike,
    cone: SonarCone,
    sensor_pose: npt.ArrayLike = (0.0, 0.0, 0.0),
) -> tuple[Array, Array]:
    """Every reading of ``scans`` (no echo as +inf, invalid as NaN) and its cone z* from the
    matching pose, flat: the pairs the EM fits."""
    p = as_poses("poses", poses)
    if len(p) != len(scans):
        raise InvalidArgumentError(f"poses: {len(p)} poses for {len(scans)} scans")
    mounts = compose(as_pose("sensor_pose", sensor_pose), scans[0].ring.mounts)
    z_exp = cone.cast(p, mounts)
    z = np.stack([s.ranges for s in scans]).astype(float)
    kind = np.stack([s.classify() for s in scans])
    z = np.where(kind == BeamClass.NO_RETURN, np.inf, np.where(kind == BeamClass.VALID, z, np.nan))
    return z.ravel(), z_exp.ravel()


class SonarBeamModel(RangeModel):
    """[PR] Table 6.1 on a sonar ring: :class:`SonarBeamParams` bound to a
    :class:`~sensormodels.sonar.SonarCone`, so that ``log_likelihood(scan, poses)`` is
    p(z | x, m) of a :class:`~sensormodels.sonar.SonarScan`, every transducer's cone cast in the
    same Rust call. ``density="table"`` reads log p(z | z*) from the mixture's table.

    Invalid readings (NaN, below min_range) are not scored; no-echo readings are max readings.
    """

    measurement = SonarScan

    def __init__(self, params: SonarBeamParams, cone: SonarCone, *, density: str = "exact") -> None:
        if not isinstance(params, SonarBeamParams):
            raise InvalidArgumentError(
                f"params: expected SonarBeamParams, got {type(params).__name__}"
            )
        if not isinstance(cone, SonarCone):
            raise InvalidArgumentError(f"cone: expected a SonarCone, got {type(cone).__name__}")
        choice("density", density, ("exact", "table"))
        self.params = params
        self.cone = cone
        self._table = params.mixture.table() if density == "table" else None

    def __repr__(self) -> str:
        return f"SonarBeamModel({self.params!r}, {self.cone!r})"

    def _scorable(self, scan: SonarScan) -> tuple[np.ndarray, Array, dict[str, int]]:
        kind = scan.classify()
        use = np.flatnonzero((kind == BeamClass.VALID) | (kind == BeamClass.NO_RETURN))
        ranges = np.where(kind[use] == BeamClass.NO_RETURN, np.inf, scan.ranges[use])
        return use, ranges, {"invalid": len(scan) - use.size}

    def _score(self, beams: Beams, poses: Array, sensor_pose: Array) -> tuple[Array, int]:
        assert beams.mounts is not None  # a SonarScan always has them
        mounts = np.ascontiguousarray(compose(sensor_pose, beams.mounts))
        values = _core.sonar_log_likelihood(
            self.params.mixture.core, self.cone._core, poses, mounts, beams.ranges, self._table
        )
        return values, beams.ranges.size
