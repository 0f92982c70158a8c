"""Sonar: time of flight, the ring and its readings, the exact cone with specular echoes, and
the ring simulator (firing schedules, crosstalk). The sonar measurement models are
:class:`~sensormodels.models.sonar_beam.SonarBeamModel` and
:class:`~sensormodels.models.sonar_likelihood_field.SonarLikelihoodFieldModel`."""

from .cone import SonarCone
from .ring import SonarRing, SonarScan
from .simulator import RingSimulator, SimulatedRings, firing_schedule
from .time_of_flight import (
    reading_duration,
    speed_of_sound,
    time_of_flight,
    time_of_flight_range,
    wave_speed,
)

__all__ = [
    "RingSimulator",
    "SimulatedRings",
    "SonarCone",
    "SonarRing",
    "SonarScan",
    "firing_schedule",
    "reading_duration",
    "speed_of_sound",
    "time_of_flight",
    "time_of_flight_range",
    "wave_speed",
]
