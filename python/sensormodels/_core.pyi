"""Type stubs of the Rust extension (crates/sensormodels-py)."""

from typing import Any, final

import numpy as np
from numpy.typing import NDArray

_F64 = NDArray[np.float64]
_F32 = NDArray[np.float32]
_U8 = NDArray[np.uint8]
_U16 = NDArray[np.uint16]
_U32 = NDArray[np.uint32]
_I64 = NDArray[np.int64]

def end_points(
    poses: _F64,
    sensor_pose: tuple[float, float, float] | list[float],
    angles: _F64,
    ranges: _F64,
    frame: str,
) -> _F64: ...
def accumulate_scans(
    log_odds: _F32,
    resolution: float,
    origin: list[float],
    ranges: _F64,
    angles: _F64,
    poses: _F64,
    sensor_pose: list[float],
    model: list[float],
) -> tuple[int, int, int, int]: ...

@final
class Grid:
    def __new__(cls, states: _U8, resolution: float, origin: list[float]) -> Grid: ...
    def counts(self) -> tuple[int, int, int]: ...
    @property
    def size(self) -> tuple[int, int]: ...

def distance_transform(grid: Grid, unknown: str) -> _F32: ...
def lut_bytes(grid: Grid, max_range: float, unknown: str, theta_bins: int) -> int: ...

@final
class RayCaster:
    def __new__(
        cls,
        grid: Grid,
        method: str,
        max_range: float,
        unknown: str,
        off_map: str,
        theta_bins: int,
        memory_limit: int,
    ) -> RayCaster: ...
    @staticmethod
    def from_lut(
        grid: Grid,
        max_range: float,
        unknown: str,
        off_map: str,
        theta_bins: int,
        index: _U32,
        table: _U16,
    ) -> RayCaster: ...
    def cast(self, poses: _F64, angles: _F64, sensor_pose: list[float]) -> _F64: ...
    def cast_rays(self, rays: _F64) -> _F64: ...
    def bytes(self) -> int: ...
    def lut_parts(self) -> tuple[int, _U32, _U16] | None: ...

@final
class BeamParams:
    def __new__(
        cls,
        z_hit: float,
        z_short: float,
        z_max: float,
        z_rand: float,
        sigma_hit: float,
        lambda_short: float,
        max_range: float,
        z_small: float | None,
        sigma_hit_slope: float = 0.0,
    ) -> BeamParams: ...
    def values(
        self,
    ) -> tuple[float, float, float, float, float, float, float, float | None, float]: ...

def beam_logpdf(params: BeamParams, z: _F64, z_exp: _F64) -> _F64: ...
def beam_log_components(params: BeamParams, z: _F64, z_exp: _F64) -> _F64: ...
def beam_scan_log_likelihood(
    params: BeamParams,
    caster: RayCaster,
    poses: _F64,
    sensor_pose: list[float],
    angles: _F64,
    ranges: _F64,
    table: BeamTable | None = None,
    skip: tuple[float, ...] | None = None,
) -> tuple[_F64, int]: ...

@final
class BeamTable:
    def __new__(cls, params: BeamParams, delta: float, memory_limit: int) -> BeamTable: ...
    @property
    def nbytes(self) -> int: ...
    @property
    def delta(self) -> float: ...

def beam_em(
    start: BeamParams,
    z: _F64,
    z_exp: _F64,
    max_iterations: int,
    tolerance: float,
    accelerate: bool,
) -> tuple[BeamParams, int, bool, list[float]]: ...
def beam_em_pooled(
    start: BeamParams,
    z: list[_F64],
    z_exp: list[_F64],
    max_range: list[float],
    max_iterations: int,
    tolerance: float,
    accelerate: bool,
    weights: list[float] | None = None,
) -> tuple[BeamParams, int, bool, list[float]]: ...
def beam_em_with(
    source: object,
    readings: int,
    start: BeamParams,
    max_iterations: int,
    tolerance: float,
    accelerate: bool,
) -> tuple[BeamParams, int, bool, list[float]]: ...

@final
class BeamEmChunk:
    def __new__(cls, z: _F64, z_exp: _F64, max_range: float) -> BeamEmChunk: ...
    def __len__(self) -> int: ...
    def expectation(self, params: BeamParams) -> list[float]: ...
    def hit_mass(self, at: BeamParams, sigma: float) -> list[float]: ...
    def lambda_sums(self, at: BeamParams, l: float) -> list[float]: ...
    def hit_law(self, at: BeamParams, sigma: float, slope: float) -> list[float]: ...

BEAM_EM_BLOCK: int
BEAM_SLOPE_FLOOR: float

def field_em_expectation(
    d: _F64, max_distance: float, w_hit: float, sigma: float
) -> list[float]: ...

@final
class FieldParams:
    def __new__(
        cls,
        z_hit: float,
        z_rand: float,
        sigma_hit: float,
        max_range: float,
        max_distance: float,
        sigma_hit_slope: float = 0.0,
    ) -> FieldParams: ...

