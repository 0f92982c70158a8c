//! The landmark model with known correspondence, [PR] Table 6.4
//! (`landmark_model_known_correspondence`) and equation 6.40: a feature f = (r, phi, s) of
//! landmark j at (m_x, m_y) with signature s_j, seen from the sensor at (x, y, theta), has
//!
//! r_hat = sqrt((m_x - x)^2 + (m_y - y)^2),  phi_hat = atan2(m_y - y, m_x - x) - theta,
//! p(f | c = j, x, m) = N(r - r_hat; sigma_r) N(phi - phi_hat; sigma_phi) N(s - s_j; sigma_s),
//!
//! in log space, the bearing difference wrapped to (-pi, pi]. The lecture's slide of Table 6.4
//! leaves the -theta out of phi_hat (an erratum of the book); eq. 6.40 has it, as here. Range-only
//! (beacons, UWB) and bearing-only (cameras) sensors keep one of the two factors; the signature
//! factor is used only where a sigma_s is given.
//!
//! One departure from eq. 6.40, off by default: a range sensor that times a signal (UWB radio,
//! sonar beacons) may carry a systematic error, a clock-rate scale and a fixed delay, so the
//! expected range is `scale * r_hat + bias` (scale 1 and bias 0 are eq. 6.40). The CMU Plaza
//! beacons read 1.07 times the surveyed distance.

use rayon::prelude::*;

use crate::error::{check_len, Error, Result};
use crate::geometry::{wrap_angle, Pose2};
use crate::interrupt::Interrupt;
use crate::models::landmark_covariance::{feature_noise, FeatureNoise};
use crate::special;

/// Which factors of eq. 6.40 the sensor measures, with their standard deviations.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LandmarkNoise {
    /// Range standard deviation (m), or None for a bearing-only sensor.
    pub sigma_range: Option<f64>,
    /// Bearing standard deviation (rad), or None for a range-only sensor.
    pub sigma_bearing: Option<f64>,
    /// Signature standard deviation, or None to ignore signatures.
    pub sigma_signature: Option<f64>,
    /// The range's calibration (scale, bias): the expected range is scale * r_hat + bias.
    pub range_calibration: (f64, f64),
}

const LOG_SQRT_2PI: f64 = 0.918_938_533_204_672_8;

impl LandmarkNoise {
    /// Each sigma given must be positive and finite, and range or bearing must be given.
    pub fn validate(&self) -> Result<()> {
        let named = [
            ("sigma_range", self.sigma_range),
            ("sigma_bearing", self.sigma_bearing),
            ("sigma_signature", self.sigma_signature),
        ];
        for (name, s) in named {
            if let Some(v) = s {
                if !(v.is_finite() && v > 0.0) {
                    return Err(Error::invalid(
                        name,
                        format!("{v}; expected a positive number"),
                    ));
                }
            }
        }
        let (scale, bias) = self.range_calibration;
        if !(scale.is_finite() && scale > 0.0 && bias.is_finite()) {
            return Err(Error::invalid(
                "range_calibration",
                format!("({scale}, {bias}); expected a positive scale and a finite bias"),
            ));
        }
        if self.sigma_range.is_none() && self.sigma_bearing.is_none() {
            return Err(Error::invalid(
                "sigma_range",
                "neither range nor bearing is measured; give sigma_range or sigma_bearing",
            ));
        }
        Ok(())
    }
}

/// The factors' 1 / sigma and their summed normalisers, computed once per call: the scoring
/// loop then spends its time on the geometry (one sqrt and one atan2 a term).
#[derive(Debug, Clone, Copy)]
struct Terms {
    inv: [f64; 3],
    on: [bool; 3],
    constant: f64,
    scale: f64,
    bias: f64,
}

impl Terms {
    fn new(noise: &LandmarkNoise) -> Self {
        let sigmas = [
            noise.sigma_range,
            noise.sigma_bearing,
            noise.sigma_signature,
        ];
        let constant = sigmas
            .iter()
            .flatten()
            .map(|s| -s.ln() - LOG_SQRT_2PI)
            .sum();
        Terms {
            inv: sigmas.map(|s| s.map_or(0.0, |v| 1.0 / v)),
            on: sigmas.map(|s| s.is_some()),
            constant,
            scale: noise.range_calibration.0,
            bias: noise.range_calibration.1,
        }
    }
}

