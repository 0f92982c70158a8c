//! The velocity motion model ([PR] Tables 5.1 and 5.3, `motion_model_velocity` and
//! `sample_motion_model_velocity`): a control u = (v, w) held for dt moves the robot on a
//! circle of radius v / w; the executed velocities are the commanded ones plus zero-mean
//! Gaussian noise, and a final rotation gamma (noise too) lets the end heading leave the circle:
//!
//! - v: alpha1 v^2 + alpha2 w^2,
//! - w: alpha3 v^2 + alpha4 w^2,
//! - gamma: alpha5 v^2 + alpha6 w^2 (variances).
//!
//! Departures from [PR], both where Table 5.1's formulas divide by zero or lose a sign:
//! - a rotational velocity below `MIN_TURN` (rad/s) moves on a straight line (the circle's
//!   limit), in the sampler and in the inverse;
//! - the inverse recovers v as w times the *signed* radius (centre to the left positive): Table
//!   5.1's v = (dtheta / dt) r* has the sign of dtheta, wrong for a forward right turn.
//!
//! The density is Table 5.1's: the product of the three control-noise densities at the
//! velocities that would have moved `before` to `after` (a density over the controls, not
//! normalised over poses), here in log space.

use rayon::prelude::*;

use super::noise::{log_normal, par_sample};
use crate::error::{check_len, Error, Result};
use crate::geometry::{wrap_angle, Pose2};

/// Turn rates below this (rad/s) are straight-line motion.
pub const MIN_TURN: f64 = 1e-9;

/// The noise parameters alpha1 .. alpha6, all >= 0.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VelocityNoise(pub [f64; 6]);

impl VelocityNoise {
    /// Checks every alpha is finite and >= 0.
    pub fn validate(&self) -> Result<()> {
        for (k, a) in self.0.iter().enumerate() {
            if !(a.is_finite() && *a >= 0.0) {
                return Err(Error::invalid(
                    &format!("alpha{}", k + 1),
                    format!("{a}; expected a variance factor >= 0"),
                ));
            }
        }
        Ok(())
    }

    /// Variances of (v, w, gamma) for the control (v, w).
    fn variances(&self, v: f64, w: f64) -> [f64; 3] {
        let a = self.0;
        let (v2, w2) = (v * v, w * w);
        [
            a[0] * v2 + a[1] * w2,
            a[2] * v2 + a[3] * w2,
            a[4] * v2 + a[5] * w2,
        ]
    }
}

/// The pose reached from `p` by velocities (v, w) held for `dt`, then turned by `gamma` dt
/// ([PR] Table 5.3, lines 4-6).
pub fn advance(p: Pose2, v: f64, w: f64, gamma: f64, dt: f64) -> Pose2 {
    let theta = p.theta + w * dt;
    let (x, y) = if w.abs() < MIN_TURN {
        (p.x + v * dt * p.theta.cos(), p.y + v * dt * p.theta.sin())
    } else {
        let r = v / w;
        (
            p.x - r * p.theta.sin() + r * theta.sin(),
            p.y + r * p.theta.cos() - r * theta.cos(),
        )
    };
    Pose2::new(x, y, wrap_angle(theta + gamma * dt))
}

/// The velocities (v, w) and final turn rate gamma that move `a` to `b` in `dt` ([PR] Table
/// 5.1, lines 2-8, with the signed radius): the circle through both positions tangent to `a`'s
/// heading.
pub fn controls(a: Pose2, b: Pose2, dt: f64) -> [f64; 3] {
    let (c, s) = (a.theta.cos(), a.theta.sin());
    let (dx, dy) = (b.x - a.x, b.y - a.y);
    // Forward and leftward displacement in a's frame.
    let (forward, left) = (c * dx + s * dy, -s * dx + c * dy);
    let (v, w) = if left.abs() <= 1e-12 * forward.abs().max(1e-300) {
        (forward / dt, 0.0)
    } else {
        // The centre lies on a's left normal at signed radius r: |p - centre| = |r| gives
        // r = (forward^2 + left^2) / (2 left).
        let r = (forward * forward + left * left) / (2.0 * left);
        // The angle swept about the centre, from a's position to b's.
        let swept = (forward / r).atan2(1.0 - left / r);
        let w = swept / dt;
        (w * r, w)
    };
    let gamma = wrap_angle(b.theta - a.theta - w * dt) / dt;
    [v, w, gamma]
}

/// [`controls`] of paired flat `(N, 3)` poses into `out` (N x 3), in parallel.
pub fn controls_many(before: &[f64], after: &[f64], dt: f64, out: &mut [f64]) -> Result<()> {
    check_dt(dt)?;
    check_len("after", after, before.len())?;
    check_len("out", out, before.len())?;
    out.par_chunks_mut(3)
        .zip(before.par_chunks(3).zip(after.par_chunks(3)))
        .for_each(|(o, (a, b))| {
            o.copy_from_slice(&controls(Pose2::from_slice(a), Pose2::from_slice(b), dt));
        });
    Ok(())
}

