//! The odometry motion model ([PR] Tables 5.5 and 5.6, `motion_model_odometry` and
//! `sample_motion_model_odometry`): the odometry's motion between two poses is read as a
//! rotation delta_rot1, a translation delta_trans and a rotation delta_rot2, each perturbed by
//! zero-mean Gaussian noise of variance
//!
//! - rot1: alpha1 rot1^2 + alpha2 trans^2,
//! - trans: alpha3 trans^2 + alpha4 (rot1^2 + rot2^2),
//! - rot2: alpha1 rot2^2 + alpha2 trans^2.
//!
//! Two deviations from [PR], both as nav2_amcl's odometry model makes them:
//! - for a motion shorter than `MIN_TRANSLATION` (1 cm: turning on the spot, with the odometry's
//!   jitter) delta_rot1 is taken as 0 and the whole turn as delta_rot2. The heading of a 1 cm
//!   jitter is arbitrary, and read as a rotation of up to pi it would make the alpha1 and
//!   alpha4 terms spread the particles by metres (on the embedded Intel log, 1 m steps with
//!   turns on the spot, this lost track at every such turn);
//! - in the variances a rotation counts by its distance to 0 or to pi, whichever is smaller, so
//!   that driving backwards (rot1 = pi) is not noise of a half turn.

use rayon::prelude::*;

use super::noise::{log_normal, par_sample};
use crate::error::{check_len, Error, Result};
use crate::geometry::{wrap_angle, Pose2};

/// Translations shorter than this (metres) have no heading of their own (nav2_amcl's 0.01).
pub const MIN_TRANSLATION: f64 = 0.01;

/// The noise parameters alpha1 .. alpha4, all >= 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OdometryNoise {
    /// Rotation noise from rotation.
    pub alpha1: f64,
    /// Rotation noise from translation.
    pub alpha2: f64,
    /// Translation noise from translation.
    pub alpha3: f64,
    /// Translation noise from rotation.
    pub alpha4: f64,
}

impl OdometryNoise {
    /// Checks every alpha is finite and >= 0.
    pub fn validate(&self) -> Result<()> {
        for (name, a) in [
            ("alpha1", self.alpha1),
            ("alpha2", self.alpha2),
            ("alpha3", self.alpha3),
            ("alpha4", self.alpha4),
        ] {
            if !(a.is_finite() && a >= 0.0) {
                return Err(Error::invalid(
                    name,
                    format!("{a}; expected a variance factor >= 0"),
                ));
            }
        }
        Ok(())
    }

    /// The variances of (rot1, trans, rot2) for a motion decomposed as `d`.
    fn variances(&self, d: [f64; 3]) -> [f64; 3] {
        let alphas = [self.alpha1, self.alpha2, self.alpha3, self.alpha4];
        variance_terms(d).map(|row| row.iter().zip(alphas).map(|(t, a)| t * a).sum())
    }
}

/// What multiplies each alpha in the variances of (rot1, trans, rot2) for a motion decomposed
/// as `d` (rows: the three parts; columns: alpha1 .. alpha4), each rotation by its distance to
/// 0 or pi. Linear in the alphas, so a fit of them needs these terms once.
pub fn variance_terms(d: [f64; 3]) -> [[f64; 4]; 3] {
    let turn = |r: f64| {
        let r = r.abs();
        let r = r.min(std::f64::consts::PI - r);
        r * r
    };
    let (r1, t, r2) = (turn(d[0]), d[1] * d[1], turn(d[2]));
    [[r1, t, 0.0, 0.0], [0.0, 0.0, t, r1 + r2], [r2, t, 0.0, 0.0]]
}