/// Checks features `(M, 4)` = (r, phi, s, row): the row a landmark of `count`, and the values the
/// sensor measures finite (a NaN range is an error, not a reading to skip).
pub fn check_features(features: &[f64], count: usize, noise: &LandmarkNoise) -> Result<()> {
    if !features.len().is_multiple_of(4) {
        return Err(Error::invalid(
            "measurements",
            format!(
                "{} values; expected (M, 4): range, bearing, signature, landmark row",
                features.len()
            ),
        ));
    }
    for (k, f) in features.chunks_exact(4).enumerate() {
        let row = f[3];
        if !(row.is_finite() && row >= 0.0 && row.fract() == 0.0 && (row as usize) < count) {
            return Err(Error::invalid(
                "measurements",
                format!("row {k}: landmark {row}; expected a row of the {count} landmarks"),
            ));
        }
        let used = [
            ("range", f[0], noise.sigma_range.is_some()),
            ("bearing", f[1], noise.sigma_bearing.is_some()),
            ("signature", f[2], noise.sigma_signature.is_some()),
        ];
        for (name, v, on) in used {
            if on && !v.is_finite() {
                return Err(Error::invalid(
                    "measurements",
                    format!("row {k}: {name} {v}; expected a finite number"),
                ));
            }
        }
    }
    Ok(())
}

/// A measurement: features `(M, 4)` = (r, phi, s, landmark row) and, optionally, each one's
/// covariance `(M, 3, 3)` over (r, phi, s) in place of the model's sigmas
/// ([`crate::models::landmark_covariance`]).
#[derive(Debug, Clone, Copy)]
pub struct Features<'a> {
    pub values: &'a [f64],
    pub covariance: Option<&'a [f64]>,
}

/// Log-likelihoods of the features from N robot poses `(N, 3)`, `sensor_pose` composed: the sum
/// over features into `out` (N,), or with `per_feature` each feature's term into `out` (N, M).
/// NaN for a non-finite pose.
pub fn log_likelihood(
    noise: &LandmarkNoise,
    landmarks: &[f64],
    features: Features<'_>,
    poses: &[f64],
    sensor_pose: Pose2,
    per_feature: bool,
    out: &mut [f64],
) -> Result<()> {
    noise.validate()?;
    if !landmarks.len().is_multiple_of(3) {
        return Err(Error::invalid(
            "landmarks",
            "expected (L, 3): x, y, signature",
        ));
    }
    check_features(features.values, landmarks.len() / 3, noise)?;
    let (n, m) = (poses.len() / 3, features.values.len() / 4);
    let width = if per_feature { m } else { 1 };
    check_len("out", out, n * width)?;
    if width == 0 {
        return Ok(());
    }
    let terms = Terms::new(noise);
    let own = match features.covariance {
        Some(c) => Some(feature_noise(c, m, terms.on)?),
        None => None,
    };
    let pairs = terms.pairs(features.values, landmarks, own.as_deref());
    let stop = Interrupt::current();
    out.par_chunks_mut(CHUNK * width)
        .enumerate()
        .try_for_each(|(c, rows)| {
            stop.check()?;
            let first = c * CHUNK;
            let sensors = Sensors::new(
                &poses[3 * first..3 * (first + rows.len() / width)],
                sensor_pose,
            );
            terms.score(&pairs, &sensors, per_feature, rows);
            Ok(())
        })
}

/// Poses scored together: the loops over them, one factor of one feature at a time, are
/// branch-free and vectorise.
const CHUNK: usize = 128;

/// A feature joined with its landmark: the measured range and bearing (wrapped), the
/// landmark's position, and the feature's pose-independent terms (normalisers, signature); with
/// its own covariance, that noise and the raw signature residual.
#[derive(Debug, Clone, Copy)]
struct Pair {
    r: f64,
    phi: f64,
    m_x: f64,
    m_y: f64,
    constant: f64,
    own: Option<(FeatureNoise, f64)>,
}

impl Pair {
    /// The measured range less the expected (calibrated) range from the sensor at (x, y).
    #[inline]
    fn range_residual(&self, scale: f64, bias: f64, x: f64, y: f64) -> f64 {
        let (dx, dy) = (self.m_x - x, self.m_y - y);
        self.r - (scale * (dx * dx + dy * dy).sqrt() + bias)
    }

