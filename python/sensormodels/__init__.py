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
from .features import FeatureParams, ScanFeatures, extract_features
from .geometry import compose, end_points, inverse, relative, wrap_angle
from .grid import CellState, OccupancyGrid
from .io.log import read_log
from .mapping import MapResult, build_map
from .memory import memory_limit, set_memory_limit
from .models.beam import BeamModel, BeamParams
from .models.beam_incidence import IncidenceBeamModel, IncidenceParams
from .models.bumper import BumperModel, BumperParams, BumperReading, Footprint
from .models.compass import CompassModel, CompassParams, CompassReading
from .models.contract import SensorModel
from .models.gps import GpsFix, GpsModel, GpsParams, to_local
from .models.ir_intensity import IrModel, IrParams, IrScan
from .models.landmark import LandmarkFeatures, LandmarkMap, LandmarkModel, LandmarkParams
from .models.likelihood_field import LikelihoodFieldModel, LikelihoodFieldParams
from .models.map_matching import LocalMap, MapMatchingModel, MapMatchingParams
from .models.motion_odometry import OdometryMotionModel
from .models.motion_velocity import VelocityMotionModel
from .models.sonar_beam import SonarBeamModel, SonarBeamParams
from .models.sonar_likelihood_field import SonarLikelihoodFieldModel
from .models.wheel_encoders import WheelEncoderModel
from .raycast import RayCaster, distance_transform, lut_memory
from .scan import BeamClass, LaserScan, ScanLog, classify
from .sonar import (
    RingSimulator,
    SonarCone,
    SonarRing,
    SonarScan,
    speed_of_sound,
    time_of_flight,
    time_of_flight_range,
)

__version__ = "0.1.0"

__all__ = [
    "BeamClass",
    "BeamModel",
    "BeamParams",
    "BumperModel",
    "BumperParams",
    "BumperReading",
    "CellState",
    "CompassModel",
    "CompassParams",
    "CompassReading",
    "FeatureParams",
    "FileFormatError",
    "Footprint",
    "GpsFix",
    "GpsModel",
    "GpsParams",
    "IncidenceBeamModel",
    "IncidenceParams",
    "InternalError",
    "InvalidArgumentError",
    "IrModel",
    "IrParams",
    "IrScan",
    "LandmarkFeatures",
    "LandmarkMap",
    "LandmarkModel",
    "LandmarkParams",
    "LaserScan",
    "LikelihoodFieldModel",
    "LikelihoodFieldParams",
    "LocalMap",
    "MapMatchingModel",
    "MapMatchingParams",
    "MapResult",
    "OccupancyGrid",
    "OdometryMotionModel",
    "RayCaster",
    "RingSimulator",
    "ScanFeatures",
    "ScanLog",
    "SensorModel",
    "SensorModelsError",
    "ShapeError",
    "SonarBeamModel",
    "SonarBeamParams",
    "SonarCone",
    "SonarLikelihoodFieldModel",
    "SonarRing",
    "SonarScan",
    "VelocityMotionModel",
    "WheelEncoderModel",
    "build_map",
    "classify",
    "compose",
    "distance_transform",
    "end_points",
    "extract_features",
    "inverse",
    "lut_memory",
    "memory_limit",
    "read_log",
    "relative",
    "set_memory_limit",
    "speed_of_sound",
    "time_of_flight",
    "time_of_flight_range",
    "to_local",
    "wrap_angle",
]
