"""Point-to-line ICP (Censi's PL-ICP family; here the plain linearised form of Chen & Medioni
1992 in 2-D) with scipy's KD-tree: the baseline the likelihood-field matcher is compared with.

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

from ._validation import as_pose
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