/// Checks a control duration.
fn check_dt(dt: f64) -> Result<()> {
    if dt.is_finite() && dt > 0.0 {
        Ok(())
    } else {
        Err(Error::invalid(
            "dt",
            format!("{dt} s; expected a positive duration"),
        ))
    }
}

/// Poses `(N, 3)` moved by the control (v, w) for `dt` with sampled noise ([PR] Table 5.3), in
/// parallel; `seed` makes the draw reproducible (a generator a block of poses).
pub fn sample(
    noise: &VelocityNoise,
    poses: &[f64],
    (v, w): (f64, f64),
    dt: f64,
    seed: u64,
    out: &mut [f64],
) -> Result<()> {
    noise.validate()?;
    check_dt(dt)?;
    check_len("out", out, poses.len())?;
    let sd = noise.variances(v, w).map(f64::sqrt);
    par_sample(poses, seed, out, |draw, p, o| {
        let (v_hat, w_hat, gamma) = (v + draw(sd[0]), w + draw(sd[1]), draw(sd[2]));
        let moved = advance(Pose2::from_slice(p), v_hat, w_hat, gamma, dt);
        o.copy_from_slice(&[moved.x, moved.y, moved.theta]);
    });
    Ok(())
}

/// log p(x_t | u_t, x_{t-1}) of each `before` pose moving to the matching `after` pose under
/// the control (v, w) for `dt` ([PR] Table 5.1 in log space). A zero variance is a point
/// mass: +inf where the recovered velocity equals the control's, -inf elsewhere.
pub fn logpdf(
    noise: &VelocityNoise,
    before: &[f64],
    after: &[f64],
    (v, w): (f64, f64),
    dt: f64,
    out: &mut [f64],
) -> Result<()> {
    noise.validate()?;
    check_dt(dt)?;
    check_len("after", after, before.len())?;
    check_len("out", out, before.len() / 3)?;
    let var = noise.variances(v, w);
    out.par_iter_mut().enumerate().for_each(|(n, o)| {
        let a = Pose2::from_slice(&before[3 * n..3 * n + 3]);
        let b = Pose2::from_slice(&after[3 * n..3 * n + 3]);
        let [v_hat, w_hat, gamma] = controls(a, b, dt);
        let err = [v - v_hat, w - w_hat, gamma];
        *o = err.iter().zip(var).map(|(&e, v)| log_normal(e, v)).sum();
    });
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn advance_follows_the_circle() {
        // A quarter circle of radius 2 to the left: from the origin facing +x to (2, 2) facing +y.
        let p = advance(
            Pose2::default(),
            std::f64::consts::PI,
            0.5 * std::f64::consts::PI,
            0.0,
            1.0,
        );
        assert!((p.x - 2.0).abs() < 1e-12 && (p.y - 2.0).abs() < 1e-12);
        assert!((p.theta - 0.5 * std::f64::consts::PI).abs() < 1e-12);
        // No turn: a straight line.
        let q = advance(Pose2::new(1.0, 1.0, 0.3), 2.0, 0.0, 0.0, 0.5);
        assert!((q.x - (1.0 + 0.3f64.cos())).abs() < 1e-12);
    }

    #[test]
    fn controls_invert_advance_for_every_turn_and_direction() {
        let start = Pose2::new(0.5, -1.0, 2.0);
        for (v, w, gamma) in [
            (1.0, 0.5, 0.1),
            (1.0, -0.5, -0.2),
            (-0.7, 0.3, 0.0),
            (-0.7, -1.1, 0.3),
            (0.4, 0.0, 0.05),
            (0.8, 2.5, 0.0),
        ] {
            let end = advance(start, v, w, gamma, 0.8);
            let [v2, w2, g2] = controls(start, end, 0.8);
            assert!((v2 - v).abs() < 1e-9, "v {v} -> {v2}");
            assert!((w2 - w).abs() < 1e-9, "w {w} -> {w2}");
            assert!((g2 - gamma).abs() < 1e-9, "gamma {gamma} -> {g2}");
        }
    }

    #[test]
    fn bad_inputs_are_named() {
        let noise = VelocityNoise([0.1; 6]);
        let mut out = [0.0; 3];
        let err = sample(&noise, &[0.0; 3], (1.0, 0.1), 0.0, 0, &mut out).unwrap_err();
        assert!(err.to_string().contains("dt"));
        let bad = VelocityNoise([0.1, 0.1, 0.1, 0.1, -1.0, 0.1]);
        let err = sample(&bad, &[0.0; 3], (1.0, 0.1), 0.1, 0, &mut out).unwrap_err();
        assert!(err.to_string().contains("alpha5"));
    }
}
