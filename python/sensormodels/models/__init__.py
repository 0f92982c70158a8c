"""Measurement models p(z | x, m), one module each, named after the model, all answering the
contract of :mod:`.contract`; and the motion models p(x_t | u_t, x_t-1) the filter moves
particles with."""

from __future__ import annotations

from ..grid import OccupancyGrid
from ..raycast import RayCaster
from .beam import BeamModel, BeamParams
from .contract import RangeModel, SensorModel
from .likelihood_field import LikelihoodFieldModel, LikelihoodFieldParams
from .motion_odometry import OdometryMotionModel
from .motion_velocity import VelocityMotionModel

__all__ = [
    "BeamModel",
    "BeamParams",
    "LikelihoodFieldModel",
    "LikelihoodFieldParams",
    "OdometryMotionModel",
    "RangeModel",
    "SensorModel",
    "VelocityMotionModel",
    "range_model",
]


def range_model(
    params: BeamParams | LikelihoodFieldParams, grid: OccupancyGrid, caster: str = "marching"
) -> BeamModel | LikelihoodFieldModel:
    """The measurement model of a laser's parameters bound to ``grid``: the likelihood field,
    or the beam model with a ``caster`` ray caster of the parameters' max range."""
    if isinstance(params, BeamParams):
        return BeamModel(params, RayCaster(grid, caster, max_range=params.max_range))
    return LikelihoodFieldModel(grid, params)