/// (delta_rot1, delta_trans, delta_rot2) of the motion from `a` to `b` ([PR] Table 5.5, lines
/// 2-4), with the on-the-spot turn as above.
pub fn decompose(a: Pose2, b: Pose2) -> [f64; 3] {
    let (dx, dy) = (b.x - a.x, b.y - a.y);
    let trans = (dx * dx + dy * dy).sqrt();
    let rot1 = if trans < MIN_TRANSLATION {
        0.0
    } else {
        wrap_angle(dy.atan2(dx) - a.theta)
    };
    [rot1, trans, wrap_angle(b.theta - a.theta - rot1)]
}

/// Poses `(N, 3)` moved by the odometry motion `motion` (the pose of the odometry's end in the
/// frame of its start) with sampled noise ([PR] Table 5.6), in parallel; `seed` makes the draw
/// reproducible (each block of poses has its own generator seeded from it).
pub fn sample(
    noise: &OdometryNoise,
    poses: &[f64],
    motion: Pose2,
    seed: u64,
    out: &mut [f64],
) -> Result<()> {
    noise.validate()?;
    check_len("out", out, poses.len())?;
    let d = decompose(Pose2::default(), motion);
    let sd = noise.variances(d).map(f64::sqrt);
    par_sample(poses, seed, out, |draw, p, o| {
        let rot1 = d[0] - draw(sd[0]);
        let trans = d[1] - draw(sd[1]);
        let rot2 = d[2] - draw(sd[2]);
        let heading = p[2] + rot1;
        o[0] = p[0] + trans * heading.cos();
        o[1] = p[1] + trans * heading.sin();
        o[2] = wrap_angle(heading + rot2);
    });
    Ok(())
}

/// log p(x_t | u_t, x_{t-1}) of moving from each `before` pose to the matching `after` pose
/// given the odometry motion `motion` ([PR] Table 5.5, in log space; angles wrapped). A zero
/// variance gives a point mass: log density +inf where the motion matches it exactly, -inf
/// elsewhere.
pub fn logpdf(
    noise: &OdometryNoise,
    before: &[f64],
    after: &[f64],
    motion: Pose2,
    out: &mut [f64],
) -> Result<()> {
    noise.validate()?;
    check_len("after", after, before.len())?;
    check_len("out", out, before.len() / 3)?;
    let d = decompose(Pose2::default(), motion);
    let var = noise.variances(d);
    out.par_iter_mut().enumerate().for_each(|(n, o)| {
        let err = residual(d, &before[3 * n..3 * n + 3], &after[3 * n..3 * n + 3]);
        *o = err.iter().zip(var).map(|(&e, v)| log_normal(e, v)).sum();
    });
    Ok(())
}

/// The odometry's (rot1, trans, rot2) `d` less those of the move from `before` to `after`.
fn residual(d: [f64; 3], before: &[f64], after: &[f64]) -> [f64; 3] {
    let hat = decompose(Pose2::from_slice(before), Pose2::from_slice(after));
    [
        wrap_angle(d[0] - hat[0]),
        d[1] - hat[1],
        wrap_angle(d[2] - hat[2]),
    ]
}