@final
class LikelihoodField:
    def __new__(
        cls, grid: Grid, params: FieldParams, unknown: str, off_map: str
    ) -> LikelihoodField: ...
    def table(self) -> _F32: ...
    def distance(self) -> _F32: ...
    def score(
        self, poses: _F64, sensor_pose: list[float], angles: _F64, ranges: _F64
    ) -> tuple[_F64, int]: ...
    def value_gradient(
        self,
        robot_pose: list[float],
        sensor_pose: list[float],
        angles: _F64,
        ranges: _F64,
    ) -> tuple[float, list[float]]: ...
    def nav2_weights(
        self,
        poses: _F64,
        sensor_pose: list[float],
        angles: _F64,
        ranges: _F64,
        max_beams: int,
    ) -> _F64: ...
    def score_points(self, poses: _F64, sensor_pose: list[float], xs: _F64, ys: _F64) -> _F64: ...

@final
class Cone:
    def __new__(
        cls,
        grid: Grid,
        max_range: float,
        opening: float,
        unknown: str,
        off_map: str,
        critical: float | None = None,
        beyond: str = "lost",
        theta_bins: int = 0,
        memory_limit: int = ...,
    ) -> Cone: ...
    def cast(self, poses: _F64, mounts: _F64) -> _F64: ...
    def echo(self, rays: _F64) -> _F64: ...
    def surfaces(self, rays: _F64) -> _F64: ...
    def bytes(self) -> int: ...

def map_correlations(
    global_map: _F64, resolution: float, origin: list[float], local: _F64, poses: _F64
) -> _F64: ...
def scan_features(ranges: _F64, angles: _F64, settings: tuple[Any, ...]) -> dict[str, Any]: ...
def landmark_log_likelihood(
    sigmas: list[float | None],
    calibration: tuple[float, float],
    landmarks: _F64,
    features: _F64,
    poses: _F64,
    sensor_pose: list[float],
    per_feature: bool = False,
    covariance: _F64 | None = None,
) -> _F64: ...
def accumulate_cones(
    log_odds: _F32,
    resolution: float,
    origin: list[float],
    sensors: _F64,
    ranges: _F64,
    model: list[float],
) -> tuple[int, int, int]: ...
def sonar_log_likelihood(
    params: BeamParams,
    cone: Cone,
    poses: _F64,
    mounts: _F64,
    ranges: _F64,
    table: BeamTable | None = None,
) -> _F64: ...

@final
class ScanMatcher:
    def __new__(cls, field: LikelihoodField, depth: int) -> ScanMatcher: ...
    def match_scan(
        self,
        angles: _F64,
        ranges: _F64,
        guess: list[float],
        sensor_pose: list[float],
        window: list[float],
        iterations: int,
        exhaustive: bool,
    ) -> tuple[list[float], float, list[list[float]], list[float], list[list[float]], int, int]: ...

def joins(points: _F64, beams: _I64, ranges: _F64, angle_increment: float, join: float) -> _I64: ...
def joined_points(
    points: _F64, beams: _I64, ranges: _F64, angle_increment: float, join: float, step: float
) -> _F64: ...
def field_on_points(
    points: _F64, resolution: float, margin: float, params: FieldParams
) -> LikelihoodField: ...
def match_on_points(
    points: _F64,
    resolution: float,
    margin: float,
    params: FieldParams,
    depth: int,
    angles: _F64,
    ranges: _F64,
    guess: list[float],
    sensor_pose: list[float],
    window: list[float],
    iterations: int,
) -> tuple[list[float], float, list[list[float]], list[float], list[list[float]], int, int]: ...

@final
class OdometryNoise:
    def __new__(
        cls, alpha1: float, alpha2: float, alpha3: float, alpha4: float
    ) -> OdometryNoise: ...

@final
class VelocityNoise:
    def __new__(cls, alphas: list[float]) -> VelocityNoise: ...

def odometry_sample(noise: OdometryNoise, poses: _F64, motion: list[float], seed: int) -> _F64: ...
def odometry_logpdf(
    noise: OdometryNoise, before: _F64, after: _F64, motion: list[float]
) -> _F64: ...

BEAM_LAMBDA_RANGE: tuple[float, float]

def odometry_residuals(before: _F64, after: _F64, motions: _F64) -> _F64: ...
def low_variance_resample(weights: _F64, offset: float, count: int) -> _I64: ...
def kld_sample_sizes(max_bins: int, epsilon: float, z: float) -> _F64: ...
def velocity_sample(
    noise: VelocityNoise, poses: _F64, control: tuple[float, float], dt: float, seed: int
) -> _F64: ...
def velocity_logpdf(
    noise: VelocityNoise,
    before: _F64,
    after: _F64,
    control: tuple[float, float],
    dt: float,
) -> _F64: ...
def velocity_controls(before: _F64, after: _F64, dt: float) -> _F64: ...
