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

def distance_transform(grid: Grid, unknown: str) -> np.ndarray: ...
def lut_bytes(grid: Grid, max_range: float, unknown: str, theta_bins: int) -> int: ...

class RayCaster:
    def __init__(
        self,
        grid: Grid,
        method: str,
        max_range: float,
        unknown: str,
        off_map: str,
        theta_bins: int,
        memory_limit: int,
    ) -> None: ...
    @staticmethod
    def from_lut(
        grid: Grid,
        max_range: float,
        unknown: str,
        off_map: str,
        theta_bins: int,
        index: np.ndarray,
        table: np.ndarray,
    ) -> RayCaster: ...
    def cast(
        self, poses: np.ndarray, angles: np.ndarray, sensor_pose: list[float]
    ) -> np.ndarray: ...
    def cast_rays(self, rays: np.ndarray) -> np.ndarray: ...
    def bytes(self) -> int: ...
    def lut_parts(self) -> tuple[int, np.ndarray, np.ndarray] | None: ...

class BeamParams:
    def __init__(
        self,
        z_hit: float,
        z_short: float,
        z_max: float,
        z_rand: float,
        sigma_hit: float,
        lambda_short: float,
        max_range: float,
        z_small: float | None,
    ) -> None: ...
    def values(
        self,
    ) -> tuple[float, float, float, float, float, float, float, float | None]: ...

def beam_logpdf(params: BeamParams, z: np.ndarray, z_exp: np.ndarray) -> np.ndarray: ...
def beam_log_components(params: BeamParams, z: np.ndarray, z_exp: np.ndarray) -> np.ndarray: ...
def beam_scan_log_likelihood(
    params: BeamParams,
    caster: RayCaster,
    poses: np.ndarray,
    sensor_pose: list[float],
    angles: np.ndarray,
    ranges: np.ndarray,
    table: BeamTable | None = None,
    skip: tuple[float, ...] | None = None,
) -> tuple[np.ndarray, int]: ...

class BeamTable:
    def __init__(self, params: BeamParams, delta: float, memory_limit: int) -> None: ...
    @property
    def nbytes(self) -> int: ...
    @property
    def delta(self) -> float: ...

def beam_em(
    start: BeamParams,
    z: np.ndarray,
    z_exp: np.ndarray,
    max_iterations: int,
    tolerance: float,
    accelerate: bool,
) -> tuple[BeamParams, int, bool, list[float]]: ...

class FieldParams:
    def __init__(
        self, z_hit: float, z_rand: float, sigma_hit: float, max_range: float, max_distance: float
    ) -> None: ...

class LikelihoodField:
    def __init__(self, grid: Grid, params: FieldParams, unknown: str, off_map: str) -> None: ...
    def table(self) -> np.ndarray: ...
    def distance(self) -> np.ndarray: ...
    def score(
        self, poses: np.ndarray, sensor_pose: list[float], angles: np.ndarray, ranges: np.ndarray
    ) -> tuple[np.ndarray, int]: ...
    def value_gradient(
        self,
        robot_pose: list[float],
        sensor_pose: list[float],
        angles: np.ndarray,
        ranges: np.ndarray,
    ) -> tuple[float, list[float]]: ...
    def nav2_weights(
        self,
        poses: np.ndarray,
        sensor_pose: list[float],
        angles: np.ndarray,
        ranges: np.ndarray,
        max_beams: int,
    ) -> np.ndarray: ...

class ScanMatcher:
    def __init__(self, field: LikelihoodField, depth: int) -> None: ...
    def match_scan(
        self,
        angles: np.ndarray,
        ranges: np.ndarray,
        guess: list[float],
        sensor_pose: list[float],
        window: list[float],
        iterations: int,
        exhaustive: bool,
    ) -> tuple[list[float], float, list[list[float]], list[float], list[list[float]], int, int]: ...

class OdometryNoise:
    def __init__(self, alpha1: float, alpha2: float, alpha3: float, alpha4: float) -> None: ...

class VelocityNoise:
    def __init__(self, alphas: list[float]) -> None: ...

def odometry_sample(
    noise: OdometryNoise, poses: np.ndarray, motion: list[float], seed: int
) -> np.ndarray: ...
def odometry_logpdf(
    noise: OdometryNoise, before: np.ndarray, after: np.ndarray, motion: list[float]
) -> np.ndarray: ...
def low_variance_resample(weights: np.ndarray, offset: float, count: int) -> np.ndarray: ...
def kld_sample_sizes(max_bins: int, epsilon: float, z: float) -> np.ndarray: ...
def velocity_sample(
    noise: VelocityNoise, poses: np.ndarray, control: tuple[float, float], dt: float, seed: int
) -> np.ndarray: ...
def velocity_logpdf(
    noise: VelocityNoise,
    before: np.ndarray,
    after: np.ndarray,
    control: tuple[float, float],
    dt: float,
) -> np.ndarray: ...
def velocity_controls(before: np.ndarray, after: np.ndarray, dt: float) -> np.ndarray: ...
