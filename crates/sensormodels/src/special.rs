//! Special functions the models share: the complementary error function, the normal CDF and
//! log-sum-exp.

extern "C" {
    /// The C library's erfc (C99), about twice as fast here as the `libm` crate's and as
    /// accurate in the tails (std has no error function).
    #[link_name = "erfc"]
    fn erfc_c(x: f64) -> f64;
}

/// The complementary error function.
pub fn erfc(x: f64) -> f64 {
    // SAFETY: erfc is a pure C99 function of one double.
    unsafe { erfc_c(x) }
}

/// The standard normal CDF, via erfc (accurate in the tails, unlike 1 + erf).
pub fn normal_cdf(x: f64) -> f64 {
    0.5 * erfc(-x / std::f64::consts::SQRT_2)
}

/// log(sum exp(t)) of `terms`, scaled by the largest; -inf when every term is -inf.
pub fn log_sum_exp(terms: &[f64]) -> f64 {
    let m = max_term(terms);
    if m == f64::NEG_INFINITY {
        return m;
    }
    m + terms.iter().map(|t| (t - m).exp()).sum::<f64>().ln()
}

/// The largest of `terms` (-inf for none): the scale of a log-sum-exp.
pub fn max_term(terms: &[f64]) -> f64 {
    terms.iter().copied().fold(f64::NEG_INFINITY, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn erfc_and_cdf_known_values() {
        assert!((erfc(0.0) - 1.0).abs() < 1e-15);
        assert!((normal_cdf(1.959963984540054) - 0.975).abs() < 1e-12);
        // The tail: 1 - Phi(10) = 7.6198530241605e-24, where 1 + erf would give 0.
        assert!((normal_cdf(-10.0) / 7.6198530241605e-24 - 1.0).abs() < 1e-10);
    }

    #[test]
    fn log_sum_exp_is_stable() {
        assert_eq!(log_sum_exp(&[f64::NEG_INFINITY; 3]), f64::NEG_INFINITY);
        let v = log_sum_exp(&[-1000.0, -1000.0]);
        assert!((v - (-1000.0 + 2f64.ln())).abs() < 1e-12);
    }
}