    /// The measured bearing less the expected one from the sensor at (x, y, theta), wrapped.
    #[inline]
    fn bearing_residual(&self, x: f64, y: f64, theta: f64) -> f64 {
        wrap_once(self.phi - (special::atan2(self.m_y - y, self.m_x - x) - theta))
    }
}

/// The sensor poses of a chunk of robot poses, as columns (headings wrapped), and which of the
/// robot poses were finite.
struct Sensors {
    x: Vec<f64>,
    y: Vec<f64>,
    theta: Vec<f64>,
    finite: Vec<bool>,
}

impl Sensors {
    fn new(poses: &[f64], mount: Pose2) -> Self {
        let n = poses.len() / 3;
        let mut s = Sensors {
            x: Vec::with_capacity(n),
            y: Vec::with_capacity(n),
            theta: Vec::with_capacity(n),
            finite: Vec::with_capacity(n),
        };
        for p in poses.chunks_exact(3) {
            let ok = p.iter().all(|v| v.is_finite());
            let q = if ok {
                Pose2::from_slice(p).compose(&mount)
            } else {
                Pose2::default()
            };
            s.x.push(q.x);
            s.y.push(q.y);
            s.theta.push(wrap_angle(q.theta));
            s.finite.push(ok);
        }
        s
    }
}

impl Terms {
    fn pairs(
        &self,
        features: &[f64],
        landmarks: &[f64],
        own: Option<&[FeatureNoise]>,
    ) -> Vec<Pair> {
        features
            .chunks_exact(4)
            .enumerate()
            .map(|(k, f)| {
                let j = f[3] as usize;
                let m = &landmarks[3 * j..3 * j + 3];
                let e_s = if self.on[2] { f[2] - m[2] } else { 0.0 };
                let e = e_s * self.inv[2];
                Pair {
                    r: f[0],
                    phi: if self.on[1] { wrap_angle(f[1]) } else { 0.0 },
                    m_x: m[0],
                    m_y: m[1],
                    constant: self.constant - 0.5 * e * e,
                    own: own.map(|o| (o[k], e_s)),
                }
            })
            .collect()
    }

    /// `pair`'s log density from each sensor, into `acc`.
    fn feature(&self, pair: &Pair, s: &Sensors, acc: &mut [f64]) {
        if let Some((noise, e_s)) = pair.own {
            return self.feature_own(pair, &noise, e_s, s, acc);
        }
        acc.iter_mut().for_each(|a| *a = pair.constant);
        let xy = s.x.iter().zip(&s.y);
        if self.on[0] {
            let (scale, bias, inv) = (self.scale, self.bias, self.inv[0]);
            for (a, (x, y)) in acc.iter_mut().zip(xy.clone()) {
                let e = pair.range_residual(scale, bias, *x, *y) * inv;
                *a -= 0.5 * e * e;
            }
        }
        if self.on[1] {
            let inv = self.inv[1];
            for ((a, (x, y)), theta) in acc.iter_mut().zip(xy).zip(&s.theta) {
                let e = pair.bearing_residual(*x, *y, *theta) * inv;
                *a -= 0.5 * e * e;
            }
        }
    }

    /// `pair`'s log density under its own covariance: the residuals first, then the quadratic
    /// form (unmeasured residuals are 0, their precision too).
    fn feature_own(
        &self,
        pair: &Pair,
        noise: &FeatureNoise,
        e_s: f64,
        s: &Sensors,
        acc: &mut [f64],
    ) {
        let mut e_r = vec![0.0; acc.len()];
        let mut e_b = vec![0.0; acc.len()];
        let xy = s.x.iter().zip(&s.y);
        for (((er, eb), (x, y)), theta) in e_r.iter_mut().zip(e_b.iter_mut()).zip(xy).zip(&s.theta)
        {
            if self.on[0] {
                *er = pair.range_residual(self.scale, self.bias, *x, *y);
            }
            if self.on[1] {
                *eb = pair.bearing_residual(*x, *y, *theta);
            }
        }
        for ((a, er), eb) in acc.iter_mut().zip(&e_r).zip(&e_b) {
            *a = noise.log_density(*er, *eb, e_s);
        }
    }

