"""The one contract of the measurement models: what the particle filter, the command line and
the evaluation code may rely on, and the layer that every range model shares.

A measurement model is bound, when it is built, to whatever it needs besides the measurement
and the poses (a ray caster, a field on a grid, a landmark map). It answers

- ``log_likelihood(measurement, poses (N, 3), *, sensor_pose, max_beams, tempering) -> (N,)``:
  log p(z | x, m) for each pose, in nats, NaN for a non-finite pose;
- ``counts(measurement, *, max_beams, poses=None) -> dict``: how many of the measurement's parts
  (a scan's beams) ``log_likelihood`` scores (``"scored"``) and why the others are left out.

Two departures from [PR], the same for every model and applied only here: ``max_beams`` keeps
that many of the scorable beams, evenly spread (AMCL's ``max_beams``), and ``tempering`` t
multiplies the log-likelihood (p^t: as if the beams carried that fraction of independent
evidence; the lecture's "Summary Beam-based Model": "Overconfident!").
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from .._validation import as_float_array, as_pose, as_poses, real
from ..errors import InvalidArgumentError
from ..scan import LaserScan, spread

Array = npt.NDArray[np.float64]


@runtime_checkable
class SensorModel(Protocol):
    """What every measurement model answers (see the module notes)."""

    def log_likelihood(
        self,
        measurement: Any,
        poses: npt.ArrayLike,
        *,
        sensor_pose: npt.ArrayLike = ...,
        max_beams: int | None = ...,
        tempering: float = ...,
    ) -> Array: ...

    def counts(
        self, measurement: Any, *, max_beams: int | None = ..., poses: npt.ArrayLike | None = ...
    ) -> dict[str, int]: ...


@dataclass(frozen=True)
class Beams:
    """The readings of a scan that a model scores: ranges (+inf for no return where the model
    scores those), bearings, counts of the beams left out, by reason, and for sensors whose
    beams do not share an origin (a sonar ring) each beam's mounting pose ``(K, 3)``."""

    ranges: Array
    angles: Array
    left_out: dict[str, int]
    mounts: Array | None = None


def check_tempering(tempering: float) -> float:
    """``tempering`` as a float, or an error unless it is a positive finite exponent."""
    t = real("tempering", tempering)
    if not (np.isfinite(t) and t > 0):
        raise InvalidArgumentError(f"tempering: {tempering}; expected a positive exponent")
    return t


class ContractModel(ABC):
    """``log_likelihood`` as the contract states it, over a subclass's :meth:`_evaluate`:
    the arguments checked, the untempered values computed, the tempering applied."""

    def log_likelihood(
        self,
        measurement: Any,
        poses: npt.ArrayLike,
        *,
        sensor_pose: npt.ArrayLike = (0.0, 0.0, 0.0),
        max_beams: int | None = None,
        tempering: float = 1.0,
    ) -> Array:
        """log p(z | pose, map)^tempering for each of N poses ``(N, 3)``: ``(N,)``."""
        t = check_tempering(tempering)
        p = as_poses("poses", poses, finite=False)
        mount = as_pose("sensor_pose", sensor_pose)
        values = self._evaluate(measurement, p, mount, max_beams)
        with np.errstate(over="ignore"):  # a huge exponent takes log p to -inf: its limit
            return values * t if t != 1.0 else values

    @abstractmethod
    def _evaluate(
        self, measurement: Any, poses: Array, sensor_pose: Array, max_beams: int | None
    ) -> Array:
        """Untempered log-likelihoods ``(N,)``."""


