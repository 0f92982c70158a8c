"""Learning the beam model: EM ([PR] Table 6.2, corrected) and the direct ML fit."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy import optimize

import sensormodels as sm
from sensormodels.models.beam import fit_beam_em, fit_beam_ml

TRUE = sm.BeamParams(
    0.7, 0.1, 0.05, 0.15, sigma_hit=0.2, lambda_short=0.5, max_range=25.0, z_small=0.05
)


@pytest.fixture(scope="module")
def million():
    rng = np.random.default_rng(0)
    z_exp = rng.uniform(0.5, 20.0, 1_000_000)
    return TRUE.sample(z_exp, rng), z_exp


def test_em_recovers_the_parameters_it_sampled_from(million):
    z, z_exp = million
    result = sm.BeamParams.fit(z, z_exp, 25.0)
    fitted = result.params
    assert result.converged
    np.testing.assert_allclose(fitted.weights, TRUE.weights, atol=0.01)
    assert fitted.sigma_hit == pytest.approx(0.2, rel=0.02)
    assert fitted.lambda_short == pytest.approx(0.5, rel=0.05)
    # EM never decreases the log-likelihood, accelerated or not, and both reach one fixed point.
    assert np.all(np.diff(result.log_likelihood_trace) >= -1e-12)
    plain = sm.BeamParams.fit(z, z_exp, 25.0, accelerate=False)
    assert plain.converged and np.all(np.diff(plain.log_likelihood_trace) >= -1e-12)
    assert plain.iterations > 3 * result.iterations
    np.testing.assert_allclose(plain.params.weights, fitted.weights, atol=1e-4)
    assert plain.params.sigma_hit == pytest.approx(fitted.sigma_hit, rel=1e-3)
    assert plain.log_likelihood_per_beam == pytest.approx(result.log_likelihood_per_beam, abs=1e-8)


def test_table_6_2_closed_form_lambda_is_biased(million):
    """The closed form of [PR] Table 6.2, sum(e_short) / sum(e_short z), on the true
    responsibilities: biased high (0.58 for 0.5 here; iterated inside EM it drifts to 0.70)
    because it ignores the truncation to [0, z*]. The exact root, which the EM's M-step finds,
    is unbiased."""
    z, z_exp = million
    zz, ee = np.minimum(z, 25.0), z_exp
    parts = TRUE.components(zz, ee)
    causes = sm.models.beam.CAUSES
    weighted = np.column_stack([w * parts[c] for w, c in zip(TRUE.weights, causes, strict=True)])
    e = weighted[:, 1] / weighted.sum(axis=1)
    closed = e.sum() / (e * zz).sum()

    def score(lam):
        with np.errstate(over="ignore"):
            return e.sum() / lam - (e * zz).sum() - (e * ee / np.expm1(lam * ee)).sum()

    exact = optimize.brentq(score, 1e-3, 100.0)
    assert closed > 0.55 and exact == pytest.approx(0.5, rel=0.03)
    one_step = sm.BeamParams.fit(z, z_exp, 25.0, start=TRUE, max_iterations=1, accelerate=False)
    fitted = one_step.params
    assert fitted.lambda_short == pytest.approx(exact, rel=1e-6)


def test_em_and_direct_ml_agree():
    rng = np.random.default_rng(3)
    model = sm.BeamParams(
        0.5, 0.2, 0.1, 0.2, sigma_hit=0.3, lambda_short=1.2, max_range=10.0, z_small=None
    )
    z_exp = rng.uniform(0.3, 9.0, 50_000)
    z = model.sample(z_exp, rng)
    em = fit_beam_em(z, z_exp, 10.0, z_small=None)
    ml = fit_beam_ml(z, z_exp, 10.0, z_small=None)
    np.testing.assert_allclose(em.params.weights, ml.params.weights, atol=2e-3)
    assert em.params.sigma_hit == pytest.approx(ml.params.sigma_hit, rel=0.01)
    assert em.params.lambda_short == pytest.approx(ml.params.lambda_short, rel=0.02)
    assert em.log_likelihood_per_beam == pytest.approx(ml.log_likelihood_per_beam, abs=1e-4)


LAW = sm.BeamParams(
    0.7, 0.1, 0.05, 0.15, 0.03, 0.5, max_range=25.0, z_small=0.05, sigma_hit_slope=0.012
)


def test_em_recovers_the_range_law_it_sampled_from():
    """sigma = sigma_hit + sigma_hit_slope z*: from 3 cm at 0 to 27 cm at 20 m."""
    rng = np.random.default_rng(5)
    z_exp = rng.uniform(0.5, 20.0, 400_000)
    z = LAW.sample(z_exp, rng)
    result = fit_beam_em(z, z_exp, 25.0, sigma_law="linear")
    fitted = result.params
    assert result.converged and np.all(np.diff(result.log_likelihood_trace) >= -1e-12)
    np.testing.assert_allclose(fitted.weights, LAW.weights, atol=0.01)
    assert fitted.sigma_hit == pytest.approx(0.03, rel=0.05)
    assert fitted.sigma_hit_slope == pytest.approx(0.012, rel=0.02)
    # One sigma for all ranges fits these readings worse, by a clear margin.
    constant = fit_beam_em(z, z_exp, 25.0)
    assert constant.params.sigma_hit_slope == 0.0
    assert result.log_likelihood_per_beam > constant.log_likelihood_per_beam + 0.1


def test_em_and_direct_ml_agree_on_the_range_law():
    rng = np.random.default_rng(6)
    z_exp = rng.uniform(0.3, 20.0, 40_000)
    z = LAW.sample(z_exp, rng)
    em = fit_beam_em(z, z_exp, 25.0, sigma_law="linear")
    ml = fit_beam_ml(z, z_exp, 25.0, sigma_law="linear")
    assert em.params.sigma_hit == pytest.approx(ml.params.sigma_hit, rel=0.01)
    assert em.params.sigma_hit_slope == pytest.approx(ml.params.sigma_hit_slope, rel=0.01)
    np.testing.assert_allclose(em.params.weights, ml.params.weights, atol=2e-3)
    assert em.log_likelihood_per_beam >= ml.log_likelihood_per_beam - 1e-6


def test_the_law_is_the_callers_choice():
    with pytest.raises(sm.InvalidArgumentError, match="sigma_law"):
        fit_beam_em([1.0, 2.0], [1.0, 2.0], 10.0, sigma_law="quadratic")
    sloped = dataclasses.replace(sm.models.beam.em_start(25.0, 0.05), sigma_hit_slope=0.01)
    with pytest.raises(sm.InvalidArgumentError, match="constant law has none"):
        fit_beam_em([1.0, 2.0], [1.0, 2.0], 25.0, start=sloped)
    with pytest.raises(sm.InvalidArgumentError, match="sigma_hit_slope"):
        sm.BeamParams(0.7, 0.1, 0.05, 0.15, 0.03, 0.5, 25.0, sigma_hit_slope=-0.01)


def test_fit_input_errors():
    with pytest.raises(sm.InvalidArgumentError, match="z, z_exp: 2 readings for 3"):
        fit_beam_em([1.0, 2.0], [1.0, 2.0, 3.0], 10.0)
    # Invalid readings are left out and counted; +inf is a max reading.
    fit = fit_beam_em([1.0, np.nan, -1.0, np.inf, 2.0, 3.1], [1.0, 2.0, 3.0, 4.0, 2.0, 3.0], 10.0)
    assert fit.skipped == 2
    with pytest.raises(sm.InvalidArgumentError, match="no valid readings"):
        fit_beam_em([np.nan, -1.0], [1.0, 2.0], 10.0)
