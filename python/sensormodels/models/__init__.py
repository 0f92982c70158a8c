"""Measurement models p(z | x, m): one module each, named after the model."""

from .beam import BeamModel

__all__ = ["BeamModel"]
