"""Triangulation (lecture "Landmarks": "the standard approach is triangulation"): the robot's
pose from bearings to known landmarks (resection), its position from ranges (trilateration),
and the circle of poses that one range and bearing allow.

Resection is closed form: with the position z and the heading theta as complex numbers, every
landmark L_k seen at bearing phi_k satisfies (L_k - z) e^(-i phi_k) e^(-i theta) > 0 (real and
positive), which with u = e^(-i theta), v = z u is linear in (u, v): Im(L_k e^(-i phi_k) u -
e^(-i phi_k) v) = 0. Three landmarks leave a one-dimensional null space, the pose up to the
scale fixed by |u| = 1 and the sign that makes the ranges positive; more are solved in least
squares (the smallest singular vector), then refined by Gauss-Newton on the bearings
(``scipy.optimize.least_squares``), the covariance sigma^2 (J^T J)^-1. Geometry that leaves the
pose undetermined (the robot on the circle through three landmarks, collinear landmarks) shows
as a second vanishing singular value and is reported, not hidden.

Location from ranges and bearings (:func:`locate`, two or more landmarks): the features in the
robot frame, r_k (cos phi_k, sin phi_k), are a rigid motion of the landmarks, solved in closed
form (two-dimensional Procrustes: the rotation from the cross-covariance of the centred
points), then refined on the whitened range and bearing residuals, covariance (J^T J)^-1.

Trilateration: two ranges give the two intersections of their circles (or none); three or more
are solved linearly (differences of the circle equations), refined on the ranges, covariance as
above; landmarks on one line leave the mirror image and are reported.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
from scipy import optimize

from ._validation import as_float_array, as_vector, positive
from .errors import InvalidArgumentError, ShapeError
from .geometry import wrap_angle

Array = npt.NDArray[np.float64]
#: A singular value below this share of the largest leaves a direction undetermined.
DEGENERATE = 1e-9


@dataclass(frozen=True)
class Fix:
    """A triangulated estimate: ``estimate`` (a pose (x, y, theta) or a position (x, y)),
    its ``covariance`` for the given noise, every ``candidates`` row the data allow, and
    ``degenerate``: None, or why the geometry does not determine the estimate."""

    estimate: Array
    covariance: Array
    candidates: Array
    degenerate: str | None = None


def _landmarks(
    xy: npt.ArrayLike, values: npt.ArrayLike, name: str, least: int
) -> tuple[Array, Array]:
    pts = as_float_array("landmarks", xy)
    v = as_vector(name, values)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ShapeError(f"landmarks: shape {pts.shape}; expected (K, 2)")
    if len(pts) != len(v):
        raise ShapeError(f"{name}: {len(v)} values for {len(pts)} landmarks")
    if len(pts) < least:
        raise InvalidArgumentError(f"{name}: {len(v)} given; expected at least {least}")
    if not np.isfinite(pts).all():
        raise InvalidArgumentError("landmarks: positions must be finite")
    return pts, v


def _covariance(jacobian: Array, sigma: float) -> Array:
    return np.asarray(sigma**2 * np.linalg.pinv(jacobian.T @ jacobian), dtype=np.float64)


def resect(landmarks: npt.ArrayLike, bearings: npt.ArrayLike, sigma_bearing: float = 0.01) -> Fix:
    """The pose from bearings (relative to the heading) to three or more landmarks."""
    pts, phi = _landmarks(landmarks, bearings, "bearings", 3)
    sigma = positive("sigma_bearing", sigma_bearing)
    b = np.exp(-1j * phi)
    a = (pts[:, 0] + 1j * pts[:, 1]) * b
    rows = np.column_stack([a.imag, a.real, -b.imag, -b.real])
    _, s, vt = np.linalg.svd(rows)
    s = np.concatenate([s, np.zeros(4 - len(s))])
    u, v = vt[-1, 0] + 1j * vt[-1, 1], vt[-1, 2] + 1j * vt[-1, 3]
    z = v / u
    theta = -np.angle(u)
    if np.mean(((pts[:, 0] + 1j * pts[:, 1] - z) * b * np.exp(-1j * theta)).real) < 0:
        theta += np.pi  # the other sign of the null vector: the ranges must be positive
    start = np.array([z.real, z.imag, wrap_angle(theta)])

    def residual(p: Array) -> Array:
        d = pts - p[:2]
        return wrap_angle(phi - (np.arctan2(d[:, 1], d[:, 0]) - p[2])) / sigma

    fit = optimize.least_squares(residual, start, xtol=1e-15, ftol=1e-15, gtol=1e-15)
    why = None
    if s[-2] <= DEGENERATE * s[0]:
        why = "the bearings do not fix the pose (the robot on the circle through the landmarks)"
    pose = np.array([fit.x[0], fit.x[1], wrap_angle(fit.x[2])])
    return Fix(pose, _covariance(fit.jac * sigma, sigma), pose[None], why)


def trilaterate(landmarks: npt.ArrayLike, ranges: npt.ArrayLike, sigma_range: float = 0.1) -> Fix:
    """The position from ranges to two (two candidates) or more landmarks."""
    pts, r = _landmarks(landmarks, ranges, "ranges", 2)
    sigma = positive("sigma_range", sigma_range)
    if np.any(r < 0):
        raise InvalidArgumentError("ranges: expected ranges >= 0")
    if len(pts) == 2:
        return _two_circles(pts, r, sigma)
    # |p - L_k|^2 = r_k^2 less the first: 2 (L_k - L_0) . p = r_0^2 - r_k^2 + |L_k|^2 - |L_0|^2.
    a = 2 * (pts[1:] - pts[0])
    rhs = r[0] ** 2 - r[1:] ** 2 + (pts[1:] ** 2).sum(axis=1) - (pts[0] ** 2).sum()
    s = np.linalg.svd(a, compute_uv=False)
    start, *_ = np.linalg.lstsq(a, rhs, rcond=None)
    line = len(s) < 2 or s[-1] <= DEGENERATE * s[0]
    if line:
        # The linear system fixes the position along the line only; off it, the first circle.
        d = (pts[-1] - pts[0]) / np.linalg.norm(pts[-1] - pts[0])
        foot = pts[0] + ((start - pts[0]) @ d) * d
        h = np.sqrt(max(r[0] ** 2 - float(np.sum((foot - pts[0]) ** 2)), 0.0))
        start = foot + h * np.array([-d[1], d[0]])

    def residual(p: Array) -> Array:
        return (np.hypot(*(pts - p).T) - r) / sigma

    fit = optimize.least_squares(residual, start, xtol=1e-15, ftol=1e-15, gtol=1e-15)
    if not line:
        return Fix(fit.x, _covariance(fit.jac * sigma, sigma), fit.x[None])
    off = fit.x - pts[0]
    mirror = pts[0] + 2 * (off @ d) * d - off
    return Fix(
        fit.x,
        _covariance(fit.jac * sigma, sigma),
        np.vstack([fit.x, mirror]),
        "the landmarks lie on one line: the position and its mirror image fit alike",
    )


def _two_circles(pts: Array, r: Array, sigma: float) -> Fix:
    d = float(np.linalg.norm(pts[1] - pts[0]))
    if d == 0:
        raise InvalidArgumentError("landmarks: two landmarks at one point fix nothing")
    a = (r[0] ** 2 - r[1] ** 2 + d**2) / (2 * d)
    h2 = r[0] ** 2 - a**2
    e = (pts[1] - pts[0]) / d
    foot = pts[0] + a * e
    if h2 < 0:
        return Fix(foot, np.full((2, 2), np.nan), np.zeros((0, 2)), "the circles do not meet")
    n = np.array([-e[1], e[0]]) * np.sqrt(h2)
    candidates = np.vstack([foot + n, foot - n])
    jac = (candidates[0] - pts) / np.maximum(r[:, None], 1e-12)
    return Fix(
        candidates[0],
        _covariance(jac / sigma * sigma, sigma),
        candidates,
        "two ranges leave two positions" if h2 > 0 else None,
    )


def range_bearing_residuals(
    landmarks: Array, ranges: Array, bearings: Array, pose: Array
) -> tuple[Array, Array]:
    """Residuals ``(2K,)`` (the K ranges' then the K bearings', wrapped) of features seen from
    ``pose`` and their Jacobian ``(2K, 3)`` in the pose (x, y, theta)."""
    d = landmarks - pose[:2]
    r_hat = np.hypot(d[:, 0], d[:, 1])
    e = np.concatenate(
        [ranges - r_hat, wrap_angle(bearings - (np.arctan2(d[:, 1], d[:, 0]) - pose[2]))]
    )
    j_range = np.column_stack([d / r_hat[:, None], np.zeros(len(d))])
    j_bearing = np.column_stack([-d[:, 1] / r_hat**2, d[:, 0] / r_hat**2, np.ones(len(d))])
    return e, np.vstack([j_range, j_bearing])


def locate(
    landmarks: npt.ArrayLike,
    ranges: npt.ArrayLike,
    bearings: npt.ArrayLike,
    sigma_range: float = 0.1,
    sigma_bearing: float = 0.01,
) -> Fix:
    """The pose from the ranges and bearings of two or more landmarks (see the module notes)."""
    pts, r = _landmarks(landmarks, ranges, "ranges", 2)
    _, phi = _landmarks(landmarks, bearings, "bearings", 2)
    weights = np.repeat(
        [1 / positive("sigma_range", sigma_range), 1 / positive("sigma_bearing", sigma_bearing)],
        len(r),
    )
    seen = r[:, None] * np.column_stack([np.cos(phi), np.sin(phi)])
    a, b = seen - seen.mean(axis=0), pts - pts.mean(axis=0)
    h = a.T @ b
    theta = np.arctan2(h[0, 1] - h[1, 0], h[0, 0] + h[1, 1])
    c, s = np.cos(theta), np.sin(theta)
    start = np.array([*(pts.mean(axis=0) - np.array([[c, -s], [s, c]]) @ seen.mean(axis=0)), theta])
    fit = optimize.least_squares(
        lambda p: weights * range_bearing_residuals(pts, r, phi, p)[0],
        start,
        jac=lambda p: weights[:, None] * range_bearing_residuals(pts, r, phi, p)[1],
        xtol=1e-12,
        ftol=1e-12,
    )
    pose = np.array([fit.x[0], fit.x[1], wrap_angle(fit.x[2])])
    jac = fit.jac
    why = None
    if np.linalg.matrix_rank(jac, tol=DEGENERATE * np.linalg.norm(jac)) < 3:
        why = "the features do not fix the pose"
    return Fix(pose, np.linalg.pinv(jac.T @ jac), pose[None], why)


def circle_of_poses(landmark: npt.ArrayLike, r: float, phi: float, n: int = 360) -> Array:
    """The poses ``(n, 3)`` from which landmark ``(x, y)`` is at range r and bearing phi: the
    circle of radius r about it, each heading facing it at phi ([PR] Table 6.5 without noise)."""
    m = as_vector("landmark", landmark)
    if m.shape != (2,):
        raise ShapeError(f"landmark: shape {m.shape}; expected (2,)")
    gamma = np.linspace(0, 2 * np.pi, int(n), endpoint=False)
    x, y = m[0] + r * np.cos(gamma), m[1] + r * np.sin(gamma)
    return np.column_stack([x, y, wrap_angle(gamma - np.pi - phi)])