/// For each step n, the residuals of [PR] Table 5.5 (the odometry motion `motions[n]` against
/// the move from `before[n]` to `after[n]`) and the terms multiplying each alpha in their
/// variances: 15 numbers a step, 3 residuals then the 3 x 4 terms of [`variance_terms`]. What a
/// maximum-likelihood fit of the alphas needs, computed once.
pub fn residuals(before: &[f64], after: &[f64], motions: &[f64], out: &mut [f64]) -> Result<()> {
    check_len("after", after, before.len())?;
    check_len("motions", motions, before.len())?;
    check_len("out", out, before.len() / 3 * 15)?;
    out.par_chunks_mut(15).enumerate().for_each(|(n, o)| {
        let d = decompose(
            Pose2::default(),
            Pose2::from_slice(&motions[3 * n..3 * n + 3]),
        );
        let span = 3 * n..3 * n + 3;
        o[..3].copy_from_slice(&residual(d, &before[span.clone()], &after[span]));
        for (row, terms) in variance_terms(d).iter().enumerate() {
            o[3 + 4 * row..7 + 4 * row].copy_from_slice(terms);
        }
    });
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn residuals_and_terms_give_the_density() {
        let noise = OdometryNoise {
            alpha1: 0.05,
            alpha2: 0.01,
            alpha3: 0.02,
            alpha4: 0.03,
        };
        let before = [1.0, 2.0, 0.3];
        let motion = Pose2::new(0.6, 0.1, 0.4);
        // Exactly the odometry's motion: no residual.
        let exact = Pose2::from_slice(&before).compose(&motion);
        let mut out = [0.0; 15];
        residuals(
            &before,
            &[exact.x, exact.y, exact.theta],
            &[0.6, 0.1, 0.4],
            &mut out,
        )
        .unwrap();
        assert!(out[..3].iter().all(|e| e.abs() < 1e-12), "{:?}", &out[..3]);
        // Elsewhere, the residuals and the terms times the alphas are logpdf's Gaussians.
        let after = [1.55, 2.3, 0.65];
        residuals(&before, &after, &[0.6, 0.1, 0.4], &mut out).unwrap();
        let alphas = [0.05, 0.01, 0.02, 0.03];
        let mut expected = 0.0;
        for part in 0..3 {
            let terms = &out[3 + 4 * part..7 + 4 * part];
            let v: f64 = terms.iter().zip(alphas).map(|(t, a)| t * a).sum();
            expected += log_normal(out[part], v);
        }
        let mut density = [0.0];
        logpdf(&noise, &before, &after, motion, &mut density).unwrap();
        assert!(
            (density[0] - expected).abs() < 1e-12,
            "{} {expected}",
            density[0]
        );
    }

    #[test]
    fn decomposition_recomposes_the_motion() {
        let a = Pose2::new(1.0, -2.0, 0.4);
        let b = Pose2::new(1.7, -1.1, -2.9);
        let [r1, t, r2] = decompose(a, b);
        let h = a.theta + r1;
        let back = Pose2::new(a.x + t * h.cos(), a.y + t * h.sin(), wrap_angle(h + r2));
        assert!((back.x - b.x).abs() < 1e-12 && (back.y - b.y).abs() < 1e-12);
        assert!(wrap_angle(back.theta - b.theta).abs() < 1e-12);
        // Turning on the spot: all of it is rot2.
        assert_eq!(decompose(a, Pose2::new(1.0, -2.0, 1.4)), [0.0, 0.0, 1.0]);
    }

    #[test]
    fn noise_free_samples_are_the_motion_and_seeds_repeat() {
        let noise = OdometryNoise {
            alpha1: 0.0,
            alpha2: 0.0,
            alpha3: 0.0,
            alpha4: 0.0,
        };
        let poses = [0.0, 0.0, 0.0, 2.0, 1.0, 1.5];
        let mut out = [0.0; 6];
        sample(&noise, &poses, Pose2::new(1.0, 0.5, 0.3), 7, &mut out).unwrap();
        let moved = Pose2::new(2.0, 1.0, 1.5).compose(&Pose2::new(1.0, 0.5, 0.3));
        assert!((out[3] - moved.x).abs() < 1e-12 && (out[4] - moved.y).abs() < 1e-12);
        let noisy = OdometryNoise {
            alpha1: 0.1,
            alpha2: 0.1,
            alpha3: 0.1,
            alpha4: 0.1,
        };
        let (mut a, mut b) = ([0.0; 6], [0.0; 6]);
        sample(&noisy, &poses, Pose2::new(1.0, 0.5, 0.3), 7, &mut a).unwrap();
        sample(&noisy, &poses, Pose2::new(1.0, 0.5, 0.3), 7, &mut b).unwrap();
        assert_eq!(a, b);
        let bad = OdometryNoise {
            alpha3: -1.0,
            ..noisy
        };
        assert!(sample(&bad, &poses, Pose2::default(), 0, &mut a).is_err());
    }
}