    /// The rows of a chunk: each pose's sum over features, or its term of each feature.
    fn score(&self, pairs: &[Pair], s: &Sensors, per_feature: bool, rows: &mut [f64]) {
        let n = s.x.len();
        let mut acc = vec![0.0; n];
        let mut sum = vec![0.0; n];
        for (j, pair) in pairs.iter().enumerate() {
            self.feature(pair, s, &mut acc);
            if per_feature {
                for (k, v) in acc.iter().enumerate() {
                    rows[k * pairs.len() + j] = *v;
                }
            } else {
                sum.iter_mut().zip(&acc).for_each(|(t, v)| *t += v);
            }
        }
        if !per_feature {
            rows.copy_from_slice(&sum);
        }
        let width = rows.len() / n.max(1);
        for (k, ok) in s.finite.iter().enumerate() {
            if !ok {
                rows[k * width..(k + 1) * width].fill(f64::NAN);
            }
        }
    }
}

/// `a` in [-3 pi, 3 pi] (a difference of three wrapped angles) wrapped to [-pi, pi] by one
/// step of 2 pi, a select.
#[inline]
fn wrap_once(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    let up = if a < -PI { TAU } else { 0.0 };
    let down = if a > PI { TAU } else { 0.0 };
    a + up - down
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plain(values: &[f64]) -> Features<'_> {
        Features {
            values,
            covariance: None,
        }
    }

    #[test]
    fn a_feature_seen_where_it_is_scores_the_gaussians_peak() {
        let noise = LandmarkNoise {
            sigma_range: Some(0.1),
            sigma_bearing: Some(0.05),
            sigma_signature: None,
            range_calibration: (1.0, 0.0),
        };
        // Landmark at (3, 4); robot at the origin facing +y: range 5, bearing atan2(4, 3) - pi/2.
        let lm = [3.0, 4.0, 7.0];
        let phi = 4f64.atan2(3.0) - std::f64::consts::FRAC_PI_2;
        let f = [5.0, phi, 0.0, 0.0];
        let pose = [0.0, 0.0, std::f64::consts::FRAC_PI_2];
        let mut out = [0.0];
        log_likelihood(
            &noise,
            &lm,
            plain(&f),
            &pose,
            Pose2::default(),
            false,
            &mut out,
        )
        .unwrap();
        let peak = -(0.1f64.ln()) - (0.05f64.ln()) - 2.0 * LOG_SQRT_2PI;
        assert!((out[0] - peak).abs() < 1e-12);
        // Unknown rows and NaN ranges are refused.
        let bad = [5.0, phi, 0.0, 1.0];
        assert!(log_likelihood(
            &noise,
            &lm,
            plain(&bad),
            &pose,
            Pose2::default(),
            false,
            &mut out
        )
        .is_err());
        let nan = [f64::NAN, phi, 0.0, 0.0];
        assert!(log_likelihood(
            &noise,
            &lm,
            plain(&nan),
            &pose,
            Pose2::default(),
            false,
            &mut out
        )
        .is_err());
        // A calibrated sensor peaks at scale * 5 + bias.
        let calibrated = LandmarkNoise {
            range_calibration: (1.07, 0.2),
            ..noise
        };
        let long = [1.07 * 5.0 + 0.2, phi, 0.0, 0.0];
        log_likelihood(
            &calibrated,
            &lm,
            plain(&long),
            &pose,
            Pose2::default(),
            false,
            &mut out,
        )
        .unwrap();
        assert!((out[0] - peak).abs() < 1e-12);
        let zero = LandmarkNoise {
            range_calibration: (0.0, 0.0),
            ..noise
        };
        assert!(zero.validate().is_err());
        // Its own covariance, diagonal with the model's sigmas, scores as the model does.
        let cov = [0.01, 0.0, 0.0, 0.0, 0.0025, 0.0, 0.0, 0.0, 1.0];
        let own = Features {
            values: &f,
            covariance: Some(&cov),
        };
        log_likelihood(&noise, &lm, own, &pose, Pose2::default(), false, &mut out).unwrap();
        assert!((out[0] - peak).abs() < 1e-12);
    }
}
