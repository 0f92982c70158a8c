//! Per-feature noise of the landmark model: a feature may carry its own covariance over
//! (range, bearing, signature) instead of the model's sigmas (a detector that knows its range
//! error grows with distance, a filter's predicted feature). The Gaussian of eq. 6.40 becomes
//! N(e; 0, S) over the components the sensor measures; the model's sigmas still say which
//! those are. Correlated components are allowed (S need not be diagonal).

use crate::error::{Error, Result};

const LOG_2PI: f64 = 1.837_877_066_409_345_5;

/// The precision (inverse covariance) of one feature over (range, bearing, signature), zero in
/// the rows and columns not measured, and its normaliser -1/2 log det(2 pi S).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FeatureNoise {
    /// Upper triangle of the precision: p00, p11, p22, p01, p02, p12.
    pub precision: [f64; 6],
    pub log_norm: f64,
}

/// The noise of each feature from its covariance `(M, 3, 3)` (row-major), on the components
/// `on` measures; an error names the feature whose covariance is not finite, symmetric and
/// positive definite on those components.
pub fn feature_noise(covariance: &[f64], count: usize, on: [bool; 3]) -> Result<Vec<FeatureNoise>> {
    if covariance.len() != 9 * count {
        return Err(Error::invalid(
            "covariance",
            format!(
                "{} values for {count} features; expected (M, 3, 3)",
                covariance.len()
            ),
        ));
    }
    let idx: Vec<usize> = (0..3).filter(|&a| on[a]).collect();
    covariance
        .chunks_exact(9)
        .enumerate()
        .map(|(k, s)| {
            one(s, &idx).ok_or_else(|| {
                Error::invalid(
                    "covariance",
                    format!(
                        "feature {k}: expected a finite, symmetric, positive definite matrix \
                         over the measured components"
                    ),
                )
            })
        })
        .collect()
}

/// One feature's noise on components `idx`, or None if its block is not a covariance.
#[allow(clippy::needless_range_loop)] // indices as the formulas write them, on 3 x 3 at most
fn one(s: &[f64], idx: &[usize]) -> Option<FeatureNoise> {
    let d = idx.len();
    let at = |a: usize, b: usize| s[3 * idx[a] + idx[b]];
    // Cholesky factor L of the d x d block (d <= 3).
    let mut l = [[0.0f64; 3]; 3];
    for a in 0..d {
        for b in 0..=a {
            if !(at(a, b).is_finite()
                && (at(a, b) - at(b, a)).abs() <= 1e-12 * at(a, b).abs().max(1e-300))
            {
                return None;
            }
            let partial: f64 = (0..b).map(|c| l[a][c] * l[b][c]).sum();
            if a == b {
                let v = at(a, a) - partial;
                if v.is_nan() || v <= 0.0 {
                    return None;
                }
                l[a][a] = v.sqrt();
            } else {
                l[a][b] = (at(a, b) - partial) / l[b][b];
            }
        }
    }
    // S^-1 = L^-T L^-1: invert the triangle, then the product.
    let mut inv_l = [[0.0f64; 3]; 3];
    for a in 0..d {
        inv_l[a][a] = 1.0 / l[a][a];
        for b in 0..a {
            let v: f64 = (b..a).map(|c| l[a][c] * inv_l[c][b]).sum();
            inv_l[a][b] = -v / l[a][a];
        }
    }
    let mut p = [[0.0f64; 3]; 3];
    for a in 0..d {
        for b in 0..d {
            p[idx[a]][idx[b]] = (0..d).map(|c| inv_l[c][a] * inv_l[c][b]).sum();
        }
    }
    let log_det: f64 = (0..d).map(|a| 2.0 * l[a][a].ln()).sum();
    Some(FeatureNoise {
        precision: [p[0][0], p[1][1], p[2][2], p[0][1], p[0][2], p[1][2]],
        log_norm: -0.5 * (d as f64 * LOG_2PI + log_det),
    })
}

impl FeatureNoise {
    /// -1/2 e^T P e + log_norm for residuals (range, bearing, signature).
    #[inline]
    pub fn log_density(&self, er: f64, eb: f64, es: f64) -> f64 {
        let [p00, p11, p22, p01, p02, p12] = self.precision;
        let quad = p00 * er * er
            + p11 * eb * eb
            + p22 * es * es
            + 2.0 * (p01 * er * eb + p02 * er * es + p12 * eb * es);
        self.log_norm - 0.5 * quad
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_correlated_covariance_gives_the_bivariate_normal() {
        // S = [[0.04, 0.006], [0.006, 0.01]] over (range, bearing); signature unmeasured.
        let s = [0.04, 0.006, 0.0, 0.006, 0.01, 0.0, 0.0, 0.0, 0.0];
        let noise = feature_noise(&s, 1, [true, true, false]).unwrap()[0];
        let det: f64 = 0.04 * 0.01 - 0.006 * 0.006;
        let (er, eb) = (0.1, -0.05);
        let quad = (0.01 * er * er - 2.0 * 0.006 * er * eb + 0.04 * eb * eb) / det;
        let want = -0.5 * quad - (2.0 * std::f64::consts::PI).ln() - 0.5 * det.ln();
        assert!((noise.log_density(er, eb, 123.0) - want).abs() < 1e-12);
        // Not positive definite, not symmetric: refused, naming the feature.
        let bad = [0.01, 0.02, 0.0, 0.02, 0.01, 0.0, 0.0, 0.0, 0.0];
        assert!(feature_noise(&bad, 1, [true, true, false]).is_err());
        let skew = [0.04, 0.006, 0.0, 0.0, 0.01, 0.0, 0.0, 0.0, 0.0];
        assert!(feature_noise(&skew, 1, [true, true, false]).is_err());
        // The unmeasured signature's entries may be anything, even NaN.
        let free = [0.04, 0.0, f64::NAN, 0.0, 0.01, 0.0, f64::NAN, 0.0, -1.0];
        assert!(feature_noise(&free, 1, [true, true, false]).is_ok());
    }
}
