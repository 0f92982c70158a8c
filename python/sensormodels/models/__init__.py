"""Measurement models p(z | x, m), one module each, named after the model, all answering the
contract of :mod:`.contract` (a parameter object's ``bind(grid)`` gives its model on a map); and
the motion models p(x_t | u_t, x_t-1) the filter moves particles with."""

from __future__ import annotations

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
]
