"""A learned laser model translated into the numbers of a nav2 parameter file.

nav2 does not evaluate the learned model. Its ``beam`` and ``likelihood_field`` scorings multiply
a particle's weight by ``1 + sum pz^3`` of unnormalised terms (:mod:`.scoring`), so the learned
weights copied into the file give nav2 another model (with the Intel beam fit, a hit term 7.3
times weaker against z_rand than learned); its ``likelihood_field_prob`` multiplies the beams'
pz as [PR] Table 6.3 does, but without the Gaussian's normalisation, so even there the copy is
off (the hit term too weak by 1 / (sqrt(2 pi) sigma)).

The translation chooses the file's numbers by what nav2 computes with them: the mean log share
of nav2's weight that the reference pose gets against poses perturbed around it
(:meth:`~.ranking.RankingSet.mean_log_share`): the reference's posterior weight in nav2's
arithmetic, in a filter whose particles sit at those candidates. It needs only the reference
poses of the learning scans. Measured on held-out halves of the Intel and FR079 logs
(``docs/nav2.md``): for each nav2 model the translation beats nav2's defaults and the copy on
this objective and tracks better than the copy, while files made to win pairs of poses (a rank
order) flatten the factor until the filter loses track. It scores single scans: it does not
foresee a model that loses the robot once in a run (FR079's likelihood_field_prob).

The weights are kept at nav2's convention of summing to 1 (the four of the beam model; z_hit and
z_rand of the field models): for the cube sum the share grows with their scale without an
optimum (towards dropping the constant 1), for the product the scale cancels (and nav2 asserts
pz <= 1). The search runs L-BFGS-B on the logs of the other numbers from three starts (the
learned numbers copied, nav2's defaults, and the learned ratios with the Gaussian's
normalisation moved into z_hit), and keeps the best end. :func:`translate` reports for the copy,
nav2's defaults and the result the mean log share, the share of scans whose reference scores
highest, the share of pairs it wins, and the rank correlation between nav2's factor and the
learned likelihood over the candidates; ``at_bounds`` names numbers the search left on a bound.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy import optimize, stats

from .. import presets
from ..models.beam import BeamParams
from ..models.likelihood_field import LikelihoodFieldParams
from .ranking import RankingSet
from .scoring import Nav2Laser

#: The numbers the search moves (besides z_hit, which the weights' sum fixes), per nav2 model.
FREE = {
    "beam": ("z_short", "z_max", "z_rand", "sigma_hit", "lambda_short"),
    "likelihood_field": ("z_rand", "sigma_hit", "laser_likelihood_max_dist"),
    "likelihood_field_prob": ("z_rand", "sigma_hit", "laser_likelihood_max_dist"),
}
#: Where the search may go: weights relative to z_hit, sigma, lambda and the distance cap.
BOUNDS = {
    "z": (1e-4, 1e4),
    "sigma_hit": (0.005, 2.0),
    "lambda_short": (1e-3, 50.0),
    "laser_likelihood_max_dist": (0.05, 10.0),
}


@dataclass(frozen=True)
class Translation:
    """The nav2 numbers chosen, and how each candidate file fares on the ranking."""

    laser: Nav2Laser
    report: dict[str, dict[str, float]] = field(default_factory=dict)
    """Per file (``copied``, ``nav2-defaults``, ``translated``): ``mean_log_share``,
    ``first_share``, ``pairwise_share``, ``rank_correlation`` with the learned model."""
    at_bounds: tuple[str, ...] = ()
    """Numbers the search left on a bound of :data:`BOUNDS`."""

    def document(self) -> dict[str, Any]:
        """The translation as a plain document (for ``--json``)."""
        return {
            "params": self.laser.document(),
            "faithfulness": self.report,
            "at_bounds": list(self.at_bounds),
        }


def copied(learned: BeamParams | LikelihoodFieldParams, kind: str) -> Nav2Laser:
    """The learned numbers put into nav2's names as they are."""
    if isinstance(learned, BeamParams):
        values = {k: getattr(learned, k) for k in ("z_short", "z_max", "lambda_short")}
        return Nav2Laser("beam", learned.z_hit, learned.z_rand, learned.sigma_hit, **values)
    return Nav2Laser(
        kind,
        learned.z_hit,
        learned.z_rand,
        learned.sigma_hit,
        laser_likelihood_max_dist=learned.max_distance,
    )


def ratio_start(learned: BeamParams | LikelihoodFieldParams, kind: str) -> Nav2Laser:
    """The learned ratios of hit to the other terms with the Gaussian's 1 / (sqrt(2 pi) sigma)
    moved into z_hit (nav2's hit term is unnormalised), weights summing to 1."""
    hit = learned.z_hit / (np.sqrt(2 * np.pi) * learned.sigma_hit)
    return normalised(copied(learned, kind).with_values(z_hit=hit))


