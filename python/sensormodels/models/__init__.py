"""Measurement models p(z | x, m): one module each, named after the model."""

from .beam import BeamModel
from .likelihood_field import LikelihoodFieldModel
from .motion_odometry import OdometryMotionModel

__all__ = ["BeamModel", "LikelihoodFieldModel", "OdometryMotionModel"]
