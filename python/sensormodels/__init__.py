"""sensormodels: probabilistic measurement models of mobile robots, p(z | x, m).

The reference is Thrun, Burgard & Fox, *Probabilistic Robotics* (2005), chapter 6, cited as
[PR]. Units are SI; poses are ``(N, 3)`` arrays ``[x, y, theta]`` (ROS REP-103).
"""

from .errors import (
    FileFormatError,
    InternalError,
    InvalidArgumentError,
    SensorModelsError,
    ShapeError,
)
from .geometry import compose, end_points, inverse, relative, wrap_angle
from .grid import CellState, OccupancyGrid
from .io.log import read_log
from .mapping import MapResult, build_map
from .models.beam import BeamModel, BeamParams
from .models.contract import SensorModel
from .models.likelihood_field import LikelihoodFieldModel, LikelihoodFieldParams
from .models.motion_odometry import OdometryMotionModel
from .models.motion_velocity import VelocityMotionModel
from .raycast import RayCaster, distance_transform, lut_memory
from .scan import BeamClass, LaserScan, ScanLog, classify

__version__ = "0.1.0"

__all__ = [
    "BeamClass",
    "BeamModel",
    "BeamParams",
    "CellState",
    "FileFormatError",
    "InternalError",
    "InvalidArgumentError",
    "LaserScan",
    "LikelihoodFieldModel",
    "LikelihoodFieldParams",
    "MapResult",
    "OccupancyGrid",
    "OdometryMotionModel",
    "RayCaster",
    "ScanLog",
    "SensorModel",
    "SensorModelsError",
    "ShapeError",
    "VelocityMotionModel",
    "build_map",
    "classify",
    "compose",
    "distance_transform",
    "end_points",
    "inverse",
    "lut_memory",
    "read_log",
    "relative",
    "wrap_angle",
]
