"""The landmark model with known correspondence, [PR] Table 6.4 and equation 6.40, in the Rust
core, with pose sampling from features ([PR] Table 6.5).

A feature is (r, phi, s): range, bearing relative to the sensor's heading, and signature. Seen
from a sensor at (x, y, theta), landmark j at (m_x, m_y) with signature s_j gives

    p(f | c = j, x, m) = N(r - r_hat; sigma_range) N(phi - phi_hat; sigma_bearing)
                         N(s - s_j; sigma_signature),
    r_hat = |m - (x, y)|,  phi_hat = atan2(m_y - y, m_x - x) - theta  (wrapped),

the features of one measurement independent (the product). The lecture's slide of Table 6.4
omits the -theta in phi_hat (an erratum of the book); eq. 6.40 has it, as here. ``kind``
selects the sensor: ``"range-bearing"``, ``"range"`` (beacons: radio, UWB, active beacons at
known positions) or ``"bearing"`` (a camera); ``sigma_signature=None`` ignores signatures.

One departure from eq. 6.40, off by default: ranges timed by a signal (UWB radio, acoustic
beacons) carry a systematic error of the clock's rate and a fixed delay, so the expected range
is ``range_scale * r_hat + range_bias`` (1 and 0: eq. 6.40). The CMU Plaza beacons read 1.07
times the surveyed distance; :meth:`LandmarkParams.fit` with ``calibrate=True`` learns the two.

A measurement is an ``(M, 4)`` array of (range, bearing, signature, landmark row): the known
correspondence is the row of the landmark in the :class:`LandmarkMap`. Columns the sensor does
not measure may be NaN; a NaN in one it measures, or a row the map does not have, is an error.
A :class:`LandmarkFeatures` adds each feature's own covariance ``(M, 3, 3)`` over (range,
bearing, signature), used in place of the sigmas (full Gaussians, correlations allowed; the
sigmas still say which components are measured).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy import stats

from .. import _core
from .._validation import (
    as_float_array,
    as_floats,
    as_poses,
    as_vector,
    choice,
    count,
    generator,
    of_type,
    positive,
)
from ..errors import InvalidArgumentError, ShapeError
from ..fit import FitResult
from ..geometry import compose, wrap_angle
from .contract import Array, PartsModel

KINDS = ("range-bearing", "range", "bearing")


def _ids(ids: npt.ArrayLike) -> npt.NDArray[np.int64]:
    """Landmark ids: integers (integral floats too, as a text file's columns read)."""
    a = np.asarray(ids)
    integral = a.dtype.kind == "f" and bool(np.all(np.isfinite(a) & (a == np.round(a))))
    if a.dtype.kind not in "iu" and not integral:
        raise InvalidArgumentError(f"ids: {a.dtype} values; expected integer landmark ids")
    if integral and a.size and np.abs(a).max() >= 2**63:
        raise InvalidArgumentError("ids: expected integer landmark ids below 2^63")
    return a.astype(np.int64)


@dataclass(frozen=True)
class LandmarkMap:
    """Landmarks: ``ids`` (any integers, e.g. barcodes' subjects), positions ``xy`` ``(L, 2)``
    and ``signatures`` ``(L,)`` (default 0)."""

    ids: npt.NDArray[np.int64]
    xy: Array
    signatures: Array

    @classmethod
    def from_arrays(
        cls,
        xy: npt.ArrayLike,
        ids: npt.ArrayLike | None = None,
        signatures: npt.ArrayLike | None = None,
    ) -> LandmarkMap:
        """A map of landmarks at ``xy``, numbered 0.. unless ``ids`` are given."""
        pos = as_float_array("xy", xy)
        if pos.ndim != 2 or pos.shape[1] != 2 or len(pos) == 0:
            raise ShapeError(f"xy: shape {pos.shape}; expected (L, 2) with at least one landmark")
        if not np.isfinite(pos).all():
            raise InvalidArgumentError("xy: landmark positions must be finite")
        n = len(pos)
        ident = np.arange(n) if ids is None else _ids(ids)
        sig = np.zeros(n) if signatures is None else as_vector("signatures", signatures)
        if ident.shape != (n,) or sig.shape != (n,):
            raise ShapeError(f"ids, signatures: expected {n} of each")
        if len(set(ident.tolist())) != n:
            raise InvalidArgumentError("ids: two landmarks share an id")
        return cls(ident, pos, sig)

    def __len__(self) -> int:
        return len(self.ids)

    def rows(self, ids: npt.ArrayLike) -> npt.NDArray[np.int64]:
        """The map rows of landmark ``ids``; an unknown id is an error naming it."""
        index = {int(k): r for r, k in enumerate(self.ids)}
        wanted = _ids(ids).ravel()
        missing = sorted({int(k) for k in wanted if int(k) not in index})
        if missing:
            raise InvalidArgumentError(f"ids: {missing} are not landmarks of the map")
        return np.array([index[int(k)] for k in wanted], dtype=np.int64)

    @property
    def table(self) -> Array:
        """``(L, 3)``: x, y, signature, as the core reads them."""
        return np.ascontiguousarray(np.column_stack([self.xy, self.signatures]))


@dataclass(frozen=True)
class LandmarkParams:
    """The noise of eq. 6.40: ``sigma_range`` (m), ``sigma_bearing`` (rad), ``sigma_signature``
    (None: signatures ignored), and which factors the sensor measures (``kind``)."""

    sigma_range: float = 0.1
    sigma_bearing: float = 0.05
    sigma_signature: float | None = None
    kind: str = "range-bearing"
    range_scale: float = 1.0
    range_bias: float = 0.0

    def __post_init__(self) -> None:
        choice("kind", self.kind, KINDS)
        object.__setattr__(self, "range_scale", positive("range_scale", self.range_scale))
        if not np.isfinite(self.range_bias):
            raise InvalidArgumentError(f"range_bias: {self.range_bias}; expected a finite number")
        object.__setattr__(self, "range_bias", float(self.range_bias))
        object.__setattr__(self, "sigma_range", positive("sigma_range", self.sigma_range))
        object.__setattr__(self, "sigma_bearing", positive("sigma_bearing", self.sigma_bearing))
        if self.sigma_signature is not None:
            s = positive("sigma_signature", self.sigma_signature)
            object.__setattr__(self, "sigma_signature", s)

    @property
    def sigmas(self) -> list[float | None]:
        """(range, bearing, signature) sigmas, None for a factor not measured."""
        return [
            self.sigma_range if self.kind != "bearing" else None,
            self.sigma_bearing if self.kind != "range" else None,
            self.sigma_signature,
        ]

    def expected_range(self, r_hat: npt.ArrayLike) -> Array:
        """The range the sensor reads at true distance ``r_hat`` (see the module notes)."""
        return self.range_scale * as_floats("r_hat", r_hat) + self.range_bias

    def bind(self, landmarks: LandmarkMap) -> LandmarkModel:
        """The measurement model of these parameters on ``landmarks``."""
        return LandmarkModel(landmarks, self)

    @classmethod
    def fit(
        cls,
        measurements: npt.ArrayLike,
        poses: npt.ArrayLike,
        landmarks: LandmarkMap,
        *,
        kind: str = "range-bearing",
        signatures: bool = False,
        calibrate: bool = False,
        sensor_pose: npt.ArrayLike = (0.0, 0.0, 0.0),
    ) -> FitResult[LandmarkParams]:
        """Maximum likelihood sigmas from features ``(M, 4)`` taken at known robot ``poses``
        ``(M, 3)`` (one pose per feature): the RMS of each factor's residual (bearing wrapped),
        the Gaussians' zero mean kept. With ``calibrate`` the range's scale and bias first, by
        least squares of the ranges on the true distances (their maximum likelihood)."""
        of_type("landmarks", landmarks, LandmarkMap, "a LandmarkMap")
        f = as_float_array("measurements", measurements)
        p = as_poses("poses", poses)
        if f.ndim != 2 or f.shape[1] != 4 or len(f) != len(p):
            raise ShapeError(f"measurements: shape {f.shape} for {len(p)} poses; expected (M, 4)")
        rows = landmarks_rows(f, len(landmarks))
        r_hat, phi_hat = predict(landmarks, compose(p, sensor_pose), rows)
        scale, bias = _calibration(f[:, 0], r_hat) if calibrate else (1.0, 0.0)
        residuals = {
            "range": f[:, 0] - (scale * r_hat + bias),
            "bearing": wrap_angle(f[:, 1] - phi_hat),
            "signature": f[:, 2] - landmarks.signatures[rows],
        }
        used = {"range": kind != "bearing", "bearing": kind != "range", "signature": signatures}
        sigma = {k: float(np.sqrt(np.mean(e**2))) for k, e in residuals.items() if used[k]}
        params = cls(
            sigma.get("range", 1.0),
            sigma.get("bearing", 1.0),
            sigma.get("signature"),
            kind,
            scale,
            bias,
        )
        # Each Gaussian at its ML sigma: mean log density -log(sigma sqrt(2 pi)) - 1/2.
        ll = sum(-np.log(s * np.sqrt(2 * np.pi)) - 0.5 for s in sigma.values())
        return FitResult(params, True, 1, [float(ll)])


@dataclass(frozen=True)
class LandmarkFeatures:
    """Features ``(M, 4)`` (range, bearing, signature, landmark row) with each one's
    covariance ``(M, 3, 3)`` over (range, bearing, signature)."""

    values: Array
    covariance: Array

    def __post_init__(self) -> None:
        v = as_float_array("measurements", self.values)
        c = as_float_array("covariance", self.covariance)
        if v.ndim != 2 or v.shape[1] != 4:
            raise ShapeError(f"measurements: shape {v.shape}; expected (M, 4)")
        if c.shape != (len(v), 3, 3):
            raise ShapeError(f"covariance: shape {c.shape}; expected ({len(v)}, 3, 3)")
        object.__setattr__(self, "values", np.ascontiguousarray(v))
        object.__setattr__(self, "covariance", np.ascontiguousarray(c))

    def __len__(self) -> int:
        return len(self.values)


def _calibration(ranges: Array, r_hat: Array) -> tuple[float, float]:
    """Least-squares (scale, bias) of ``ranges`` on ``r_hat``; an error if they cannot be told
    apart (fewer than two distinct distances)."""
    if len(r_hat) < 2 or np.ptp(r_hat) <= 1e-9 * max(1.0, float(np.abs(r_hat).max())):
        raise InvalidArgumentError(
            "calibrate: the range's scale and bias need features at two or more distances"
        )
    scale, bias = np.polynomial.polynomial.polyfit(r_hat, ranges, 1)[::-1]
    if not scale > 0:
        raise InvalidArgumentError(f"calibrate: fitted range scale {scale:.3g}; expected > 0")
    return float(scale), float(bias)


def landmarks_rows(features: Array, count: int) -> npt.NDArray[np.int64]:
    """The landmark rows of features ``(M, 4)``, each checked against the map's ``count``."""
    rows = features[:, 3]
    bad = ~(np.isfinite(rows) & (rows >= 0) & (rows < count) & (rows == np.round(rows)))
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise InvalidArgumentError(
            f"measurements: row {k}: landmark {rows[k]}; expected a row of the {count} landmarks"
        )
    return rows.astype(np.int64)


def predict(landmarks: LandmarkMap, sensors: Array, rows: npt.ArrayLike) -> tuple[Array, Array]:
    """r_hat and phi_hat of landmark ``rows`` from sensor poses (paired, or broadcast)."""
    m = landmarks.xy[np.asarray(rows)]
    d = m - sensors[..., :2]
    return np.hypot(d[..., 0], d[..., 1]), wrap_angle(
        np.arctan2(d[..., 1], d[..., 0]) - sensors[..., 2]
    )


class LandmarkModel(PartsModel):
    """[PR] Table 6.4 bound to a :class:`LandmarkMap` (see the module notes):
    ``log_likelihood(measurements (M, 4), poses (N, 3))`` in the Rust core."""

    measurement = (np.ndarray, LandmarkFeatures)

    def __init__(self, landmarks: LandmarkMap, params: LandmarkParams) -> None:
        if not isinstance(landmarks, LandmarkMap):
            raise InvalidArgumentError(
                f"landmarks: expected a LandmarkMap, got {type(landmarks).__name__}"
            )
        if not isinstance(params, LandmarkParams):
            raise InvalidArgumentError(
                f"params: expected LandmarkParams, got {type(params).__name__}"
            )
        self.landmarks, self.params = landmarks, params
        self._table = landmarks.table

    def __repr__(self) -> str:
        return f"LandmarkModel({len(self.landmarks)} landmarks, {self.params!r})"

    @staticmethod
    def _features(measurement: Any) -> Array:
        if isinstance(measurement, LandmarkFeatures):
            return measurement.values
        f = as_float_array("measurements", measurement)
        if f.ndim != 2 or f.shape[1] != 4:
            raise ShapeError(
                f"measurements: shape {f.shape}; expected (M, 4): range, bearing, signature, row"
            )
        return f

    def _usable(self, measurement: Any) -> tuple[np.ndarray, dict[str, int]]:
        return np.arange(len(self._features(measurement))), {}

    def _core_call(
        self,
        f: Array,
        poses: Array,
        sensor_pose: Array,
        per_feature: bool,
        covariance: Array | None = None,
    ) -> Array:
        p = self.params
        return _core.landmark_log_likelihood(
            p.sigmas,
            (p.range_scale, p.range_bias),
            self._table,
            f,
            poses,
            list(sensor_pose),
            per_feature,
            covariance,
        )

    def _score(
        self, measurement: Any, use: np.ndarray, poses: Array, mount: Array, per: bool
    ) -> Array:
        f = np.ascontiguousarray(self._features(measurement)[use])
        cov = None
        if isinstance(measurement, LandmarkFeatures):
            cov = np.ascontiguousarray(measurement.covariance[use])
        return self._core_call(f, np.ascontiguousarray(poses), mount, per, cov)

    def _evaluate(
        self, measurement: Any, poses: Array, sensor_pose: Array, max_beams: int | None
    ) -> Array:
        use, _ = self.parts(measurement, max_beams)
        out: Array = self._score(measurement, use, poses, sensor_pose, False)[:, 0]
        return out

    def log_parts(
        self, measurement: Any, use: np.ndarray, poses: Array, sensor_pose: Array
    ) -> Array:
        out: Array = self._score(measurement, use, poses, sensor_pose, True)
        return out

    def sample(
        self,
        poses: npt.ArrayLike,
        rng: np.random.Generator | int | None = None,
        sensor_pose: npt.ArrayLike = (0.0, 0.0, 0.0),
    ) -> Array:
        """Measurements ``(N, L, 4)``: every landmark seen from each pose with the model's
        noise (unmeasured columns NaN)."""
        rng = generator("rng", rng)
        sensors = compose(as_poses("poses", poses), sensor_pose)
        n, rows = len(sensors), np.arange(len(self.landmarks))
        r, phi = predict(self.landmarks, sensors[:, None, :], rows[None, :])
        out = np.full((n, len(rows), 4), np.nan)
        s_r, s_b, s_s = self.params.sigmas
        if s_r is not None:
            out[..., 0] = self.params.expected_range(r) + rng.normal(0, s_r, r.shape)
        if s_b is not None:
            out[..., 1] = wrap_angle(phi + rng.normal(0, s_b, phi.shape))
        sig = np.broadcast_to(self.landmarks.signatures, r.shape)
        out[..., 2] = sig if s_s is None else sig + rng.normal(0, s_s, r.shape)
        out[..., 3] = rows
        return out

    def sample_poses(
        self, features: npt.ArrayLike, n: int, rng: np.random.Generator | int | None = None
    ) -> Array:
        """Robot poses ``(n, 3)`` drawn from p(x | f, m) for features ``(K, 4)`` (or one
        ``(4,)``), with the sensor at the robot's origin: [PR] Table 6.5 for the first feature
        (gamma uniform, r and phi perturbed by their noise); with more than one, importance
        sampling: 20 n draws from the first weighted by the others' likelihood, then n
        resampled (systematic). Range-bearing features only."""
        if self.params.kind != "range-bearing":
            raise InvalidArgumentError("kind: pose sampling needs range and bearing")
        rng = generator("rng", rng)
        f = np.atleast_2d(self._features(np.atleast_2d(features)))
        self._core_call(np.ascontiguousarray(f), np.zeros((1, 3)), np.zeros(3), True)  # checks
        n = count("n", n)
        draws = n if len(f) == 1 else 20 * n
        poses = _table_6_5(f[0], self.landmarks.xy[int(f[0, 3])], self.params, draws, rng)
        if len(f) == 1:
            return poses
        logw = self._core_call(np.ascontiguousarray(f[1:]), poses, np.zeros(3), False)[:, 0]
        w = np.exp(logw - logw.max())
        picks = np.searchsorted(np.cumsum(w / w.sum()), (rng.uniform() + np.arange(n)) / n)
        return poses[np.minimum(picks, draws - 1)]


def _table_6_5(f: Array, m: Array, p: LandmarkParams, n: int, rng: np.random.Generator) -> Array:
    """[PR] Table 6.5 (``sample_landmark_model_known_correspondence``), the range's
    calibration undone first."""
    gamma = rng.uniform(0, 2 * np.pi, n)
    r = (f[0] + rng.normal(0, p.sigma_range, n) - p.range_bias) / p.range_scale
    phi = f[1] + rng.normal(0, p.sigma_bearing, n)
    x, y = m[0] + r * np.cos(gamma), m[1] + r * np.sin(gamma)
    return np.column_stack([x, y, wrap_angle(gamma - np.pi - phi)])


@dataclass(frozen=True)
class Association:
    """Which landmark row each feature is (-1: none within the gate), the Mahalanobis distances
    squared of the chosen pairs (NaN for none), and the log-likelihood of the features so
    associated (eq. 6.40 summed over the associated ones)."""

    rows: npt.NDArray[np.int64]
    distances: Array
    log_likelihood: float


def associate(
    model: LandmarkModel,
    features: npt.ArrayLike,
    pose: npt.ArrayLike,
    gate: float = 0.99,
    sensor_pose: npt.ArrayLike = (0.0, 0.0, 0.0),
) -> Association:
    """Maximum-likelihood data association of features ``(M, 3)`` (range, bearing, signature;
    a fourth column is ignored) seen from ``pose``: each feature's innovation against every
    landmark, its Mahalanobis distance squared under the model's (diagonal) noise, pairs beyond
    the ``gate`` quantile of its chi-square distribution refused, then one landmark a feature,
    nearest pairs first (greedy; equal normalisers make the nearest the most likely)."""
    f = as_float_array("features", features)
    if f.ndim != 2 or f.shape[1] not in (3, 4):
        raise ShapeError(f"features: shape {f.shape}; expected (M, 3) range, bearing, signature")
    if not 0 < gate < 1:
        raise InvalidArgumentError(f"gate: {gate}; expected a probability in (0, 1)")
    sensor = compose(as_poses("pose", pose)[0], sensor_pose)
    lm = model.landmarks
    r_hat, phi_hat = predict(lm, sensor[None, :], np.arange(len(lm))[None, :])
    sigma = model.params.sigmas
    terms = [
        (f[:, 0:1] - model.params.expected_range(r_hat[0])[None, :], sigma[0]),
        (wrap_angle(f[:, 1:2] - phi_hat[0][None, :]), sigma[1]),
        (f[:, 2:3] - lm.signatures[None, :], sigma[2]),
    ]
    used = [(e / s) ** 2 for e, s in terms if s is not None]
    d2 = np.sum(used, axis=0)
    d2 = np.where(np.isfinite(d2), d2, np.inf)
    limit = float(stats.chi2.ppf(gate, len(used)))
    rows = np.full(len(f), -1, dtype=np.int64)
    dist = np.full(len(f), np.nan)
    for k in np.argsort(d2, axis=None):
        i, j = np.unravel_index(k, d2.shape)
        if d2[i, j] > limit:
            break
        if rows[i] < 0 and j not in rows:
            rows[i], dist[i] = j, d2[i, j]
    norm = sum(-np.log(s * np.sqrt(2 * np.pi)) for s in sigma if s is not None)
    ll = float(np.sum(norm - 0.5 * dist[rows >= 0]))
    return Association(rows, dist, ll)
