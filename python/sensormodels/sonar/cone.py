"""The sonar cone on an occupancy grid, in the Rust core (``sensormodels::sonar::cone``).

A transducer hears the nearest echoing obstacle anywhere inside its opening angle. The range is
exact on the grid: the smallest distance to a blocked cell's square clipped to the swept sector,
the limit of a dense fan of exact rays. With ``critical_angle`` the walls are specular: a
surface echoes only if the sound meets it within that angle of its normal (normals from the
distance transform, seen from the side the sound comes from; where there is none, as at corners
and poles, the surface is diffuse); a ping with nothing to echo is lost (``beyond="lost"``: a
max reading) or bounces once off the first surface on its axis (``beyond="bounce"``: the
reading is the mirror path d1 + d2, a long reading). Not cast: a transducer in a wall reads 0,
one off the map ``max_range`` (or 0 with ``off_map="hit"``).

``theta_bins`` precomputes the cone from every free cell's centre at that many axis headings
(u16, millimetres): a query then reads one entry, the origin moved up to 0.71 cell and the
axis up to pi / theta_bins (``benchmarks/sonar.py`` reports the error against the exact cone).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from .. import _core
from .._validation import as_poses, count, positive
from ..errors import InvalidArgumentError
from ..grid import OccupancyGrid
from ..memory import memory_limit as budget
from .ring import check_opening

BEYOND = ("lost", "bounce")


class SonarCone:
    """Cone ranges of transducers on ``grid``.

    Parameters
    ----------
    grid : OccupancyGrid
    opening : float
        Full opening angle of the cone, radians, in (0, 2 pi).
    max_range : float
        Longest reading, metres.
    critical_angle : float or None
        Specular walls: the largest incidence (radians, in (0, pi / 2]) that still echoes;
        None: every surface echoes.
    beyond : {"lost", "bounce"}
        What a ping with no echoing surface reads (with ``critical_angle``).
    theta_bins : int or None
        Precompute the cone at this many headings (see the module notes); None: exact.
    unknown, off_map : str
        As :class:`~sensormodels.RayCaster`.
    """

    def __init__(
        self,
        grid: OccupancyGrid,
        opening: float,
        max_range: float,
        *,
        critical_angle: float | None = None,
        beyond: str = "lost",
        theta_bins: int | None = None,
        unknown: str = "occupied",
        off_map: str = "max_range",
        memory_limit: int | None = None,
    ) -> None:
        if not isinstance(grid, OccupancyGrid):
            raise InvalidArgumentError(
                f"grid: expected an OccupancyGrid, got {type(grid).__name__}"
            )
        if beyond not in BEYOND:
            raise InvalidArgumentError(f"beyond: {beyond!r}; expected one of {BEYOND}")
        self.grid = grid
        self.opening = check_opening(opening)
        self.max_range = positive("max_range", max_range)
        self.critical_angle = None if critical_angle is None else float(critical_angle)
        self.beyond = beyond
        self.theta_bins = None if theta_bins is None else count("theta_bins", theta_bins)
        self._core = _core.Cone(
            grid.core,
            self.max_range,
            self.opening,
            unknown,
            off_map,
            self.critical_angle,
            beyond,
            self.theta_bins or 0,
            budget(memory_limit),
        )

    def __repr__(self) -> str:
        c = self.critical_angle
        spec = "" if c is None else f", critical {np.degrees(c):g} deg"
        return (
            f"SonarCone({np.degrees(self.opening):g} deg, {self.max_range:g} m{spec}, "
            f"{'exact' if self.theta_bins is None else f'{self.theta_bins} bins'})"
        )

    def cast(self, poses: npt.ArrayLike, mounts: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """Ranges ``(N, K)`` of K transducers at ``mounts`` ``(K, 3)`` (robot frame) from N
        robot poses ``(N, 3)``; NaN for a non-finite pose."""
        p = as_poses("poses", poses, finite=False)
        m = as_poses("mounts", mounts)
        return self._core.cast(p, m)

    def echo(self, rays: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """``(M, 3)``: the exact cone's range and the world point (x, y) its echo comes from,
        for M transducer poses ``(M, 3)`` in the world; the point is NaN for a max reading, a
        bounce, or a transducer in a wall or off the map."""
        return self._core.echo(as_poses("rays", rays, finite=False))

    def surfaces(self, rays: npt.ArrayLike) -> npt.NDArray[np.float64]:
        """``(M, 5)``: the first surface on each axis ``(M, 3)`` (world), as its distance, the
        world point and its outward unit normal seen from the transducer; NaN where the axis
        meets nothing in range or the surface has no normal."""
        return self._core.surfaces(as_poses("rays", rays, finite=False))

    @property
    def nbytes(self) -> int:
        """Bytes the cone holds (its grid view, distance transform and any table)."""
        return int(self._core.bytes())