def weights_of(kind: str) -> tuple[str, ...]:
    """The weights nav2's model ``kind`` reads."""
    return ("z_hit", "z_short", "z_max", "z_rand") if kind == "beam" else ("z_hit", "z_rand")


def normalised(laser: Nav2Laser) -> Nav2Laser:
    """``laser`` with its weights scaled to sum to 1."""
    names = weights_of(laser.laser_model_type)
    total = sum(getattr(laser, k) for k in names)
    return laser.with_values(**{k: getattr(laser, k) / total for k in names})


def learned_log_likelihood(
    learned: BeamParams | LikelihoodFieldParams, ranking: RankingSet
) -> np.ndarray:
    """The learned model's log-likelihood of each candidate (S, C) over nav2's beams."""
    b = ranking.beams
    if isinstance(learned, BeamParams):
        z = np.broadcast_to(np.minimum(b.z, learned.max_range), b.z_star.shape)
        used = np.isfinite(z) & np.isfinite(b.z_star)
        ll = np.zeros(b.z_star.shape)
        ll[used] = learned.logpdf(z[used], np.minimum(b.z_star[used], learned.max_range))
        return ll.sum(axis=-1)
    d = np.minimum(b.distance, learned.max_distance)
    gauss = np.exp(-0.5 * (d / learned.sigma_hit) ** 2) / (np.sqrt(2 * np.pi) * learned.sigma_hit)
    return np.nansum(np.log(learned.z_hit * gauss + learned.z_rand / learned.max_range), axis=-1)


def faithfulness(laser: Nav2Laser, ranking: RankingSet, learned_ll: np.ndarray) -> dict[str, float]:
    """How ``laser`` fares on ``ranking``, and the mean over scans of the Spearman correlation
    between nav2's factor and the learned likelihood (``learned_ll``) across the candidates."""
    f = laser.log_factor(ranking.beams)
    rho = [stats.spearmanr(a, b).statistic for a, b in zip(f, learned_ll, strict=True)]
    return {
        "mean_log_share": ranking.mean_log_share(laser),
        "first_share": ranking.first_share(laser),
        "pairwise_share": ranking.pairwise_share(laser),
        "rank_correlation": float(np.nanmean(rho)),
    }


def _search(start: Nav2Laser, ranking: RankingSet) -> Nav2Laser:
    """L-BFGS-B on the logs of :data:`FREE`'s numbers (z_hit held at 1, the weights normalised
    in the objective) from ``start``, maximising the mean log share."""
    names = FREE[start.laser_model_type]
    bounds = np.log([BOUNDS.get(n, BOUNDS["z"]) for n in names])
    base = start.with_values(
        **{k: getattr(start, k) / start.z_hit for k in weights_of(start.laser_model_type)}
    )
    x0 = np.clip(np.log([max(getattr(base, n), 1e-12) for n in names]), *bounds.T)

    def unpack(x: np.ndarray) -> Nav2Laser:
        return normalised(base.with_values(**dict(zip(names, np.exp(x), strict=True))))

    best = optimize.minimize(
        lambda x: -ranking.mean_log_share(unpack(x)), x0, method="L-BFGS-B", bounds=bounds
    )
    return unpack(best.x)


def translate(
    learned: BeamParams | LikelihoodFieldParams,
    ranking: RankingSet,
    kind: str = "likelihood_field_prob",
) -> Translation:
    """The nav2 numbers for ``learned`` (model ``kind`` for a field fit; ``beam`` for a beam
    fit whatever ``kind`` says) that maximise the mean log share on ``ranking`` (built for that
    model by :func:`~.ranking.ranking_set`), with :func:`faithfulness` of the copy, nav2's
    defaults and the result."""
    kind = "beam" if isinstance(learned, BeamParams) else kind
    defaults = Nav2Laser.from_document(presets.NAV2, kind)
    starts = [copied(learned, kind), defaults, ratio_start(learned, kind)]
    laser = max((_search(s, ranking) for s in starts), key=ranking.mean_log_share)
    learned_ll = learned_log_likelihood(learned, ranking)
    files = (("copied", starts[0]), ("nav2-defaults", defaults), ("translated", laser))
    report = {name: faithfulness(f, ranking, learned_ll) for name, f in files}
    return Translation(laser, report, _at_bounds(laser))


def _at_bounds(laser: Nav2Laser) -> tuple[str, ...]:
    """The numbers of ``laser`` on a bound of :data:`BOUNDS` (weights relative to z_hit)."""
    out = []
    for name in FREE[laser.laser_model_type]:
        low, high = BOUNDS.get(name, BOUNDS["z"])
        value = getattr(laser, name) / (laser.z_hit if name.startswith("z_") else 1.0)
        if value <= low * 1.001 or value >= high / 1.001:
            out.append(name)
    return tuple(out)
