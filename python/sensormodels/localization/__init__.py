"""Monte Carlo localization ([PR] Tables 8.2-8.4) on the project's models: the filter
(:mod:`.filter`), how it adapts (:mod:`.adaptation`: KLD sampling, Augmented MCL,
relocalization, annealing) and its estimate (:mod:`.estimate`). Running a filter along a log and
scoring it is evaluation (:mod:`sensormodels.evaluation.localization`), which the library never
imports.
"""

from .adaptation import AugmentedMCL, KLDSampling, Relocalization, annealing_factor
from .estimate import clusters, heaviest_cluster_mean, weighted_mean
from .filter import MonteCarloLocalization, low_variance_resample

__all__ = [
    "AugmentedMCL",
    "KLDSampling",
    "MonteCarloLocalization",
    "Relocalization",
    "annealing_factor",
    "clusters",
    "heaviest_cluster_mean",
    "low_variance_resample",
    "weighted_mean",
]
