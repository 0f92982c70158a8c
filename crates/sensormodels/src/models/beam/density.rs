//! The density of [PR] Table 6.1 (`beam_range_finder_model`): a reading z of a beam whose
//! expected range is z* is a mixture of four causes,
//!
//! p(z | z*) = z_hit p_hit + z_short p_short + z_max p_max + z_rand p_rand,
//!
//! - p_hit: a Gaussian N(z*, sigma^2) truncated to [0, max_range] (eq. 6.4-6.6), of standard
//!   deviation sigma = sigma_hit + sigma_hit_slope z*: the error grows with range on many
//!   lasers (pose and bearing jitter move the end point by an amount proportional to z*), and
//!   one sigma_hit is overconfident far away. Deviation from [PR]: eq. 6.4 has one sigma_hit
//!   (the slope 0, the default);
//! - p_short: an exponential of rate lambda_short truncated to [0, z*] (eq. 6.7-6.9);
//! - p_max: the lecture's narrow uniform of width z_small at max_range ("Max range" slide), or a
//!   point mass at max_range ([PR] eq. 6.10, its indicator); with the point mass a max reading is
//!   a discrete event, to which the continuous causes give no probability;
//! - p_rand: the uniform 1 / max_range on [0, max_range) (eq. 6.11).
//!
//! Both truncation normalisers are exact, so the mixture integrates to 1 over [0, max_range].
//! Densities are computed in log space and combined with log-sum-exp: a reading many sigma from
//! z* has p_hit = 0 in floating point but a finite log p.
//! Deviation from [PR]: for z* <= 0 the truncated exponential has no support; its term is 0.

use rayon::prelude::*;

use crate::error::{check_len, Error, Result};
use crate::interrupt::Interrupt;
use crate::special::{log_sum_exp, normal_cdf};

/// How the max-range cause is represented.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MaxRange {
    /// Uniform of this width (metres) just below max_range: p_max = 1 / z_small there.
    Uniform(f64),
    /// Point mass at max_range: p_max = 1 for a max reading, 0 elsewhere.
    PointMass,
}

/// The parameters of [PR] Table 6.1, validated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BeamParams {
    /// Weight of the measurement-noise (hit) cause.
    pub z_hit: f64,
    /// Weight of unexpected obstacles (short readings).
    pub z_short: f64,
    /// Weight of max-range readings (missed obstacles).
    pub z_max: f64,
    /// Weight of random readings.
    pub z_rand: f64,
    /// Standard deviation of the hit Gaussian at z* = 0, metres.
    pub sigma_hit: f64,
    /// Growth of the hit Gaussian's standard deviation with z* (metres per metre, >= 0).
    pub sigma_hit_slope: f64,
    /// Rate of the short-reading exponential, 1 / metres.
    pub lambda_short: f64,
    /// The sensor's maximum range, metres.
    pub max_range: f64,
    /// Representation of p_max.
    pub max_mode: MaxRange,
}

fn positive(name: &str, v: f64) -> Result<()> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(Error::invalid(
            name,
            format!("{v}; expected a positive finite number"),
        ))
    }
}

impl BeamParams {
    /// Checks weights (>= 0, summing to 1 within 1e-9), sigma, lambda, max_range and z_small.
    pub fn validate(&self) -> Result<()> {
        let weights = [
            ("z_hit", self.z_hit),
            ("z_short", self.z_short),
            ("z_max", self.z_max),
            ("z_rand", self.z_rand),
        ];
        for (name, w) in weights {
            if !(w.is_finite() && w >= 0.0) {
                return Err(Error::invalid(name, format!("{w}; expected a weight >= 0")));
            }
        }
        let sum: f64 = weights.iter().map(|(_, w)| w).sum();
        if (sum - 1.0).abs() > 1e-9 {
            return Err(Error::invalid(
                "z_hit + z_short + z_max + z_rand",
                format!("{sum}; expected 1"),
            ));
        }
        positive("sigma_hit", self.sigma_hit)?;
        if !(self.sigma_hit_slope.is_finite() && self.sigma_hit_slope >= 0.0) {
            let text = format!("{}; expected a finite number >= 0", self.sigma_hit_slope);
            return Err(Error::invalid("sigma_hit_slope", text));
        }
        positive("lambda_short", self.lambda_short)?;
        positive("max_range", self.max_range)?;
        if let MaxRange::Uniform(z_small) = self.max_mode {
            positive("z_small", z_small)?;
            if z_small > self.max_range {
                return Err(Error::invalid(
                    "z_small",
                    format!("{z_small}; expected at most max_range"),
                ));
            }
        }
        Ok(())
    }

    /// The hit Gaussian's standard deviation for expected range `z_exp` (in [0, max_range]).
    #[inline(always)]
    pub fn sigma_at(&self, z_exp: f64) -> f64 {
        self.sigma_hit + self.sigma_hit_slope * z_exp
    }

