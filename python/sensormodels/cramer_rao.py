"""The Cramér-Rao bound of a pose from one scan against a map: the smallest covariance any
unbiased estimator of the pose (x, y, theta) can have, given the beam model's noise.

Each beam k measures z_k with density p(z | z*_k(x)) (the learned beam model, [PR] Table 6.1),
so its Fisher information about the pose is ``J(z*_k) g_k g_k^T``, where g_k is the gradient of
the expected range z*_k with respect to the pose and

    J(z*) = integral over z of (d p(z | z*) / d z*)^2 / p(z | z*)

the information one reading carries about its own expected range (1 / sigma_hit^2 for a pure
Gaussian; less where the short, max and random causes dilute it). The beams are independent given
the pose ([PR] eq. 6.2), so the scan's information is the sum, and the bound its inverse.

Computed numerically: g_k by central differences of an exact ray cast (the expected range of a
grid map is piecewise linear in the pose: exact away from a cell corner), J by the trapezoid rule
on a grid of z fine around z* (sigma_hit / 40) and coarse elsewhere, with d p / d z* of
:func:`density_slope` (the hit Gaussian's by a central difference, the short exponential's
normaliser in closed form). Departures: a max-range reading carries no information here (p_max
does not depend on z*, and the part of the hit Gaussian beyond the range is neglected); nor
does the short density's edge at z = z* (see :func:`density_slope`). A geometry that does not
fix the pose (a long corridor along its axis) has unbounded variance there: the bound is then
the pseudo-inverse's, with inf on the unfixed directions' diagonal.

Scan to scan (:func:`relative_bound`): the pose of scan b in scan a's frame when both scans are
noisy and the surface is not known. A surface one scan sees and the other does not says
nothing about the relative pose (its shape is free), so each scan's information is that of its
beams ending on surface the other scan sees too (:func:`seen_from`); with that shared surface
known, each scan fixes its own pose independently (the beams of the two are independent), and
the relative pose ``relative(x_a, x_b)`` has at least the covariance
``J_a C_a J_a^T + J_b C_b J_b^T`` (C the bounds of the shared beams, J the relative pose's
Jacobians). The shared surface itself is not known to a matcher either; on a room whose walls
the estimator must find too, the bound is reached all the same (tests/test_cramer_rao.py).

Scan to scan with the walls unknown (:func:`unknown_walls_bound`): the surface as nuisance
parameters. A grid map's surface is made of straight runs of cell faces (a wall along the grid
is one run; a diagonal wall a staircase of runs one or two cells long); each run a line of
unknown offset and orientation, estimated with the relative pose from both scans. The bound is
the pose block of the inverse of the joint information (the runs eliminated by their Schur
complement), the gauge fixed by pose a. A run one scan alone sees drops out by itself, and a
run seen by a beam or two of each scan (a step of a staircase) gives little: what a matcher
that learns the surface from the scans can reach, where :func:`relative_bound` assumes the
steps known. Knowing where each run starts and ends is still more than a matcher knows: this
bound too is below what any of them can do.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ._validation import as_pose, as_vector
from .errors import InvalidArgumentError
from .geometry import compose, wrap_angle
from .grid import CellState
from .models.beam import BeamParams
from .raycast import RayCaster

Array = npt.NDArray[np.float64]

#: Pose steps of the central differences: metres, metres, radians.
STEPS = (1e-5, 1e-5, 1e-6)

#: Forward and backward differences this far apart (relative, plus 1e-3) straddle a jump.
JUMP = 0.05


def range_information(params: BeamParams, z_exp: npt.ArrayLike) -> Array:
    """J(z*) of each expected range (1 / m^2): the Fisher information one reading carries about
    its expected range under ``params``."""
    z_exp = as_vector("z_exp", z_exp)
    sigma, top = params.sigma_hit, params.max_range
    coarse = np.linspace(0.0, top, 2001)
    out = np.zeros(len(z_exp))
    for k, e in enumerate(z_exp):
        if not 0.0 < e < top:
            continue  # a beam that expects no return says nothing about the pose
        fine = np.clip(e + sigma * np.linspace(-10.0, 10.0, 801), 0.0, top)
        z = np.unique(np.concatenate([coarse, fine]))
        z = z[z < top]  # the max-range reading: no information (see the module notes)
        p = params.pdf(z, e)
        dp = density_slope(params, z, e)
        integrand = np.where(p > 0, dp**2 / np.where(p > 0, p, 1.0), 0.0)
        out[k] = np.trapezoid(integrand, z)
    return out


def density_slope(params: BeamParams, z: npt.ArrayLike, e: npt.ArrayLike) -> Array:
    """d p(z | z*) / d z* at z* = ``e`` (broadcast against ``z``): the hit Gaussian's by a
    central difference (its mean, its range law and its truncation move with z*), the short
    exponential's through its normaliser eta = 1 / (1 - exp(-lambda z*)) on z < z*. The short
    density's edge at z = z* is left out: a jump moving with the parameter is not a regular
    model's information (a difference across it grows as one over the step). Counted, it made
    a reading of FR079's learned model carry 2.0 / sigma_hit^2 at 1 m and 0.89 at 3 m against
    0.74 and 0.77 without (the bound's median over 100 FR079 scans 0.28 cm, now 0.39)."""
    z, e = np.broadcast_arrays(np.asarray(z, dtype=float), np.asarray(e, dtype=float))
    h = params.sigma_hit * 1e-3
    hit = (params.components(z, e + h)["hit"] - params.components(z, e - h)["hit"]) / (2 * h)
    lam = params.lambda_short
    short = params.components(z, e)["short"]  # eta lambda exp(-lambda z) below z*
    eta = 1.0 / -np.expm1(-lam * e)
    slope: Array = params.z_hit * hit - params.z_short * short * eta * lam * np.exp(-lam * e)
    return slope


def range_gradients(
    caster: RayCaster, pose: npt.ArrayLike, angles: npt.ArrayLike, sensor_pose: npt.ArrayLike
) -> tuple[Array, Array]:
    """The expected ranges (K,) of the beams at bearings ``angles`` from robot pose ``pose``, and
    their gradients (K, 3) with respect to (x, y, theta): central differences, or where a step
    carries the beam past a wall's end (the forward and backward differences disagree) the
    one-sided difference of the piece the pose is on, the smaller: a difference across the
    jump is not a slope (12 of 36,000 beams of 100 FR079 scans; with them the bound's median
    was 3 % smaller)."""
    x = as_pose("pose", pose)
    bearings = as_vector("angles", angles)
    steps = np.diag(STEPS)
    poses = np.vstack([x, x + steps, x - steps])
    z = caster.cast(poses, bearings, sensor_pose=sensor_pose)
    forward = (z[1:4] - z[0]) / np.array(STEPS)[:, None]
    backward = (z[0] - z[4:7]) / np.array(STEPS)[:, None]
    central = (forward + backward) / 2
    jump = np.abs(forward - backward) > JUMP * (np.abs(forward) + np.abs(backward)) + 1e-3
    piece = np.where(np.abs(forward) < np.abs(backward), forward, backward)
    gradients = np.where(jump, piece, central).T
    return z[0], gradients


def pose_bound(
    caster: RayCaster,
    params: BeamParams,
    pose: npt.ArrayLike,
    angles: npt.ArrayLike,
    sensor_pose: npt.ArrayLike = (0.0, 0.0, 0.0),
) -> Array:
    """The Cramér-Rao bound (3, 3) of the pose (x, y, theta) from one scan of beams at bearings
    ``angles`` taken at ``pose`` on the caster's map, under the beam model ``params``."""
    return _inverse(pose_information(caster, params, pose, angles, sensor_pose))


def pose_information(
    caster: RayCaster,
    params: BeamParams,
    pose: npt.ArrayLike,
    angles: npt.ArrayLike,
    sensor_pose: npt.ArrayLike = (0.0, 0.0, 0.0),
    beams: npt.ArrayLike | None = None,
) -> Array:
    """The Fisher information (3, 3) about the pose of the scan of :func:`pose_bound`, or of
    its ``beams`` alone (a boolean mask over ``angles``)."""
    _require_exact(caster)
    z_exp, g = range_gradients(caster, pose, angles, sensor_pose)
    if beams is not None:
        keep = np.asarray(beams, dtype=bool)
        z_exp, g = z_exp[keep], g[keep]
    information: Array = (g * range_information(params, z_exp)[:, None]).T @ g
    return information


def _require_exact(caster: RayCaster) -> None:
    if caster.method not in ("exact", "marching"):
        raise InvalidArgumentError(
            f"caster: {caster.method}; expected an exact one (exact or marching): the bound "
            "differentiates the expected ranges"
        )


def _inverse(information: Array) -> Array:
    """The bound of an information matrix: its pseudo-inverse, inf on the diagonal of each
    coordinate an unfixed direction moves."""
    values, vectors = np.linalg.eigh(information)
    fixed = values > 1e-9 * max(values.max(), 1e-300)
    inverse = np.where(fixed, 1.0 / np.where(fixed, values, 1.0), 0.0)
    bound: Array = (vectors * inverse) @ vectors.T
    # Unbounded variance of each coordinate the unfixed directions move.
    moved = np.abs(vectors[:, ~fixed]).sum(axis=1) > 1e-6
    bound[np.diag_indices(3)] = np.where(moved, np.inf, np.diag(bound))
    return bound


def seen_from(
    caster: RayCaster,
    pose: npt.ArrayLike,
    other: npt.ArrayLike,
    angles: npt.ArrayLike,
    sensor_pose: npt.ArrayLike = (0.0, 0.0, 0.0),
) -> np.ndarray:
    """Which beams of the scan at ``pose`` end on a surface point the scan at ``other`` sees
    too: within its bearings' span and range, its own beam toward the point stopping there
    (within one cell: not hidden behind another wall)."""
    bearings = as_vector("angles", angles)
    robot, seer = as_pose("pose", pose), as_pose("other", other)
    here = compose(robot, as_pose("sensor_pose", sensor_pose))
    there = compose(seer, as_pose("sensor_pose", sensor_pose))
    z = caster.cast([robot], bearings, sensor_pose=sensor_pose)[0]
    heading = here[2] + bearings
    points = here[:2] + z[:, None] * np.column_stack([np.cos(heading), np.sin(heading)])
    gap = points - there[:2]
    distance = np.hypot(gap[:, 0], gap[:, 1])
    toward = wrap_angle(np.arctan2(gap[:, 1], gap[:, 0]) - there[2])
    lo, hi = bearings.min(), bearings.max()
    spanned = (
        (toward >= lo) & (toward <= hi) if hi - lo < 2 * np.pi - 0.1 else np.ones_like(z, bool)
    )
    back = caster.cast([seer], toward, sensor_pose=sensor_pose)[0]
    tolerance = caster.grid.resolution
    return (
        (z < caster.max_range)
        & spanned
        & (distance < caster.max_range)
        & (np.abs(back - distance) < tolerance)
    )


def relative_jacobians(pose_a: npt.ArrayLike, pose_b: npt.ArrayLike) -> tuple[Array, Array]:
    """The Jacobians (3, 3) of ``relative(pose_a, pose_b)`` (b in a's frame) with respect to
    ``pose_a`` and to ``pose_b``."""
    a, b = as_pose("pose_a", pose_a), as_pose("pose_b", pose_b)
    c, s = np.cos(a[2]), np.sin(a[2])
    dx, dy = b[0] - a[0], b[1] - a[1]
    turn = np.array([[c, s], [-s, c]])  # R(-theta_a)
    of_a = np.zeros((3, 3))
    of_a[:2, :2] = -turn
    of_a[:2, 2] = [-s * dx + c * dy, -c * dx - s * dy]
    of_a[2, 2] = -1.0
    of_b = np.eye(3)
    of_b[:2, :2] = turn
    return of_a, of_b


def relative_bound(
    caster: RayCaster,
    params: BeamParams,
    pose_a: npt.ArrayLike,
    pose_b: npt.ArrayLike,
    angles: npt.ArrayLike,
    sensor_pose: npt.ArrayLike = (0.0, 0.0, 0.0),
) -> Array:
    """The Cramér-Rao bound (3, 3) of the pose of scan b in scan a's frame, both scans of beams
    at bearings ``angles`` under ``params``, taken at ``pose_a`` and ``pose_b`` on the caster's
    map: each scan's information from the beams that end where the other scan sees (see the
    module notes)."""
    of_a, of_b = relative_jacobians(pose_a, pose_b)
    bounds = []
    for pose, other in ((pose_a, pose_b), (pose_b, pose_a)):
        both = seen_from(caster, pose, other, angles, sensor_pose)
        information = pose_information(caster, params, pose, angles, sensor_pose, both)
        bounds.append(_inverse(information))
    if not all(np.isfinite(b).all() for b in bounds):
        return np.full((3, 3), np.inf)
    out: Array = of_a @ bounds[0] @ of_a.T + of_b @ bounds[1] @ of_b.T
    return out


def unknown_walls_bound(
    caster: RayCaster,
    params: BeamParams,
    pose_a: npt.ArrayLike,
    pose_b: npt.ArrayLike,
    angles: npt.ArrayLike,
    sensor_pose: npt.ArrayLike = (0.0, 0.0, 0.0),
    runs: WallRuns | None = None,
) -> Array:
    """The Cramér-Rao bound (3, 3) of the pose of scan b in scan a's frame as
    :func:`relative_bound`, with each straight run of cell faces a line of unknown offset and
    orientation estimated from both scans (see the module notes). ``runs``: the caster's
    :class:`WallRuns`, to label the map once for many pairs."""
    runs = WallRuns(caster) if runs is None else runs
    pose_a, pose_b = as_pose("pose_a", pose_a), as_pose("pose_b", pose_b)
    shares = [runs.beams(params, pose, angles, sensor_pose) for pose in (pose_a, pose_b)]
    seen, which = np.unique(np.concatenate([shares[0][0], shares[1][0]]), return_inverse=True)
    columns = np.split(which, [len(shares[0][0])])  # each beam's run among those seen
    # Information of the runs (offset, turn) and between them and pose b: scan a's beams see
    # the runs only (its pose fixes the gauge), scan b's the runs and its pose.
    of_runs = np.zeros((len(seen), 2, 2))
    between = np.zeros((len(seen), 3, 2))
    pose = np.zeros((3, 3))
    for scan, ((_, g, h, info), column) in enumerate(zip(shares, columns, strict=True)):
        np.add.at(of_runs, column, info[:, None, None] * h[:, :, None] * h[:, None, :])
        if scan == 1:
            pose += (g * info[:, None]).T @ g
            np.add.at(between, column, info[:, None, None] * g[:, :, None] * h[:, None, :])
    turned = np.linalg.pinv(of_runs, rcond=1e-9, hermitian=True)
    reduced = pose - np.einsum("fij,fjk,flk->il", between, turned, between)
    # Into the relative pose's coordinates as information (its inverse then keeps inf on a
    # direction neither scan fixes, as pose_bound's does).
    _, of_b = relative_jacobians(pose_a, pose_b)
    back = np.linalg.inv(of_b)
    return _inverse(back.T @ reduced @ back)


class WallRuns:
    """The straight runs of cell faces of a caster's map: for each of the four kinds of face
    (on a vertical grid line facing -x or +x, on a horizontal one facing -y or +y) a label a
    face (-1: none), consecutive faces of a kind along one line a run; and where each run's
    middle is along its line. Cells are blocked as the caster blocks them (its unknown
    policy); off the map they are free, or blocked for a caster whose rays end at the border."""

    def __init__(self, caster: RayCaster) -> None:
        _require_exact(caster)
        grid = caster.grid
        state = np.asarray(grid.state)
        if caster.unknown == "free":
            blocked = state == CellState.OCCUPIED
        else:
            blocked = state != CellState.FREE
        pad = np.pad(blocked, 1, constant_values=caster.off_map == "hit")
        self.caster = caster
        left, right = pad[1:-1, :-1], pad[1:-1, 1:]  # either side of vertical line i: (h, w + 1)
        below, above = pad[:-1, 1:-1], pad[1:, 1:-1]  # either side of horizontal line j
        self.labels: dict[str, np.ndarray] = {}
        self.count = 0
        for kind, faces, axis in (
            ("x-", right & ~left, 0),
            ("x+", left & ~right, 0),
            ("y-", above & ~below, 1),
            ("y+", below & ~above, 1),
        ):
            self.labels[kind] = self._label(faces, axis)
        self.middles = self._middles()

    def _label(self, faces: np.ndarray, axis: int) -> np.ndarray:
        """Runs of ``faces`` along ``axis`` (0: along a vertical line's rows), labelled from
        ``self.count + 1`` on."""
        lines = faces if axis == 0 else faces.T
        before = np.vstack([np.zeros((1, lines.shape[1]), bool), lines[:-1]])
        starts = lines & ~before
        ids = np.cumsum(starts.ravel(order="F")).reshape(lines.shape, order="F") + self.count
        self.count = int(ids.max(initial=self.count))
        out = np.where(lines, ids, -1)
        return out if axis == 0 else out.T

    def _middles(self) -> np.ndarray:
        """Each run's middle along its line, in cells (index 0, no run, at 0)."""
        low = np.full(self.count + 1, np.inf)
        high = np.full(self.count + 1, -np.inf)
        for kind, label in self.labels.items():
            j, i = np.nonzero(label >= 0)
            along = j if kind[0] == "x" else i
            np.minimum.at(low, label[j, i], along)
            np.maximum.at(high, label[j, i], along + 1)
        low[0] = high[0] = 0.0
        return (low + high) / 2

    def beams(
        self,
        params: BeamParams,
        pose: np.ndarray,
        angles: npt.ArrayLike,
        sensor_pose: npt.ArrayLike,
    ) -> tuple[np.ndarray, Array, Array, Array]:
        """The beams of a scan at ``pose`` that end on a run: the run's label, the gradient of
        the expected range with respect to the pose (K, 3) and to the run's offset and turn
        (K, 2), and the information each reading carries (1 / m^2)."""
        z, g = range_gradients(self.caster, pose, angles, sensor_pose)
        info = range_information(params, z)
        z = np.where(info > 0, z, 0.0)  # a beam with no return ends nowhere
        sensor = compose(pose, as_pose("sensor_pose", sensor_pose))
        heading = sensor[2] + as_vector("angles", angles)
        u = np.column_stack([np.cos(heading), np.sin(heading)])
        grid = self.caster.grid
        res, origin = grid.resolution, np.asarray(grid.origin[:2])
        cell = (sensor[:2] + z[:, None] * u - origin) / res
        near = np.abs(cell - np.round(cell))
        # The grid line the end point is nearer to; where that holds no face (an end point on
        # a cell's corner, or on a line through a wall's inside), the other.
        vertical = self._face(cell, u, info, True)
        horizontal = self._face(cell, u, info, False)
        on_x = np.where(near[:, 0] < near[:, 1], vertical >= 0, horizontal < 0)
        run = np.where(on_x, vertical, horizontal)
        normal = np.where(on_x, u[:, 0], u[:, 1])  # the beam along the face's normal axis
        keep = run > 0
        run = run[keep]
        along = np.where(on_x, cell[:, 1], cell[:, 0])[keep]
        slope = 1.0 / normal[keep]  # dz / d offset: the face moved along its axis
        arm = (along - self.middles[run]) * res  # a turn about the middle moves it by arm
        h = slope[:, None] * np.column_stack([np.ones_like(arm), arm])
        return run, g[keep], h, info[keep]

    def _face(
        self, cell: np.ndarray, u: np.ndarray, info: np.ndarray, vertical: bool
    ) -> np.ndarray:
        """The run of the face on a vertical (or horizontal) grid line each end point
        ``cell`` (grid coordinates) of a beam along ``u`` with information ``info`` is on, or
        -1."""
        axis = 0 if vertical else 1
        line = np.round(cell[:, axis]).astype(int)
        across = np.floor(cell[:, 1 - axis]).astype(int)
        toward_more = u[:, axis] > 0  # it meets the face of a cell at larger x (or y)
        out = np.full(len(cell), -1)
        for kind, more in (("-", True), ("+", False)):
            label = self.labels[("x" if vertical else "y") + kind]
            j, i = (across, line) if vertical else (line, across)
            mine = (toward_more == more) & (info > 0)
            mine &= (j >= 0) & (j < label.shape[0]) & (i >= 0) & (i < label.shape[1])
            out[mine] = label[j[mine], i[mine]]
        return out
