//! Low-variance resampling ([PR] Table 4.4, `Low_variance_sampler`): one random offset r in
//! [0, 1/M), then for m = 0 .. M-1 the particle under the point r + m / M on the cumulative
//! weights. Each particle is drawn M w_i times in expectation, with less variance than M
//! independent draws, and in time linear in the particles (one merge pass, no search).

use crate::error::{Error, Result};

/// Indices of `count` particles drawn from `weights` (>= 0, not all 0; need not sum to 1) by
/// the low-variance sampler with offset `offset` in [0, 1) (the r of Table 4.4, as a fraction
/// of one step 1 / count), written to `out`.
pub fn low_variance(weights: &[f64], offset: f64, out: &mut [usize]) -> Result<()> {
    if weights.iter().any(|w| !(w.is_finite() && *w >= 0.0)) {
        return Err(Error::invalid("weights", "expected finite weights >= 0"));
    }
    let total: f64 = weights.iter().sum();
    if total <= 0.0 {
        return Err(Error::invalid("weights", "all zero; nothing to draw from"));
    }
    if !(0.0..1.0).contains(&offset) {
        return Err(Error::invalid(
            "offset",
            format!("{offset}; expected a fraction in [0, 1)"),
        ));
    }
    let step = total / out.len() as f64;
    let (mut i, mut cumulative) = (0, weights[0]);
    for (m, slot) in out.iter_mut().enumerate() {
        let u = (offset + m as f64) * step;
        // The last particle with weight takes any rounding shortfall of the cumulative sum.
        while u >= cumulative && i + 1 < weights.len() {
            i += 1;
            cumulative += weights[i];
        }
        while weights[i] == 0.0 && i > 0 {
            i -= 1;
        }
        *slot = i;
    }
    Ok(())
}

/// The KLD bound on the sample size (Fox 2003; [PR] Table 8.4, line 15): the number of
/// particles for which, with probability 1 - delta, the K-L divergence between the sample-based
/// and the true posterior stays below `epsilon`, when the samples fall into `bins` bins;
/// `z` is the upper 1 - delta quantile of the standard normal. 1 for a single bin.
pub fn kld_sample_size(bins: usize, epsilon: f64, z: f64) -> f64 {
    if bins <= 1 {
        return 1.0;
    }
    let k = (bins - 1) as f64;
    let a = 2.0 / (9.0 * k);
    k / (2.0 * epsilon) * (1.0 - a + a.sqrt() * z).powi(3)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_each_particle_its_share() {
        let w = [0.5, 0.0, 0.25, 0.25];
        let mut out = [0; 8];
        low_variance(&w, 0.5, &mut out).unwrap();
        assert_eq!(out, [0, 0, 0, 0, 2, 2, 3, 3]);
        // Unnormalised weights give the same draw.
        let mut again = [0; 8];
        low_variance(&[2.0, 0.0, 1.0, 1.0], 0.5, &mut again).unwrap();
        assert_eq!(out, again);
        assert!(low_variance(&[0.0, 0.0], 0.5, &mut out).is_err());
        assert!(low_variance(&[1.0, f64::NAN], 0.5, &mut out).is_err());
        assert!(low_variance(&w, 1.0, &mut out).is_err());
    }

    #[test]
    fn a_zero_weight_particle_is_never_drawn() {
        // Weights whose sum rounds below the last point: the tail stays on a weighted particle.
        let w = [0.1, 0.2, 0.7, 0.0, 0.0];
        let mut out = [0; 1000];
        low_variance(&w, 0.999_999_999, &mut out).unwrap();
        assert!(out.iter().all(|&i| w[i] > 0.0));
    }

    #[test]
    fn kld_bound_is_the_chi_square_quantile() {
        // The bound is chi^2_{k-1, 1-delta} / (2 epsilon) by Wilson-Hilferty; chi-square table
        // values at 1 - delta = 0.99 (z = 2.326) for 1, 10 and 100 degrees of freedom.
        for (dof, chi2) in [(1, 6.635), (10, 23.209), (100, 135.807)] {
            let n = kld_sample_size(dof + 1, 0.05, 2.326);
            let want = chi2 / (2.0 * 0.05);
            assert!((n / want - 1.0).abs() < 0.01, "{dof}: {n} vs {want}");
        }
        assert_eq!(kld_sample_size(1, 0.05, 2.326), 1.0);
    }
}