    /// Log densities of the four causes at reading `z` for expected range `z_exp`, in the order
    /// hit, short, max, rand; -inf where a cause has no support. Readings above max_range (and
    /// +inf, no return) count as max_range.
    pub fn log_components(&self, z: f64, z_exp: f64) -> [f64; 4] {
        let r = self.max_range;
        // NaN (invalid) and negative readings have no density; +inf (no return) is a max reading.
        if z.is_nan() || z < 0.0 {
            return [f64::NEG_INFINITY; 4];
        }
        let z = z.min(r);
        if z >= r && self.max_mode == MaxRange::PointMass {
            // A max reading is a discrete event: only the point mass gives it probability.
            return [f64::NEG_INFINITY, f64::NEG_INFINITY, 0.0, f64::NEG_INFINITY];
        }
        let z_exp = z_exp.clamp(0.0, r);
        let s = self.sigma_at(z_exp);
        // Gaussian truncated to [0, max_range]: divide by its mass there.
        let mass = normal_cdf((r - z_exp) / s) - normal_cdf(-z_exp / s);
        let u = (z - z_exp) / s;
        let log_hit = -0.5 * u * u - (s * (2.0 * std::f64::consts::PI).sqrt()).ln() - mass.ln();
        let l = self.lambda_short;
        let log_short = if z_exp > 0.0 && z <= z_exp {
            // Exponential truncated to [0, z*]: divide by 1 - exp(-lambda z*), which is
            // lambda z* to double precision where that product is tiny (or underflows).
            let x = l * z_exp;
            let log_norm = if x < 1e-300 {
                l.ln() + z_exp.ln()
            } else {
                (-(-x).exp_m1()).ln()
            };
            l.ln() - l * z - log_norm
        } else {
            f64::NEG_INFINITY
        };
        let log_max = match self.max_mode {
            MaxRange::PointMass if z >= r => 0.0,
            MaxRange::Uniform(w) if z >= r - w => -w.ln(),
            _ => f64::NEG_INFINITY,
        };
        let log_rand = if z < r { -r.ln() } else { f64::NEG_INFINITY };
        [log_hit, log_short, log_max, log_rand]
    }

    /// log(w_k p_k(z | z*)) of the four causes; -inf where a weight is 0 or a cause has no
    /// support.
    pub fn weighted_log_components(&self, z: f64, z_exp: f64) -> [f64; 4] {
        let c = self.log_components(z, z_exp);
        let w = [self.z_hit, self.z_short, self.z_max, self.z_rand];
        std::array::from_fn(|k| {
            if w[k] > 0.0 {
                w[k].ln() + c[k]
            } else {
                f64::NEG_INFINITY
            }
        })
    }

    /// log p(z | z*) of the mixture, by log-sum-exp over the weighted causes.
    pub fn logpdf(&self, z: f64, z_exp: f64) -> f64 {
        log_sum_exp(&self.weighted_log_components(z, z_exp))
    }
}

/// log p(z_i | z*_i) for paired readings and expected ranges, in parallel.
pub fn logpdf_many(params: &BeamParams, z: &[f64], z_exp: &[f64], out: &mut [f64]) -> Result<()> {
    params.validate()?;
    check_len("z_exp", z_exp, z.len())?;
    check_len("out", out, z.len())?;
    // A check per reading: one load beside a log-sum-exp.
    let stop = Interrupt::current();
    out.par_iter_mut()
        .zip(z.par_iter().zip(z_exp))
        .try_for_each(|(o, (&a, &b))| {
            *o = params.logpdf(a, b);
            stop.check()
        })
}

/// The four cause log densities of paired readings, flat `(M, 4)`.
pub fn log_components_many(
    params: &BeamParams,
    z: &[f64],
    z_exp: &[f64],
    out: &mut [f64],
) -> Result<()> {
    params.validate()?;
    check_len("z_exp", z_exp, z.len())?;
    check_len("out", out, 4 * z.len())?;
    let stop = Interrupt::current();
    out.par_chunks_mut(4)
        .zip(z.par_iter().zip(z_exp))
        .try_for_each(|(o, (&a, &b))| {
            o.copy_from_slice(&params.log_components(a, b));
            stop.check()
        })
}

/// The parameters the unit tests of the beam model's files share.
#[cfg(test)]
pub(crate) fn test_params(max_mode: MaxRange) -> BeamParams {
    BeamParams {
        z_hit: 0.7,
        z_short: 0.1,
        z_max: 0.05,
        z_rand: 0.15,
        sigma_hit: 0.2,
        sigma_hit_slope: 0.0,
        lambda_short: 0.5,
        max_range: 10.0,
        max_mode,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params(max_mode: MaxRange) -> BeamParams {
        test_params(max_mode)
    }

    #[test]
    fn mixture_integrates_to_one() {
        for mode in [MaxRange::Uniform(0.05), MaxRange::PointMass] {
            let p = params(mode);
            for z_exp in [0.3, 2.0, 9.9] {
                let n = 400_000;
                let h = p.max_range / n as f64;
                // Midpoint rule below max_range; the point mass is added by hand.
                let mut total: f64 = (0..n)
                    .map(|i| p.logpdf((i as f64 + 0.5) * h, z_exp).exp() * h)
                    .sum();
                if mode == MaxRange::PointMass {
                    total += p.z_max;
                }
                assert!(
                    (total - 1.0).abs() < 2e-4,
                    "{total} for z* = {z_exp}, {mode:?}"
                );
            }
        }
    }

    #[test]
    fn far_readings_have_finite_log_density() {
        let p = BeamParams {
            z_rand: 0.0,
            z_hit: 0.85,
            z_short: 0.1,
            ..params(MaxRange::PointMass)
        };
        let v = p.logpdf(9.0, 1.0);
        assert!(v.is_finite() && v < -100.0);
        assert!(p.logpdf(f64::INFINITY, 1.0) == 0.05f64.ln());
    }

    #[test]
    fn validation_names_the_parameter() {
        let mut p = params(MaxRange::PointMass);
        p.sigma_hit = 0.0;
        assert!(
            matches!(p.validate(), Err(Error::InvalidArgument { ref name, .. }) if name == "sigma_hit")
        );
        let mut p = params(MaxRange::PointMass);
        p.z_hit = 0.5;
        assert!(p.validate().is_err());
    }
}
