"""Point-to-line ICP (Censi's PL-ICP family; here the plain linearised form of Chen & Medioni
1992 in 2-D) with scipy's KD-tree: the baseline the likelihood-field matcher is compared with;
and :func:`point_to_fitted_line`, its symmetric form on lines fitted to each scan's
neighbourhoods (a second baseline: docs/relations.md).

Each iteration pairs every end point of the new scan (at the current estimate) with the
nearest end point of the reference, keeps pairs closer than ``max_distance`` (shrunk to three
times the median pair distance once the estimate settles), and solves the linearised
least-squares problem sum (n_q . (R p + t - q))^2 for a small rotation and the translation,
n_q the reference's normal at q from the line through its neighbours.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from ._validation import as_pose, positive
from .errors import InvalidArgumentError
from .geometry import compose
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


def _against_lines(
    points: np.ndarray, centres: np.ndarray, normals: np.ndarray, limit: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``points`` paired with the nearest fitted line's centre within ``limit``: the kept
    points, their residuals n . (p - c) and the lines' normals."""
    dist, k = cKDTree(centres).query(points)
    keep = dist < limit
    n = normals[k[keep]]
    return points[keep], np.einsum("ij,ij->i", n, points[keep] - centres[k[keep]]), n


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
    pose = as_pose("guess", guess).copy()
    for _ in range(iterations):
        c, s = np.cos(pose[2]), np.sin(pose[2])
        rotation = np.array([[c, -s], [s, c]])
        # The scan's points in the reference's frame on the reference's lines: r = n . (R p + t
        # - c), d/dt n, d/dtheta n . perp(R p).
        kept, r1, n1 = _against_lines(p @ rotation.T + pose[:2], *ref_lines, max_distance)
        rows1 = np.column_stack([n1, np.einsum("ij,ij->i", n1, _perp(kept - pose[:2]))])
        # The reference's points in the scan's frame on the scan's lines: r = (R n) . (q - t)
        # - n . c, d/dt -(R n), d/dtheta perp(R n) . (q - t).
        seen, r2, n2 = _against_lines((q - pose[:2]) @ rotation, *scan_lines, max_distance)
        world = n2 @ rotation.T
        arm = seen @ rotation.T
        rows2 = np.column_stack([-world, np.einsum("ij,ij->i", _perp(world), arm)])
        a, b = np.vstack([rows1, rows2]), -np.concatenate([r1, r2])
        if len(b) < 3:
            break
        good = np.abs(b) < 3 * max(1.4826 * float(np.median(np.abs(b))), 0.003)
        step, *_ = np.linalg.lstsq(a[good], b[good], rcond=None)
        pose = pose + step
        if np.abs(step[:2]).max() < 1e-7 and abs(step[2]) < 1e-8:
            break
    return pose
