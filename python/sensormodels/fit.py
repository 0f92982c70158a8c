"""The outcome of fitting a model's parameters, shared by every model's ``fit`` (after
``scipy.stats.fit``). The fits themselves live with their models: the beam model's EM
(:func:`sensormodels.models.beam.fit_beam_em`, [PR] Table 6.2) and the likelihood field's
(:func:`sensormodels.models.likelihood_field.fit_likelihood_field_em`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Generic, TypeVar

import numpy as np

P = TypeVar("P")


@dataclass(frozen=True)
class FitResult(Generic[P]):
    """The fitted parameters and how the fit went."""

    params: P
    """The fitted parameter object (a BeamParams, a LikelihoodFieldParams)."""
    converged: bool
    iterations: int
    log_likelihood_trace: list[float] = field(default_factory=list)
    """Mean log-likelihood per reading after each iteration."""
    skipped: int = 0
    """Readings left out as invalid (NaN, negative)."""
    at_bounds: tuple[str, ...] = ()
    """Parameters that ended on a bound of the search (a fit that is not an interior optimum:
    the model asks for a value the search does not reach)."""

    @property
    def log_likelihood_per_beam(self) -> float:
        """Mean log-likelihood per reading of the final parameters."""
        return self.log_likelihood_trace[-1] if self.log_likelihood_trace else float("nan")

    def plot(self, ax: Any = None) -> Any:
        """The log-likelihood trace (matplotlib axes)."""
        import matplotlib.pyplot as plt

        if ax is None:
            _, ax = plt.subplots(figsize=(5, 3))
        from matplotlib.ticker import MaxNLocator

        ax.plot(np.arange(len(self.log_likelihood_trace)), self.log_likelihood_trace, "o-", ms=3)
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_xlabel("iteration (0 = start)")
        ax.set_ylabel("log-likelihood per beam")
        return ax
