"""The likelihood field on sonar ([PR] Table 6.3 applied to a ring): each transducer's reading
scored by the distance from the end point of its cone's axis, pose ∘ mount ∘ (z, 0), to the
nearest obstacle, as if the echo came from straight ahead.

This is the lecture's question "Will it work for ultrasound sensors?" made a model: the field
ignores where in the cone the echo came from (a wall 7.5 degrees off the axis puts the end point
up to z sin 7.5 deg, 13 cm at 1 m, beside the wall) and every specular miss or crosstalk echo;
``docs/sonar.md`` measures what that costs a particle filter against
:class:`~sensormodels.models.sonar_beam.SonarBeamModel`. It is the same field, parameters and
cell lookup as :class:`~sensormodels.LikelihoodFieldModel`; max-range (no echo) and invalid
readings are not scored, as Table 6.3 skips z_max.
"""

from __future__ import annotations

import numpy as np

from ..geometry import compose
from ..grid import OccupancyGrid
from ..scan import BeamClass
from ..sonar.ring import SonarScan
from .contract import Array, Beams, RangeModel
from .likelihood_field import LikelihoodFieldModel, LikelihoodFieldParams


class SonarLikelihoodFieldModel(RangeModel):
    """[PR] Table 6.3 on the end points of a sonar ring's axes (see the module notes).

    Parameters
    ----------
    grid : OccupancyGrid
    params : LikelihoodFieldParams
        Its ``max_range`` should be the transducers'.
    unknown, off_map : str
        As :class:`~sensormodels.LikelihoodFieldModel`.
    """

    measurement = SonarScan

    def __init__(
        self,
        grid: OccupancyGrid,
        params: LikelihoodFieldParams,
        *,
        unknown: str = "free",
        off_map: str = "far",
    ) -> None:
        # The field checks the grid and the parameters.
        self.field_model = LikelihoodFieldModel(grid, params, unknown=unknown, off_map=off_map)
        # A sonar's end points are given from the robot, not from each transducer: the range
        # law would take the wrong reading.
        self.field_model.require_constant("SonarLikelihoodFieldModel")
        self.params = params

    def __repr__(self) -> str:
        return f"SonarLikelihoodFieldModel({self.field_model.grid!r}, {self.params!r})"

    @property
    def grid(self) -> OccupancyGrid:
        """The grid the field is built on."""
        return self.field_model.grid

    @property
    def field(self) -> np.ndarray:
        """log p of an end point in each cell (see :attr:`LikelihoodFieldModel.field`)."""
        return self.field_model.field

    def _scorable(self, scan: SonarScan) -> tuple[np.ndarray, Array, dict[str, int]]:
        kind = scan.classify()
        valid = kind == BeamClass.VALID
        below = valid & (scan.ranges < self.params.max_range)
        counts = {
            "invalid": int((kind == BeamClass.INVALID).sum()),
            "max_range": int((kind == BeamClass.NO_RETURN).sum() + (valid & ~below).sum()),
        }
        use = np.flatnonzero(below)
        return use, scan.ranges[use], counts

    def _score(self, beams: Beams, poses: Array, sensor_pose: Array) -> tuple[Array, int]:
        assert beams.mounts is not None  # a SonarScan always has them
        m = compose(sensor_pose, beams.mounts).reshape(-1, 3)
        xs = np.ascontiguousarray(m[:, 0] + beams.ranges * np.cos(m[:, 2]))
        ys = np.ascontiguousarray(m[:, 1] + beams.ranges * np.sin(m[:, 2]))
        values = self.field_model._core.score_points(poses, [0.0, 0.0, 0.0], xs, ys)
        return values, beams.ranges.size
