"""Point-to-line ICP (Censi's PL-ICP family; here the plain linearised form of Chen & Medioni
1992 in 2-D) with scipy's KD-tree: the baseline the likelihood-field matcher is compared with;
:func:`point_to_fitted_line`, its symmetric form on lines fitted to each scan's
neighbourhoods (a second baseline: docs/relations.md); and :func:`point_to_polyline`, the
symmetric form on each scan's polyline, a refinement of the matcher's pose for a laser whose
noise is small against the spacing of its end points (docs/matcher_bound.md).

Each iteration pairs every end point of the new scan (at the current estimate) with the
nearest end point of the reference, keeps pairs closer than ``max_distance`` (shrunk to three
times the median pair distance once the estimate settles), and solves the linearised
least-squares problem sum (n_q . (R p + t - q))^2 for a small rotation and the translation,
n_q the reference's normal at q from the line through its neighbours.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from ._validation import as_pose, positive
from .errors import InvalidArgumentError
from .geometry import compose
from .matching import joins
from .scan import LaserScan, robot_end_points


def _normals(points: np.ndarray) -> np.ndarray:
    """Unit normals of the polyline through consecutive points (central differences)."""
    tangent = np.gradient(points, axis=0)
    normal = np.column_stack([-tangent[:, 1], tangent[:, 0]])
    return normal / np.maximum(np.linalg.norm(normal, axis=1, keepdims=True), 1e-12)


def point_to_line(
    reference: LaserScan,
    scan: LaserScan,
    guess: npt.ArrayLike = (0.0, 0.0, 0.0),
    sensor_pose: npt.ArrayLike = (0.0, 0.0, 0.0),
    max_distance: float = 0.5,
    iterations: int = 50,
) -> np.ndarray:
    """The pose of ``scan``'s robot frame in ``reference``'s by point-to-line ICP from
    ``guess``."""
    q, _ = robot_end_points(reference, sensor_pose)
    p, _ = robot_end_points(scan, sensor_pose)
    if len(q) < 3 or len(p) < 3:
        raise InvalidArgumentError("scan: point-to-line ICP needs at least 3 end points in each")
    normals = _normals(q)
    tree = cKDTree(q)
    pose = as_pose("guess", guess).copy()
    limit = float(max_distance)
    for _ in range(iterations):
        moved = compose(pose, np.column_stack([p, np.zeros(len(p))]))[:, :2]
        dist, k = tree.query(moved)
        keep = dist < limit
        if keep.sum() < 3:
            break
        m, target, n = moved[keep], q[k[keep]], normals[k[keep]]
        # d/dtheta of R p about the current estimate's origin: (-(y - y0), x - x0).
        arm = m - pose[:2]
        a = np.column_stack([n[:, 0], n[:, 1], n[:, 0] * -arm[:, 1] + n[:, 1] * arm[:, 0]])
        b = -np.einsum("ij,ij->i", n, m - target)
        step, *_ = np.linalg.lstsq(a, b, rcond=None)
        pose = np.array([pose[0] + step[0], pose[1] + step[1], pose[2] + step[2]])
        limit = max(min(limit, 3 * float(np.median(dist[keep]))), 0.05)
        if np.abs(step[:2]).max() < 1e-6 and abs(step[2]) < 1e-7:
            break
    return pose


def _fitted_lines(points: np.ndarray, radius: float) -> tuple[np.ndarray, np.ndarray]:
    """Each point's local line, fitted (principal axes) to the points within ``radius`` of it:
    the centroid and unit normal of those that have at least 4 neighbours and lie along a line
    (the smaller spread at most a quarter of the larger, in variance), ``(K, 2)`` each."""
    groups = cKDTree(points).query_ball_point(points, radius)
    centres, normals = [], []
    for group in groups:
        if len(group) < 4:
            continue
        near = points[group]
        centre = near.mean(axis=0)
        spread, axes = np.linalg.eigh(np.cov((near - centre).T, bias=True))
        if spread[0] <= 0.25 * spread[1]:
            centres.append(centre)
            normals.append(axes[:, 0])
    return np.reshape(centres, (-1, 2)), np.reshape(normals, (-1, 2))


def _on_lines(
    points: np.ndarray, centres: np.ndarray, normals: np.ndarray, tree: cKDTree
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each of ``points`` against the fitted line whose centre (``tree``) is nearest: the
    distance to that centre, the residual n . (p - c) and the line's normal n."""
    dist, k = tree.query(points)
    return dist, np.einsum("ij,ij->i", normals[k], points - centres[k]), normals[k]


