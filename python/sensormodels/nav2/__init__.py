"""nav2_amcl's own scoring of a scan, reproduced (:mod:`.scoring`), the per-beam quantities it
scores computed once for a set of candidate poses (:mod:`.ranking`), and the translation of a
learned model into the numbers of a nav2 parameter file (:mod:`.export`)."""

from .export import Translation, translate
from .laser_model import Nav2LaserModel
from .ranking import RankingSet, ranking_set
from .scoring import NAV2_LASER_MODELS, Nav2Laser

__all__ = [
    "NAV2_LASER_MODELS",
    "Nav2Laser",
    "Nav2LaserModel",
    "RankingSet",
    "Translation",
    "ranking_set",
    "translate",
]
