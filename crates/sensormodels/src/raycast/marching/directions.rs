//! The unit directions (cos, sin) of a batch's headings, eight at a time where the processor
//! has AVX-512: the library's sine and cosine, one call a ray, were 14 % of a batch of rays
//! from free cells (basement_hallways, unknown blocking); in vectors the batch is 1.23-1.25x
//! as fast on whole-map and free-cell rays (measured in one process, alternating).
//!
//! The vector form reduces a heading by the nearest multiple k of pi / 2 in two parts
//! (Cody & Waite: the first part's 33 bits make k times it exact for |k| < 2^20), then
//! evaluates the minimax polynomials of sine and cosine on [-pi/4, pi/4] (the coefficients of
//! fdlibm's kernels) and swaps and negates by k's quadrant. Its error is a few units in the last
//! place, in direction an angle of about 1e-16 rad: marching's ranges stay within 1e-11 cells
//! of the exact traversal's (basement_hallways, 1e6 rays of either query set). Headings beyond 1e5 rad take the library's functions.

#[cfg(target_arch = "x86_64")]
use super::avx512::wide_available;

/// Headings at most this large (rad) take the vector reduction.
const REDUCED: f64 = 1e5;

/// `(cos, sin)` of every finite heading of `thetas` into `out`.
pub fn directions(thetas: &[f64], out: &mut [(f64, f64)]) {
    let mut done = 0;
    #[cfg(target_arch = "x86_64")]
    if wide_available() {
        for (chunk, dirs) in thetas.chunks_exact(8).zip(out.chunks_exact_mut(8)) {
            // SAFETY: the CPU has the features the function enables (checked above).
            unsafe { sincos8(chunk, dirs) };
            done += 8;
        }
    }
    for (theta, dir) in thetas[done..].iter().zip(&mut out[done..]) {
        *dir = (theta.cos(), theta.sin());
    }
}

// pi / 2 in two parts: the first with 33 significant bits, the second the rest (fdlibm's
// pio2_1 and pio2_1t), and 2 / pi.
const PIO2_HI: f64 = 1.570_796_326_734_125_6;
const PIO2_LO: f64 = 6.077_100_506_506_192e-11;
const TWO_OVER_PI: f64 = std::f64::consts::FRAC_2_PI;
// Minimax coefficients of sin(r) = r + r^3 S(r^2) and cos(r) = 1 - r^2 / 2 + r^4 C(r^2).
const S: [f64; 6] = [
    -1.666_666_666_666_663_2e-1,
    8.333_333_333_322_49e-3,
    -1.984_126_982_985_795e-4,
    2.755_731_370_707_006_8e-6,
    -2.505_076_025_340_686_3e-8,
    1.589_690_995_211_55e-10,
];
const C: [f64; 6] = [
    4.166_666_666_666_66e-2,
    -1.388_888_888_887_411e-3,
    2.480_158_728_947_673e-5,
    -2.755_731_435_139_066_3e-7,
    2.087_572_321_298_175e-9,
    -1.135_964_755_778_819_5e-11,
];

/// `(cos, sin)` of eight headings; lanes beyond [`REDUCED`] through the library's functions.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512dq")]
unsafe fn sincos8(thetas: &[f64], out: &mut [(f64, f64)]) {
    use std::arch::x86_64::*;
    let x = _mm512_loadu_pd(thetas.as_ptr());
    let k = _mm512_roundscale_pd::<{ _MM_FROUND_TO_NEAREST_INT | _MM_FROUND_NO_EXC }>(
        _mm512_mul_pd(x, _mm512_set1_pd(TWO_OVER_PI)),
    );
    let r = _mm512_fnmadd_pd(k, _mm512_set1_pd(PIO2_HI), x);
    let r = _mm512_fnmadd_pd(k, _mm512_set1_pd(PIO2_LO), r);
    let z = _mm512_mul_pd(r, r);
    let horner = |coef: &[f64; 6]| {
        let mut p = _mm512_set1_pd(coef[5]);
        for c in coef[..5].iter().rev() {
            p = _mm512_fmadd_pd(p, z, _mm512_set1_pd(*c));
        }
        p
    };
    let sin_r = _mm512_fmadd_pd(_mm512_mul_pd(z, r), horner(&S), r);
    let cos_r = _mm512_fmadd_pd(
        _mm512_mul_pd(z, z),
        horner(&C),
        _mm512_fnmadd_pd(_mm512_set1_pd(0.5), z, _mm512_set1_pd(1.0)),
    );
    // Quadrant q = k mod 4: sin x = (s, c, -s, -c)[q], cos x = (c, -s, -c, s)[q].
    let q = _mm512_cvtpd_epi64(k);
    let bit = |v: __m512i, b: i64| _mm512_test_epi64_mask(v, _mm512_set1_epi64(b));
    let swap = bit(q, 1);
    let sin_x = _mm512_mask_blend_pd(swap, sin_r, cos_r);
    let cos_x = _mm512_mask_blend_pd(swap, cos_r, sin_r);
    let negate = |v: __m512d, mask: u8| _mm512_mask_sub_pd(v, mask, _mm512_setzero_pd(), v);
    let sin_x = negate(sin_x, bit(q, 2));
    let cos_x = negate(cos_x, bit(_mm512_add_epi64(q, _mm512_set1_epi64(1)), 2));
    let (mut s, mut c) = ([0.0; 8], [0.0; 8]);
    _mm512_storeu_pd(s.as_mut_ptr(), sin_x);
    _mm512_storeu_pd(c.as_mut_ptr(), cos_x);
    for (l, dir) in out.iter_mut().enumerate().take(8) {
        *dir = if thetas[l].abs() <= REDUCED {
            (c[l], s[l])
        } else {
            (thetas[l].cos(), thetas[l].sin())
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Within 2e-16 of the library's sine and cosine (both near 1 in size or tiny), the
    /// quadrant boundaries, negative headings and the fallback beyond [`REDUCED`] included.
    #[test]
    fn directions_match_the_library() {
        let mut thetas: Vec<f64> = (-4000..4000).map(|k| k as f64 * 0.003_7).collect();
        for q in -12..12 {
            let edge = q as f64 * std::f64::consts::FRAC_PI_4;
            thetas.extend([edge, edge.next_up(), edge.next_down()]);
        }
        thetas.extend([1e5 - 0.5, 1e5 + 0.5, -3e7, 1e300]);
        let mut got = vec![(0.0, 0.0); thetas.len()];
        directions(&thetas, &mut got);
        for (theta, (c, s)) in thetas.iter().zip(&got) {
            let (want_c, want_s) = (theta.cos(), theta.sin());
            assert!((c - want_c).abs() <= 2e-16, "cos {theta}: {c} vs {want_c}");
            assert!((s - want_s).abs() <= 2e-16, "sin {theta}: {s} vs {want_s}");
        }
    }
}
