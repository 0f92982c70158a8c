//! The E-step of the likelihood field's EM ([PR] Table 6.3's z_hit, z_rand, sigma_hit learned
//! from end-point distances; the M-step is `sensormodels.models.likelihood_field`'s): the
//! distances as a mixture on [0, max_distance] of a half-normal of scale sigma_hit truncated
//! there (the distance of a Gaussian end-point error) and a uniform. Its sums — the
//! log-likelihood, sum e_hit and sum e_hit d^2 — are the M-step's sufficient statistics and add
//! across distances: summed by blocks of [`BLOCK`] added as [`Sum2`], they are the same however
//! a log's distances are cut into chunks of whole blocks (a fleet's workers).

use rayon::prelude::*;

use crate::error::{Error, Result};
use crate::interrupt::Interrupt;
use crate::models::beam::em::{Sum2, BLOCK};
use crate::special::erfc;

/// The E-step's sums at (w_hit, sigma): [log-likelihood, sum e_hit, sum e_hit d^2].
pub type FieldTotals = [Sum2; 3];

/// The E-step over distances `d` (in [0, max_distance]) at hit weight `w_hit` in (0, 1] and
/// scale `sigma` > 0; responsibilities include the weights.
pub fn expectation(d: &[f64], max_distance: f64, w_hit: f64, sigma: f64) -> Result<FieldTotals> {
    check(d, max_distance, w_hit, sigma)?;
    // The half-normal's mass on [0, max_distance]: erf(max_distance / (sigma sqrt 2)).
    let mass = 1.0 - erfc(max_distance / (sigma * std::f64::consts::SQRT_2));
    let log_hit0 = w_hit.ln() + (2.0 / (sigma * (2.0 * std::f64::consts::PI).sqrt()) / mass).ln();
    let log_rand = if w_hit < 1.0 {
        (-w_hit).ln_1p() - max_distance.ln()
    } else {
        f64::NEG_INFINITY
    };
    let stop = Interrupt::current();
    let blocks: Vec<[f64; 3]> = d
        .par_chunks(BLOCK)
        .map(|block| {
            let mut s = [0.0; 3];
            if stop.check().is_err() {
                return s;
            }
            for &x in block {
                let u = x / sigma;
                let hit = log_hit0 - 0.5 * u * u;
                let (m, other) = if hit >= log_rand {
                    (hit, log_rand)
                } else {
                    (log_rand, hit)
                };
                let total = m + (other - m).exp().ln_1p();
                let r = (hit - total).exp();
                s[0] += total;
                s[1] += r;
                s[2] += r * x * x;
            }
            s
        })
        .collect();
    stop.check()?;
    Ok(blocks.iter().fold(FieldTotals::default(), |sum, b| {
        std::array::from_fn(|k| sum[k].add(Sum2::of(b[k])))
    }))
}

fn check(d: &[f64], max_distance: f64, w_hit: f64, sigma: f64) -> Result<()> {
    if !(max_distance.is_finite() && max_distance > 0.0) {
        return Err(Error::invalid(
            "max_distance",
            format!("{max_distance}; expected > 0"),
        ));
    }
    if !(w_hit > 0.0 && w_hit <= 1.0) {
        return Err(Error::invalid(
            "w_hit",
            format!("{w_hit}; expected in (0, 1]"),
        ));
    }
    if !(sigma.is_finite() && sigma > 0.0) {
        return Err(Error::invalid("sigma", format!("{sigma}; expected > 0")));
    }
    if let Some(bad) = d.iter().position(|&x| !(0.0..=max_distance).contains(&x)) {
        return Err(Error::invalid(
            "d",
            format!(
                "distance {bad} is {}; expected 0 <= d <= max_distance",
                d[bad]
            ),
        ));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sums_are_those_of_the_mixture_by_hand() {
        let d = [0.0, 0.1, 0.3, 0.49];
        let (big, w, s) = (0.5f64, 0.8f64, 0.3f64);
        let t = expectation(&d, big, w, s).unwrap();
        let mass = libm_erf(big / (s * std::f64::consts::SQRT_2));
        let (mut ll, mut rs, mut rd) = (0.0, 0.0, 0.0);
        for x in d {
            let hit = w * 2.0 / (s * (2.0 * std::f64::consts::PI).sqrt()) / mass
                * (-0.5 * (x / s) * (x / s)).exp();
            let rand = (1.0 - w) / big;
            ll += (hit + rand).ln();
            rs += hit / (hit + rand);
            rd += hit / (hit + rand) * x * x;
        }
        for (got, want) in t.iter().zip([ll, rs, rd]) {
            assert!(
                (got.value() - want).abs() < 1e-12 * want.abs().max(1.0),
                "{got:?} {want}"
            );
        }
    }

    /// erf by its Maclaurin series (accurate for x below 3): an independent check of 1 - erfc.
    fn libm_erf(x: f64) -> f64 {
        let (mut term, mut sum) = (x, x);
        for n in 1..200 {
            term *= -x * x / n as f64;
            sum += term / (2 * n + 1) as f64;
        }
        sum * 2.0 / std::f64::consts::PI.sqrt()
    }
}
