"""The held-out protocol: map, fit and score on disjoint scans of one log, so that a score is
on readings neither the map nor the fit saw. Evaluation: the library never imports it.
"""

from __future__ import annotations

import numpy as np

from ..learning import BeamData
from ..models.beam import BeamParams


def held_out_split(scans: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The held-out protocol's scans, interleaved so that each set covers the whole run: even
    scans build the map, scans 1 mod 4 fit the model, scans 3 mod 4 are scored. No scan is in two
    sets, so the score is on readings neither the map nor the fit saw."""
    i = np.arange(scans)
    return i[i % 2 == 0], i[i % 4 == 1], i[i % 4 == 3]


def mean_log_likelihood(model: BeamParams, data: BeamData) -> float:
    """Mean log p(z | z*) per beam of ``data`` under ``model``."""
    return float(model.logpdf(data.z, data.z_exp).mean())