class RangeModel(ContractModel):
    """The shared layer of the range-finder models: the scan checked, its scorable beams chosen
    by the model, ``max_beams`` and ``tempering`` applied the same way for each.

    A subclass says which beams it scores (:meth:`_scorable`: indices and the counts of the rest)
    and scores them (:meth:`_score`, which also says how many it used: fewer than it was given
    where the poses decide, as with beam skipping)."""

    def _evaluate(
        self, measurement: Any, poses: Array, sensor_pose: Array, max_beams: int | None
    ) -> Array:
        values, _ = self._score(self.beams(measurement, max_beams), poses, sensor_pose)
        return values

    def counts(
        self,
        measurement: Any,
        *,
        max_beams: int | None = None,
        poses: npt.ArrayLike | None = None,
        sensor_pose: npt.ArrayLike = (0.0, 0.0, 0.0),
    ) -> dict[str, int]:
        """How many beams :meth:`log_likelihood` scores (``"scored"``) and how many it leaves
        out, by reason. Pose-independent unless the model skips beams by the poses (then pass
        the poses, or ``"scored"`` counts the beams before skipping)."""
        beams = self.beams(measurement, max_beams)
        counts = dict(beams.left_out)
        scored = beams.ranges.size
        if poses is not None:
            p = as_poses("poses", poses, finite=False)
            _, scored = self._score(beams, p, as_pose("sensor_pose", sensor_pose))
            counts["skipped_by_poses"] = beams.ranges.size - scored
        counts["scored"] = int(scored)
        return counts

    #: The measurement type the model scores.
    measurement: type = LaserScan

    def beams(self, measurement: Any, max_beams: int | None = None) -> Beams:
        """The beams of ``measurement`` (a :attr:`measurement`) this model scores,
        ``max_beams`` of them evenly spread."""
        if not isinstance(measurement, self.measurement):
            raise InvalidArgumentError(
                f"scan: expected a {self.measurement.__name__}, got {type(measurement).__name__}"
            )
        scan: Any = measurement  # a LaserScan or a SonarScan: both have angles
        use, ranges, left_out = self._scorable(scan)
        kept, left_out["max_beams"] = spread(np.arange(use.size), max_beams)
        mounts = getattr(scan, "mounts", None)
        return Beams(
            np.ascontiguousarray(as_float_array("ranges", ranges[kept])),
            np.ascontiguousarray(scan.angles[use[kept]]),
            left_out,
            None if mounts is None else np.ascontiguousarray(mounts[use[kept]]),
        )

    @abstractmethod
    def _scorable(self, scan: Any) -> tuple[np.ndarray, Array, dict[str, int]]:
        """Indices of the beams to score, their ranges as the model reads them, and the
        counts of the beams left out, by reason."""

    @abstractmethod
    def _score(self, beams: Beams, poses: Array, sensor_pose: Array) -> tuple[Array, int]:
        """Untempered log-likelihoods ``(N,)`` of ``beams`` and the number of beams used."""


class PartsModel(ContractModel):
    """The shared layer of the models of the lecture's other sensors (IR, bumpers, compass,
    GPS): a measurement of K parts (one reading each), the parts it can score chosen by the
    model, ``max_beams`` and ``tempering`` applied as for the range models, and NaN for a
    non-finite pose.

    A subclass says which parts it scores (:meth:`_usable`) and gives their log densities
    (:meth:`log_parts`, ``(N, K')``), so that the log-likelihood is their sum."""

    #: The measurement type (or types) the model scores.
    measurement: type | tuple[type, ...]

    def _evaluate(
        self, measurement: Any, poses: Array, sensor_pose: Array, max_beams: int | None
    ) -> Array:
        use, _ = self.parts(measurement, max_beams)
        finite = np.isfinite(poses).all(axis=1)
        values = np.full(len(poses), np.nan)
        values[finite] = self.log_parts(measurement, use, poses[finite], sensor_pose).sum(axis=1)
        return values

    def counts(
        self,
        measurement: Any,
        *,
        max_beams: int | None = None,
        poses: npt.ArrayLike | None = None,
        sensor_pose: npt.ArrayLike = (0.0, 0.0, 0.0),
    ) -> dict[str, int]:
        """How many parts :meth:`log_likelihood` scores (``"scored"``) and why the others are
        left out (never by the poses)."""
        use, left_out = self.parts(measurement, max_beams)
        return {**left_out, "scored": int(use.size)}

    def parts(self, measurement: Any, max_beams: int | None = None) -> tuple[np.ndarray, dict]:
        """Indices of the parts scored, ``max_beams`` of them evenly spread, and the counts of
        those left out, by reason."""
        if not isinstance(measurement, self.measurement):
            kinds = self.measurement if isinstance(self.measurement, tuple) else (self.measurement,)
            raise InvalidArgumentError(
                f"measurement: expected a {' or '.join(k.__name__ for k in kinds)}, "
                f"got {type(measurement).__name__}"
            )
        use, left_out = self._usable(measurement)
        kept, left_out["max_beams"] = spread(np.arange(use.size), max_beams)
        return use[kept], left_out

    @abstractmethod
    def _usable(self, measurement: Any) -> tuple[np.ndarray, dict[str, int]]:
        """Indices of the parts that can be scored and the counts of the rest, by reason."""

    @abstractmethod
    def log_parts(
        self, measurement: Any, use: np.ndarray, poses: Array, sensor_pose: Array
    ) -> Array:
        """Log densities ``(N, len(use))`` of the parts ``use`` from each robot pose."""
