"""nav2_amcl's three laser scorings, on per-beam quantities computed beforehand.

Each reproduces one ``sensorFunction`` of nav2_amcl (``src/sensors/laser/``), term by term:

- ``beam`` (``beam_model.cpp``): per used beam, ``pz = z_hit exp(-(z - z*)^2 / 2 sigma^2)``,
  plus ``z_short lambda exp(-lambda z)`` when z < z*, plus ``z_max`` when z == range_max, plus
  ``z_rand / range_max`` when z < range_max; the particle's weight is multiplied by
  ``1 + sum pz^3``.
- ``likelihood_field`` (``likelihood_field_model.cpp``): max-range and NaN readings skipped;
  z the distance from the end point's cell to the nearest obstacle, capped at
  ``laser_likelihood_max_dist`` (that cap off the map); ``pz = z_hit exp(-z^2 / 2 sigma^2) +
  z_rand / range_max``; the factor is ``1 + sum pz^3``.
- ``likelihood_field_prob`` (``likelihood_field_model_prob.cpp``): the same pz, multiplied over
  the beams (``exp(sum log pz)``), as [PR] Table 6.3 does up to the Gaussian's normalisation;
  nav2 asserts pz <= 1. Its beam skipping (``do_beamskip``, off by default) is not reproduced.

The cube sum has no probabilistic meaning (nav2's comment calls it ad hoc): a learned mixture's
weights mean something else there, which is why :mod:`.export` translates rather than copies.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from typing import Any

import numpy as np

from ..errors import InvalidArgumentError


@dataclass(frozen=True)
class BeamQuantities:
    """What nav2 scores, per pose and used beam (any leading shape, beams last): the reading
    ``z`` (broadcast against the poses), the beam model's ray-cast ``z_star`` and the field
    models' end-point ``distance`` (inf off the map, NaN for a skipped beam), each computed only
    for the model that needs it, and the laser's ``range_max``."""

    z: np.ndarray
    z_star: np.ndarray
    distance: np.ndarray
    range_max: float


#: nav2's laser_model_type values.
NAV2_LASER_MODELS = ("beam", "likelihood_field", "likelihood_field_prob")


@dataclass(frozen=True)
class Nav2Laser:
    """The laser numbers of a nav2 parameter file, as nav2 reads them (unnormalised; the beam
    weights need not sum to 1). ``laser_likelihood_max_dist`` is the field models' distance cap,
    ``lambda_short`` and ``z_short`` / ``z_max`` the beam model's only."""

    laser_model_type: str
    z_hit: float
    z_rand: float
    sigma_hit: float
    z_short: float = 0.05
    z_max: float = 0.05
    lambda_short: float = 0.1
    laser_likelihood_max_dist: float = 2.0

    def __post_init__(self) -> None:
        if self.laser_model_type not in NAV2_LASER_MODELS:
            raise InvalidArgumentError(
                f"laser_model_type: {self.laser_model_type!r}; expected one of "
                f"{', '.join(NAV2_LASER_MODELS)}"
            )
        for key, value in asdict(self).items():
            if key != "laser_model_type" and not (np.isfinite(value) and value >= 0):
                raise InvalidArgumentError(f"{key}: {value!r}; expected a finite number >= 0")
        if self.sigma_hit <= 0 or self.laser_likelihood_max_dist <= 0:
            raise InvalidArgumentError("sigma_hit and laser_likelihood_max_dist must be > 0")

    @classmethod
    def from_document(cls, doc: dict[str, Any], kind: str | None = None) -> Nav2Laser:
        """The laser numbers of a nav2 parameter document (nav2's names), model ``kind``
        (default the document's ``laser_model_type``)."""
        kind = kind or str(doc.get("laser_model_type", "likelihood_field"))
        names = ("z_hit", "z_rand", "sigma_hit", "z_short", "z_max", "lambda_short")
        values = {k: float(doc[k]) for k in (*names, "laser_likelihood_max_dist") if k in doc}
        return cls(kind, **values)

    def document(self) -> dict[str, Any]:
        """The numbers under nav2's names: the ones the model reads, as floats."""
        keys = ["z_hit", "z_rand", "sigma_hit"]
        keys += (
            ["z_short", "z_max", "lambda_short"]
            if self.laser_model_type == "beam"
            else ["laser_likelihood_max_dist"]
        )
        return {"laser_model_type": self.laser_model_type} | {
            k: float(getattr(self, k)) for k in keys
        }

    def with_values(self, **values: float) -> Nav2Laser:
        """A copy with some numbers changed (the model type stays)."""
        return replace(self, **values)  # type: ignore[arg-type]

    def log_factor(self, beams: BeamQuantities) -> np.ndarray:
        """log of the factor nav2 multiplies each pose's weight by (the beams' axis, the last,
        summed over)."""
        if self.laser_model_type == "beam":
            return np.log1p(
                np.nansum(self.beam_pz(beams.z, beams.z_star, beams.range_max) ** 3, -1)
            )
        pz = self.field_pz(beams.distance, beams.range_max)
        if self.laser_model_type == "likelihood_field":
            return np.log1p(np.nansum(pz**3, axis=-1))
        return np.nansum(np.log(pz), axis=-1)

    def beam_pz(self, z: np.ndarray, z_star: np.ndarray, range_max: float) -> np.ndarray:
        """beam_model.cpp's pz per beam (NaN where z is NaN: a beam not used)."""
        d = z - z_star
        pz = self.z_hit * np.exp(-(d * d) / (2 * self.sigma_hit**2))
        short = self.z_short * self.lambda_short * np.exp(-self.lambda_short * z)
        pz = pz + np.where(d < 0, short, 0.0) + np.where(z == range_max, self.z_max, 0.0)
        return np.where(
            np.isnan(z), np.nan, pz + np.where(z < range_max, self.z_rand / range_max, 0)
        )

    def field_pz(self, distance: np.ndarray, range_max: float) -> np.ndarray:
        """likelihood_field_model(_prob).cpp's pz per beam from the end point's uncapped distance
        to the nearest obstacle (inf off the map, NaN for a skipped beam)."""
        z = np.minimum(distance, self.laser_likelihood_max_dist)
        return self.z_hit * np.exp(-(z * z) / (2 * self.sigma_hit**2)) + self.z_rand / range_max
