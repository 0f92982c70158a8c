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
on a grid of z fine around z* (sigma_hit / 40) and coarse elsewhere, with d p / d z* by a central
difference. Departure: a max-range reading carries no information here (p_max does not depend
on z*, and the part of the hit Gaussian beyond the range is neglected). A geometry that does not
fix the pose (a long corridor along its axis) has unbounded variance there: the bound is then
the pseudo-inverse's, with inf on the unfixed directions' diagonal.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from ._validation import as_pose, as_vector
from .errors import InvalidArgumentError
from .models.beam import BeamParams
from .raycast import RayCaster

Array = npt.NDArray[np.float64]

#: Pose steps of the central differences: metres, metres, radians.
STEPS = (1e-5, 1e-5, 1e-6)


def range_information(params: BeamParams, z_exp: npt.ArrayLike) -> Array:
    """J(z*) of each expected range (1 / m^2): the Fisher information one reading carries about
    its expected range under ``params``."""
    z_exp = as_vector("z_exp", z_exp)
    sigma, top = params.sigma_hit, params.max_range
    coarse = np.linspace(0.0, top, 2001)
    out = np.zeros(len(z_exp))
    h = sigma * 1e-3
    for k, e in enumerate(z_exp):
        if not 0.0 < e < top:
            continue  # a beam that expects no return says nothing about the pose
        fine = np.clip(e + sigma * np.linspace(-10.0, 10.0, 801), 0.0, top)
        z = np.unique(np.concatenate([coarse, fine]))
        z = z[z < top]  # the max-range reading: no information (see the module notes)
        p = params.pdf(z, e)
        dp = (params.pdf(z, e + h) - params.pdf(z, e - h)) / (2 * h)
        integrand = np.where(p > 0, dp**2 / np.where(p > 0, p, 1.0), 0.0)
        out[k] = np.trapezoid(integrand, z)
    return out


def range_gradients(
    caster: RayCaster, pose: npt.ArrayLike, angles: npt.ArrayLike, sensor_pose: npt.ArrayLike
) -> tuple[Array, Array]:
    """The expected ranges (K,) of the beams at bearings ``angles`` from robot pose ``pose``, and
    their gradients (K, 3) with respect to (x, y, theta)."""
    x = as_pose("pose", pose)
    bearings = as_vector("angles", angles)
    steps = np.diag(STEPS)
    poses = np.vstack([x, x + steps, x - steps])
    z = caster.cast(poses, bearings, sensor_pose=sensor_pose)
    gradients = (z[1:4] - z[4:7]).T / (2 * np.array(STEPS))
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
    if caster.method not in ("exact", "marching"):
        raise InvalidArgumentError(
            f"caster: {caster.method}; expected an exact one (exact or marching): the bound "
            "differentiates the expected ranges"
        )
    z_exp, g = range_gradients(caster, pose, angles, sensor_pose)
    information = (g * range_information(params, z_exp)[:, None]).T @ g
    values, vectors = np.linalg.eigh(information)
    fixed = values > 1e-9 * max(values.max(), 1e-300)
    inverse = np.where(fixed, 1.0 / np.where(fixed, values, 1.0), 0.0)
    bound: Array = (vectors * inverse) @ vectors.T
    # Unbounded variance of each coordinate the unfixed directions move.
    moved = np.abs(vectors[:, ~fixed]).sum(axis=1) > 1e-6
    bound[np.diag_indices(3)] = np.where(moved, np.inf, np.diag(bound))
    return bound