def _perp(v: np.ndarray) -> np.ndarray:
    """Each row turned a quarter turn anticlockwise: d(R v)/dtheta at R = I."""
    return np.column_stack([-v[:, 1], v[:, 0]])


def point_to_fitted_line(
    reference: LaserScan,
    scan: LaserScan,
    guess: npt.ArrayLike = (0.0, 0.0, 0.0),
    sensor_pose: npt.ArrayLike = (0.0, 0.0, 0.0),
    radius: float = 0.1,
    max_distance: float = 0.1,
    iterations: int = 30,
) -> np.ndarray:
    """The pose of ``scan``'s robot frame in ``reference``'s by symmetric point-to-line ICP on
    fitted lines, from ``guess`` (a refinement: start it within ``max_distance``): each scan's
    end points against lines fitted to the other's within ``radius`` (:func:`_fitted_lines`),
    so that a residual holds one point's noise and a line's average of its neighbours', not a
    second point's (as :func:`point_to_line`'s do); residuals beyond three robust standard
    deviations (1.4826 MAD, at least 3 mm) left out each iteration; Gauss-Newton on both sets
    at once."""
    radius, max_distance = positive("radius", radius), positive("max_distance", max_distance)
    q, _ = robot_end_points(reference, sensor_pose)
    p, _ = robot_end_points(scan, sensor_pose)
    ref_lines, scan_lines = _fitted_lines(q, radius), _fitted_lines(p, radius)
    if len(ref_lines[0]) < 3 or len(scan_lines[0]) < 3:
        raise InvalidArgumentError("scan: fewer than 3 end points on a fitted line in a scan")
    ref_tree, scan_tree = cKDTree(ref_lines[0]), cKDTree(scan_lines[0])
    return _symmetric(
        p,
        q,
        as_pose("guess", guess),
        lambda moved: _on_lines(moved, *ref_lines, ref_tree),
        lambda seen: _on_lines(seen, *scan_lines, scan_tree),
        (max_distance, 0.003, 1e-7),
        iterations,
    )


def _symmetric(
    p: np.ndarray,
    q: np.ndarray,
    guess: np.ndarray,
    on_reference: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]],
    on_scan: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]],
    limits: tuple[float, float, float],
    iterations: int,
) -> np.ndarray:
    """Symmetric ICP from ``guess``: the scan's points ``p`` (its frame) against the
    reference's surface, the reference's ``q`` against the scan's, each surface a function of
    points in its own frame giving their distance to it, residual n . (x - x') and normal n.
    Pairs farther than ``limits[0]`` and residuals beyond three robust standard deviations
    (1.4826 MAD, at least ``limits[1]``) left out each iteration; Gauss-Newton on both sets at
    once until a step moves less than ``limits[2]`` m (a tenth of that in radians)."""
    far, floor, still = limits
    pose = guess.copy()
    for _ in range(iterations):
        c, s = np.cos(pose[2]), np.sin(pose[2])
        rotation = np.array([[c, -s], [s, c]])
        # The scan's points in the reference's frame on its surface: r = n . (R p + t - x'),
        # d/dt n, d/dtheta n . perp(R p).
        moved = p @ rotation.T + pose[:2]
        d1, r1, n1 = on_reference(moved)
        rows1 = np.column_stack([n1, np.einsum("ij,ij->i", n1, _perp(moved - pose[:2]))])
        # The reference's points in the scan's frame on the scan's surface: r = n . (R^T (q -
        # t) - x'), d/dt -(R n), d/dtheta perp(R n) . (q - t).
        d2, r2, n2 = on_scan((q - pose[:2]) @ rotation)
        world = n2 @ rotation.T
        rows2 = np.column_stack([-world, np.einsum("ij,ij->i", _perp(world), q - pose[:2])])
        a, b = np.vstack([rows1, rows2]), -np.concatenate([r1, r2])
        near = np.concatenate([d1, d2]) < far
        if near.sum() < 3:
            break
        good = near & (np.abs(b) < 3 * max(1.4826 * float(np.median(np.abs(b[near]))), floor))
        step, *_ = np.linalg.lstsq(a[good], b[good], rcond=None)
        pose = pose + step
        if np.abs(step[:2]).max() < still and abs(step[2]) < still / 10:
            break
    return pose


