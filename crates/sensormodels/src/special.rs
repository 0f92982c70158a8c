//! Special functions the models share: the complementary error function, the normal CDF,
//! log-sum-exp and an atan2 for the scoring loops.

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

/// atan(z) / z as a polynomial in s = z^2 on [0, tan^2(pi/8)]: Chebyshev interpolation of degree
/// 10 (nodes on the interval), converted to monomials; within 4e-16 of atan over the interval.
const ATAN_POLY: [f64; 11] = [
    1.000_000_000_000_000_4,
    -0.333_333_333_333_281_97,
    0.199_999_999_989_534_77,
    -0.142_857_141_961_621_3,
    0.111_111_070_050_713_01,
    -0.090_907_957_561_984_89,
    0.076_903_099_383_244_59,
    -0.066_435_726_494_168_58,
    0.057_067_908_166_482_474,
    -0.044_035_028_333_155_014,
    0.021_835_386_638_307_728,
];

/// atan2(y, x) for finite arguments, within a few ulps of the C library's and about twice as
/// fast (the landmark model spent 1.45 of its 1.97 ms on 10,000 x 20 features in
/// `f64::atan2`). The octant is reduced by |y| <-> |x| and by atan(t) = pi/4 + atan((t - 1) /
/// (t + 1)), leaving |z| <= tan(pi/8) for the polynomial; every choice is a select, not a
/// branch, so that loops over it vectorise and random directions cost no mispredictions.
/// atan2(+-0, +-0) is +-0; NaN gives NaN; infinities are not handled (the loops pass none).
#[inline]
pub fn atan2(y: f64, x: f64) -> f64 {
    use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI, SQRT_2};
    let (ax, ay) = (x.abs(), y.abs());
    let swap = ay > ax;
    let num = if swap { ax } else { ay };
    let den = if swap { ay } else { ax };
    // t = num / den; above tan(pi/8) the quotient (t - 1) / (t + 1), taken from num and den
    // directly (one division, and no rounding of t first).
    let big = num > (SQRT_2 - 1.0) * den;
    let top = if big { num - den } else { num };
    let bottom = if big { num + den } else { den };
    let z = top / if bottom == 0.0 { 1.0 } else { bottom };
    let s = z * z;
    let poly = ATAN_POLY.iter().rev().fold(0.0, |acc, c| acc * s + c);
    let a = if big { FRAC_PI_4 } else { 0.0 } + z * poly;
    let a = if swap { FRAC_PI_2 - a } else { a };
    let a = if x < 0.0 { PI - a } else { a };
    a.copysign(y)
}

#[cfg(test)]
mod atan2_tests {
    use super::atan2;

    #[test]
    fn atan2_agrees_with_the_c_library_everywhere() {
        // A deterministic sweep of directions and magnitudes, the axes and the octant edges.
        let mut worst: f64 = 0.0;
        let mut state = 0x2545_f491_4f6c_dd1du64;
        for k in 0..2_000_000 {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let u = (state >> 11) as f64 / (1u64 << 53) as f64;
            let angle = (u * 2.0 - 1.0) * std::f64::consts::PI;
            let r = 10f64.powi((k % 13) - 6);
            let (y, x) = (r * angle.sin(), r * angle.cos());
            worst = worst.max((atan2(y, x) - y.atan2(x)).abs());
        }
        assert!(worst < 2e-15, "worst {worst}");
        for (y, x) in [
            (0.0, 1.0),
            (1.0, 0.0),
            (0.0, -1.0),
            (-1.0, 0.0),
            (1.0, 1.0),
            (-1.0, -1.0),
        ] {
            assert!((atan2(y, x) - f64::atan2(y, x)).abs() < 1e-15, "({y}, {x})");
        }
        assert_eq!(atan2(0.0, 0.0), 0.0);
        assert_eq!(atan2(-0.0, -1.0), f64::atan2(-0.0, -1.0));
        assert!(atan2(f64::NAN, 1.0).is_nan());
    }
}
