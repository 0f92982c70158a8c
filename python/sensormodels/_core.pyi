"""Type stubs of the Rust extension (crates/sensormodels-py)."""

import numpy as np

def end_points(
    poses: np.ndarray,
    sensor_pose: tuple[float, float, float] | list[float],
    angles: np.ndarray,
    ranges: np.ndarray,
    frame: str,
) -> np.ndarray: ...
def accumulate_scans(
    log_odds: np.ndarray,
    resolution: float,
    origin: list[float],
    ranges: np.ndarray,
    angles: np.ndarray,
    poses: np.ndarray,
    sensor_pose: list[float],
    model: list[float],
) -> tuple[int, int, int, int]: ...

class Grid:
    def __init__(self, states: np.ndarray, resolution: float, origin: list[float]) -> None: ...
    def counts(self) -> tuple[int, int, int]: ...
    @property
    def size(self) -> tuple[int, int]: ...