def _polyline(scan: LaserScan, sensor_pose: npt.ArrayLike, join: float) -> tuple[np.ndarray, ...]:
    """``scan``'s valid end points in its robot frame, and the segments joining consecutive
    ones closer than ``join`` plus three beam spacings at their range
    (:func:`sensormodels.matching.joins`): their starts and ends ``(S, 2)``."""
    points, ends = joins(scan, sensor_pose, join)
    return points, points[ends - 1], points[ends]


def _on_polyline(
    points: np.ndarray, starts: np.ndarray, ends: np.ndarray, tree: cKDTree
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Each of ``points`` against its nearest segment among the four whose middles (``tree``)
    are nearest: the distance, the residual n . (p - q) and the segment's unit normal n."""
    _, near = tree.query(points, k=min(4, len(starts)))
    near = near.reshape(len(points), -1)
    best = np.full(len(points), np.inf)
    residual, normal = np.zeros(len(points)), np.zeros_like(points)
    for k in near.T:
        a, d = starts[k], ends[k] - starts[k]
        length2 = np.maximum(np.einsum("ij,ij->i", d, d), 1e-18)
        t = np.clip(np.einsum("ij,ij->i", points - a, d) / length2, 0.0, 1.0)
        gap = points - (a + t[:, None] * d)
        dist = np.hypot(gap[:, 0], gap[:, 1])
        n = _perp(d) / np.sqrt(length2)[:, None]
        better = dist < best
        best[better], normal[better] = dist[better], n[better]
        residual[better] = np.einsum("ij,ij->i", n[better], gap[better])
    return best, residual, normal


def point_to_polyline(
    reference: LaserScan,
    scan: LaserScan,
    guess: npt.ArrayLike = (0.0, 0.0, 0.0),
    sensor_pose: npt.ArrayLike = (0.0, 0.0, 0.0),
    join: float = 0.1,
    max_distance: float = 0.1,
    iterations: int = 30,
) -> np.ndarray:
    """The pose of ``scan``'s robot frame in ``reference``'s by symmetric ICP on polylines,
    from ``guess`` (a refinement: start it within ``max_distance``, from
    :func:`sensormodels.matching.match_scans`' pose for instance): each scan's end points
    against the other's polyline (:func:`_polyline`, joined as ``join`` says), the distance to
    the nearest segment's line, so that a surface both scans sample is matched between its
    samples; pairs farther than ``max_distance`` and residuals beyond three robust standard
    deviations (1.4826 MAD, at least 2 mm) left out each iteration; Gauss-Newton on both sets
    at once. Measured (docs/matcher_bound.md): on simulated scans with 1 cm noise it comes
    nearer the Cramér-Rao bound than the matcher's field; with the noise of a learned beam
    model (5.5 cm) farther: a polyline through such noisy points is a poor surface."""
    join, max_distance = positive("join", join), positive("max_distance", max_distance)
    q, q_starts, q_ends = _polyline(reference, sensor_pose, join)
    p, p_starts, p_ends = _polyline(scan, sensor_pose, join)
    if len(q_starts) < 3 or len(p_starts) < 3:
        raise InvalidArgumentError("scan: fewer than 3 segments joining end points in a scan")
    q_tree, p_tree = cKDTree((q_starts + q_ends) / 2), cKDTree((p_starts + p_ends) / 2)
    return _symmetric(
        p,
        q,
        as_pose("guess", guess),
        lambda moved: _on_polyline(moved, q_starts, q_ends, q_tree),
        lambda seen: _on_polyline(seen, p_starts, p_ends, p_tree),
        (max_distance, 0.002, 1e-8),
        iterations,
    )
