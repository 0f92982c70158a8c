//! Learning the beam model's parameters by expectation-maximisation: [PR] Table 6.2
//! (`learn_intrinsic_parameters`) with two corrections, each a deviation from [PR]:
//!
//! - responsibilities include the current weights (e_ik proportional to w_k p_k(z_i)); Table
//!   6.2 omits them, and without them the weights do not converge to the maximum-likelihood
//!   estimate;
//! - lambda_short's M-step is the exact root of the truncated exponential's weighted score
//!   g(lambda) = sum_i e_i,short (1/lambda - z_i - z*_i / (e^(lambda z*_i) - 1)) (safeguarded
//!   Newton): Table 6.2's closed form ignores the truncation to [0, z*] and is biased (on 1e6
//!   readings sampled with lambda = 0.5 it converges to 0.70).
//!
//! sigma_hit's update is Table 6.2's closed form, which ignores the Gaussian's truncation to
//! [0, max_range]; it is kept only when it does not lower the expected complete-data
//! log-likelihood (otherwise sigma stays), so no iteration decreases the log-likelihood
//! (generalised EM).
//!
//! Written for speed (1e6 readings in well under a second): the E-step skips the truncation
//! normalisers where they are 1 to double precision (z* more than 8.5 sigma from both ends; the
//! Gaussian's mass beyond 8.5 sigma is below 1e-16) and causes without support.

use rayon::prelude::*;

use super::density::{BeamParams, MaxRange};
use crate::error::{check_len, Error, Result};
use crate::interrupt::Interrupt;
use crate::special::{erfc, max_term};

/// Bracket of lambda_short's M-step (1 / m): beyond it the likelihood is flat to precision.
pub const LAMBDA_RANGE: (f64, f64) = (1e-6, 1e4);

/// Readings per task of the E-step and of the M-step's sums.
const CHUNK: usize = 4096;

/// Standard deviations beyond which the truncated Gaussian's normaliser is 1 in f64.
const FAR: f64 = 8.5;

/// The outcome of [`fit`].
#[derive(Debug, Clone)]
pub struct EmFit {
    /// The fitted parameters.
    pub params: BeamParams,
    /// Iterations run.
    pub iterations: usize,
    /// Whether the mean log-likelihood changed by less than the tolerance.
    pub converged: bool,
    /// Mean log-likelihood per reading of the start and after each iteration.
    pub trace: Vec<f64>,
}

/// Sums of one E-step.
#[derive(Debug, Clone, Copy, Default)]
struct Stats {
    log_likelihood: f64,
    responsibility: [f64; 4],
    hit_squares: f64,
    /// sum of e_hit log(mass) at the current sigma, for the sigma step's check.
    hit_log_mass: f64,
    short_z: f64,
    /// The lambda score's sums at the current lambda (see [`lambda_root`]).
    short_score: (f64, f64),
}

impl Stats {
    fn add(mut self, o: Stats) -> Stats {
        self.log_likelihood += o.log_likelihood;
        for k in 0..4 {
            self.responsibility[k] += o.responsibility[k];
        }
        self.hit_squares += o.hit_squares;
        self.hit_log_mass += o.hit_log_mass;
        self.short_z += o.short_z;
        self.short_score.0 += o.short_score.0;
        self.short_score.1 += o.short_score.1;
        self
    }
}

/// The Gaussian N(z*, sigma^2)'s mass outside [0, r] (1 - its truncation normaliser), each
/// tail computed only where it is not 0 to double precision.
fn tails(z_exp: f64, sigma: f64, r: f64) -> f64 {
    let tail = |d: f64| {
        if d > FAR * sigma {
            0.0
        } else {
            0.5 * erfc(d / (sigma * std::f64::consts::SQRT_2))
        }
    };
    tail(z_exp) + tail(r - z_exp)
}

/// A product of many positive factors kept as mantissa and binary exponent, so that the sum of
/// their logarithms costs one `ln` per chunk instead of one per reading.
#[derive(Debug, Clone, Copy)]
struct LogProduct {
    mantissa: f64,
    exponent: i64,
}

impl LogProduct {
    fn new() -> Self {
        LogProduct {
            mantissa: 1.0,
            exponent: 0,
        }
    }

    /// Multiplies by a normal positive factor and renormalises the mantissa to [1, 2).
    fn mul(&mut self, factor: f64) {
        let m = self.mantissa * factor;
        let bits = m.to_bits();
        let e = ((bits >> 52) & 0x7ff) as i64 - 1023;
        self.exponent += e;
        self.mantissa = f64::from_bits((bits & !(0x7ff << 52)) | (1023 << 52));
    }

    fn ln(&self) -> f64 {
        self.mantissa.ln() + self.exponent as f64 * std::f64::consts::LN_2
    }
}

/// The unnormalised weighted densities of the four causes at one set of parameters, in linear
/// space (three exponentials per reading): the E-step's inner loop.
struct Terms {
    r: f64,
    sigma: f64,
    inv_sigma: f64,
    lambda: f64,
    hit_scale: f64,
    short_scale: f64,
    rand: f64,
    max_lo: f64,
    max_density: f64,
    point_mass: bool,
}

/// One reading's weighted densities, the Gaussian's tail mass outside [0, r] and
/// e^(-lambda z*) - 1 (kept for the lambda score).
struct Reading {
    e: [f64; 4],
    tail: f64,
    short_m1: f64,
}

impl Terms {
    fn new(p: &BeamParams) -> Self {
        let (max_lo, max_density) = match p.max_mode {
            MaxRange::Uniform(w) => (p.max_range - w, p.z_max / w),
            MaxRange::PointMass => (p.max_range, p.z_max),
        };
        Terms {
            r: p.max_range,
            sigma: p.sigma_hit,
            inv_sigma: 1.0 / p.sigma_hit,
            lambda: p.lambda_short,
            hit_scale: p.z_hit / (p.sigma_hit * (2.0 * std::f64::consts::PI).sqrt()),
            short_scale: p.z_short * p.lambda_short,
            rand: p.z_rand / p.max_range,
            max_lo,
            max_density,
            point_mass: p.max_mode == MaxRange::PointMass,
        }
    }

    #[inline(always)]
    fn reading(&self, zi: f64, ei: f64) -> Reading {
        let (mut e, mut tail, mut short_m1) = ([0.0; 4], 0.0, 0.0);
        if !(self.point_mass && zi >= self.r) {
            let u = (zi - ei) * self.inv_sigma;
            tail = tails(ei, self.sigma, self.r);
            // Beyond 38.6 sigma the Gaussian is below the smallest double.
            if u.abs() < 38.6 {
                e[0] = self.hit_scale * (-0.5 * u * u).exp() / (1.0 - tail);
            }
            if ei > 0.0 && zi <= ei && self.short_scale > 0.0 {
                // exp is cheaper than exp_m1 and exact enough where x is not tiny.
                let x = self.lambda * ei;
                short_m1 = if x > 1e-3 {
                    (-x).exp() - 1.0
                } else {
                    (-x).exp_m1()
                };
                e[1] = self.short_scale * (-self.lambda * zi).exp() / -short_m1;
            }
            if zi < self.r {
                e[3] = self.rand;
            }
        }
        if zi >= self.max_lo {
            e[2] = self.max_density;
        }
        Reading { e, tail, short_m1 }
    }
}

impl Stats {
    /// Adds one reading with responsibilities `e / total` (the weighted densities `e` and
    /// their sum); returns the hit and short responsibilities.
    #[inline(always)]
    fn add_reading(
        &mut self,
        zi: f64,
        ei: f64,
        lambda: f64,
        x: &Reading,
        total: f64,
    ) -> (f64, f64) {
        let inv = 1.0 / total;
        for (sum, v) in self.responsibility.iter_mut().zip(x.e) {
            *sum += v * inv;
        }
        let (hit, short) = (x.e[0] * inv, x.e[1] * inv);
        self.hit_squares += hit * (zi - ei) * (zi - ei);
        if x.tail > 0.0 {
            self.hit_log_mass += hit * (-x.tail).ln_1p();
        }
        self.short_z += short * zi;
        if short > 0.0 && lambda * ei < 40.0 {
            // z* / (e^x - 1) and z*^2 e^x / (e^x - 1)^2 at x = lambda z*.
            let m = x.short_m1;
            self.short_score.0 += short * ei * (1.0 + m) / -m;
            self.short_score.1 += short * ei * ei * (1.0 + m) / (m * m);
        }
        (hit, short)
    }
}

/// The E-step: responsibilities of hit and short per reading (into `hit`, `short`) and the sums.
/// In linear space; a reading whose mixture density is not a normal float (far from z* with no
/// random or max part) is redone in log space.
fn expectation(
    p: &BeamParams,
    z: &[f64],
    z_exp: &[f64],
    hit: &mut [f64],
    short: &mut [f64],
) -> Stats {
    let terms = Terms::new(p);
    let stop = Interrupt::current();
    z.par_chunks(CHUNK)
        .zip(z_exp.par_chunks(CHUNK))
        .zip(hit.par_chunks_mut(CHUNK).zip(short.par_chunks_mut(CHUNK)))
        .map(|((z, z_exp), (hit, short))| {
            let mut s = Stats::default();
            if stop.check().is_err() {
                // Interrupted: the rest is skipped, and `fit` returns at its next check.
                return s;
            }
            let mut product = LogProduct::new();
            for i in 0..z.len() {
                let (zi, ei) = (z[i], z_exp[i]);
                let mut x = terms.reading(zi, ei);
                let mut total: f64 = x.e.iter().sum();
                if total.is_normal() {
                    product.mul(total);
                } else {
                    // Underflow: the log-space densities, scaled by their largest term.
                    let t = p.weighted_log_components(zi, ei);
                    let m = max_term(&t);
                    x.e = t.map(|v| (v - m).exp());
                    total = x.e.iter().sum();
                    s.log_likelihood += m + total.ln();
                }
                (hit[i], short[i]) = s.add_reading(zi, ei, terms.lambda, &x, total);
            }
            s.log_likelihood += product.ln();
            s
        })
        // Chunk sums added in order (a rayon reduce associates as the work was split, so its
        // last bits change from run to run): the same fit at any thread count.
        .collect::<Vec<_>>()
        .into_iter()
        .fold(Stats::default(), Stats::add)
}

/// Sum of the pairs `f(a_i, b_i)` (None: left out) by fixed chunks added in order: the same
/// bits at any thread count.
fn pair_sum(a: &[f64], b: &[f64], f: impl Fn(f64, f64) -> Option<(f64, f64)> + Sync) -> (f64, f64) {
    let add = |s: (f64, f64), v: (f64, f64)| (s.0 + v.0, s.1 + v.1);
    a.par_chunks(CHUNK)
        .zip(b.par_chunks(CHUNK))
        .map(|(a, b)| {
            a.iter()
                .zip(b)
                .filter_map(|(&x, &y)| f(x, y))
                .fold((0.0, 0.0), add)
        })
        .collect::<Vec<_>>()
        .into_iter()
        .fold((0.0, 0.0), add)
}

/// Expected complete-data log-likelihood of the hit part at `sigma`, up to a constant;
/// `log_mass_sum` is sum e_hit log(mass) at that sigma.
fn sigma_q(sigma: f64, stats: &Stats, log_mass_sum: f64) -> f64 {
    -0.5 * stats.hit_squares / (sigma * sigma) - stats.responsibility[0] * sigma.ln() - log_mass_sum
}

/// Over the readings near an end (elsewhere the mass is 1 and its derivative 0): the sum of
/// e_hit log(mass) and the sum T of e_hit sigma (d mass / d sigma) / mass, at `sigma`.
fn hit_mass_sums(sigma: f64, hit: &[f64], z_exp: &[f64], r: f64) -> (f64, f64) {
    let pdf = |x: f64| (-0.5 * x * x).exp() / (2.0 * std::f64::consts::PI).sqrt();
    pair_sum(hit, z_exp, |h, e| {
        if !(h > 0.0 && (e <= FAR * sigma || r - e <= FAR * sigma)) {
            return None;
        }
        let (a, b) = (e / sigma, (r - e) / sigma);
        let mass = 1.0 - tails(e, sigma, r);
        Some((h * mass.ln(), -h * (pdf(a) * a + pdf(b) * b) / mass))
    })
}

/// The M-step of sigma_hit for the Gaussian truncated to [0, max_range]: the stationary point
/// of the expected log-likelihood, sigma^2 = S / (n + T(sigma)) with S = sum e_hit (z - z*)^2,
/// n = sum e_hit (Table 6.2's closed form is T = 0, the untruncated Gaussian), by fixed-point
/// iteration from the closed form; kept only if it does not lower the expected log-likelihood.
fn sigma_step(p: &BeamParams, stats: &Stats, hit: &[f64], z_exp: &[f64]) -> f64 {
    let (n, squares, r) = (stats.responsibility[0], stats.hit_squares, p.max_range);
    let mut sigma = (squares / n).sqrt();
    if sigma.is_nan() || sigma <= 0.0 {
        return p.sigma_hit;
    }
    // Secant steps on h(sigma) = sqrt(S / (n + T(sigma))) - sigma, the first a plain
    // fixed-point step: superlinear, three or four passes over the readings near the ends.
    let h = |sigma: f64, t: f64| {
        let d = n + t;
        if d > 0.0 {
            (squares / d).sqrt() - sigma
        } else {
            f64::NAN
        }
    };
    let mut sums = hit_mass_sums(sigma, hit, z_exp, r);
    let mut value = h(sigma, sums.1);
    let mut previous: Option<(f64, f64)> = None;
    for _ in 0..12 {
        if !value.is_finite() || value.abs() <= 1e-9 * sigma {
            break;
        }
        let step = match previous {
            Some((s0, v0)) if v0 != value => -value * (sigma - s0) / (value - v0),
            _ => value,
        };
        previous = Some((sigma, value));
        sigma = (sigma + step).max(0.5 * sigma);
        sums = hit_mass_sums(sigma, hit, z_exp, r);
        value = h(sigma, sums.1);
    }
    if sigma_q(sigma, stats, sums.0) >= sigma_q(p.sigma_hit, stats, stats.hit_log_mass) {
        sigma
    } else {
        p.sigma_hit
    }
}

/// The lambda score g and its derivative g' at `l`, in one pass over the readings.
fn lambda_score(short: &[f64], z_exp: &[f64], total: f64, short_z: f64, l: f64) -> (f64, f64) {
    let (a, b) = pair_sum(short, z_exp, |r, e| {
        if !(r > 0.0 && e > 0.0 && l * e < 40.0) {
            return None;
        }
        let x = l * e;
        let m = if x > 1e-3 { x.exp() - 1.0 } else { x.exp_m1() };
        Some((r * e / m, r * e * e * (m + 1.0) / (m * m)))
    });
    (total / l - short_z - a, -total / (l * l) + b)
}

/// The exact M-step of lambda_short: the root of g (decreasing: the log-likelihood is concave)
/// by Newton's method from `start`, kept inside a bracket that shrinks with every evaluation
/// (bisection in log lambda where Newton would leave it); an end of [`LAMBDA_RANGE`] when the
/// root lies beyond it. The ends are evaluated only when the iteration heads for them: from a
/// warm start (the previous EM iteration's lambda) the root takes two or three passes.
fn lambda_root(
    short: &[f64],
    z_exp: &[f64],
    total: f64,
    short_z: f64,
    start: (f64, Option<(f64, f64)>),
) -> f64 {
    let score = |l: f64| lambda_score(short, z_exp, total, short_z, l);
    let (floor, ceiling) = LAMBDA_RANGE;
    // The bracket [lo, hi] holds the root once both ends are known to have the right sign.
    let (mut lo, mut hi) = (floor, ceiling);
    let (mut lo_known, mut hi_known) = (false, false);
    // The first score, at the start, may come with the E-step's sums.
    let (l0, sums) = start;
    let mut l = l0.clamp(floor, ceiling);
    let mut first = sums
        .filter(|_| l == l0)
        .map(|(a, b)| (total / l - short_z - a, -total / (l * l) + b));
    for _ in 0..200 {
        let (g, dg) = first.take().unwrap_or_else(|| score(l));
        if g > 0.0 {
            (lo, lo_known) = (l, true);
        } else {
            (hi, hi_known) = (l, true);
        }
        let newton = l - g / dg;
        let next = if dg < 0.0 && newton > lo && newton < hi {
            newton
        } else if !hi_known {
            // The root lies above l: check the ceiling before bisecting towards it.
            if score(ceiling).0 >= 0.0 {
                return ceiling;
            }
            hi_known = true;
            (lo * hi).sqrt()
        } else if !lo_known {
            if score(floor).0 <= 0.0 {
                return floor;
            }
            lo_known = true;
            (lo * hi).sqrt()
        } else {
            (lo * hi).sqrt()
        };
        // Newton converges quadratically: a step of 1e-8 leaves an error near 1e-16.
        if (next - l).abs() <= 1e-8 * l || hi - lo <= 1e-12 * hi {
            return next.clamp(floor, ceiling);
        }
        l = next;
    }
    l
}

/// One E-step's outcome: the parameters it was taken at, its sums and the per-reading hit and
/// short responsibilities the M-step needs.
struct Expected {
    params: BeamParams,
    stats: Stats,
    hit: Vec<f64>,
    short: Vec<f64>,
}

impl Expected {
    fn new(len: usize, params: BeamParams) -> Self {
        Expected {
            params,
            stats: Stats::default(),
            hit: vec![0.0; len],
            short: vec![0.0; len],
        }
    }

    /// The E-step at `params`, into this buffer.
    fn at(&mut self, params: BeamParams, z: &[f64], z_exp: &[f64]) {
        self.params = params;
        self.stats = expectation(&params, z, z_exp, &mut self.hit, &mut self.short);
    }

    /// The M-step from this E-step: the EM update of its parameters.
    fn update(&self, z_exp: &[f64]) -> BeamParams {
        let n = self.hit.len() as f64;
        maximisation(&self.params, &self.stats, &self.hit, &self.short, z_exp, n)
    }

    fn log_likelihood(&self) -> f64 {
        self.stats.log_likelihood
    }
}

/// The parameters as a vector for extrapolation: the weights, log sigma, log lambda.
fn to_vector(p: &BeamParams) -> [f64; 6] {
    [
        p.z_hit,
        p.z_short,
        p.z_max,
        p.z_rand,
        p.sigma_hit.ln(),
        p.lambda_short.ln(),
    ]
}

/// SQUAREM's extrapolation (Varadhan & Roland 2008, scheme S3) from three successive EM
/// iterates, or None when it gives no valid parameters (all weights clipped to 0).
fn extrapolate(p0: &BeamParams, p1: &BeamParams, p2: &BeamParams) -> Option<BeamParams> {
    let (x0, x1, x2) = (to_vector(p0), to_vector(p1), to_vector(p2));
    let r: [f64; 6] = std::array::from_fn(|k| x1[k] - x0[k]);
    let v: [f64; 6] = std::array::from_fn(|k| x2[k] - 2.0 * x1[k] + x0[k]);
    let norm = |a: &[f64; 6]| a.iter().map(|x| x * x).sum::<f64>().sqrt();
    if norm(&v) == 0.0 {
        return None;
    }
    // alpha = -1 is the plain second EM iterate; only steps beyond it are worth the check.
    let alpha = (-norm(&r) / norm(&v)).min(-1.0);
    let x: [f64; 6] = std::array::from_fn(|k| x0[k] - 2.0 * alpha * r[k] + alpha * alpha * v[k]);
    let w: [f64; 4] = std::array::from_fn(|k| x[k].max(0.0));
    let sum: f64 = w.iter().sum();
    let mut p = *p0;
    [p.z_hit, p.z_short, p.z_max, p.z_rand] = w.map(|v| v / sum);
    p.sigma_hit = x[4].exp();
    p.lambda_short = x[5].exp().clamp(LAMBDA_RANGE.0, LAMBDA_RANGE.1);
    p.validate().ok().map(|_| p)
}

/// EM fit of the beam model to readings `z` (valid, clipped to max_range) with expected ranges
/// `z_exp` (in [0, max_range]), from `start`; stops when the mean log-likelihood per reading
/// changes by less than `tolerance` from one iteration to the next, or after `max_iterations`.
///
/// With `accelerate`, an iteration is a SQUAREM cycle (Varadhan & Roland 2008): two EM steps,
/// an extrapolation along them and one more EM step from there, kept only if its
/// log-likelihood is at least that of the first plain step (else the second plain step is
/// taken), so the trace still never decreases; same fixed point as plain EM, in a fraction of
/// the steps (a deviation from [PR] for speed only).
pub fn fit(
    z: &[f64],
    z_exp: &[f64],
    start: BeamParams,
    max_iterations: usize,
    tolerance: f64,
    accelerate: bool,
) -> Result<EmFit> {
    check_inputs(z, z_exp, &start)?;
    let n = z.len() as f64;
    let mut current = Expected::new(z.len(), start);
    current.at(start, z, z_exp);
    let (mut one, mut two) = (Expected::new(z.len(), start), Expected::new(z.len(), start));
    let mut trace = vec![current.log_likelihood() / n];
    let mut converged = false;
    let mut iterations = 0;
    let stop = Interrupt::current();
    while iterations < max_iterations && !converged {
        stop.check()?;
        iterations += 1;
        one.at(current.update(z_exp), z, z_exp);
        if accelerate {
            let base = current.params;
            let second = one.update(z_exp);
            let candidate = extrapolate(&base, &one.params, &second);
            if let Some(p) = candidate {
                // `two` takes the extrapolated point's E-step, `current` the EM step from it.
                two.at(p, z, z_exp);
                current.at(two.update(z_exp), z, z_exp);
            }
            // Kept if no worse than the first plain step (so the trace never decreases), else
            // the second plain step. A NaN (a wild extrapolation) is rejected too.
            let worse = current.log_likelihood() < one.log_likelihood();
            if candidate.is_none() || worse || current.log_likelihood().is_nan() {
                current.at(second, z, z_exp);
            }
        } else {
            std::mem::swap(&mut current, &mut one);
        }
        trace.push(current.log_likelihood() / n);
        converged = (trace[trace.len() - 1] - trace[trace.len() - 2]).abs() < tolerance;
    }
    stop.check()?;
    Ok(EmFit {
        params: current.params,
        iterations,
        converged,
        trace,
    })
}

fn check_inputs(z: &[f64], z_exp: &[f64], start: &BeamParams) -> Result<()> {
    start.validate()?;
    check_len("z_exp", z_exp, z.len())?;
    if z.is_empty() {
        return Err(Error::invalid("z", "no readings to fit"));
    }
    let r = start.max_range;
    if let Some(bad) = z.iter().position(|&v| !(0.0..=r).contains(&v)) {
        return Err(Error::invalid(
            "z",
            format!("reading {bad} is {}; expected 0 <= z <= max_range", z[bad]),
        ));
    }
    if let Some(bad) = z_exp.iter().position(|&v| !(0.0..=r).contains(&v)) {
        return Err(Error::invalid(
            "z_exp",
            format!(
                "entry {bad} is {}; expected 0 <= z* <= max_range",
                z_exp[bad]
            ),
        ));
    }
    Ok(())
}

/// The M-step: weights from the responsibilities, sigma by the checked closed form, lambda by
/// the exact root.
fn maximisation(
    p: &BeamParams,
    stats: &Stats,
    hit: &[f64],
    short: &[f64],
    z_exp: &[f64],
    n: f64,
) -> BeamParams {
    let mut next = *p;
    let w = stats.responsibility.map(|v| v / n);
    let sum: f64 = w.iter().sum();
    [next.z_hit, next.z_short, next.z_max, next.z_rand] = w.map(|v| v / sum);
    if stats.responsibility[0] > 0.0 {
        next.sigma_hit = sigma_step(p, stats, hit, z_exp);
    }
    let n_short = stats.responsibility[1];
    if n_short > 0.0 {
        let start = (p.lambda_short, Some(stats.short_score));
        next.lambda_short = lambda_root(short, z_exp, n_short, stats.short_z, start);
    }
    next
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lambda_root_solves_the_score_equation() {
        // Readings all short with weight 1: the root of the truncated exponential's score.
        let z_exp = vec![2.0; 400];
        let z: Vec<f64> = (0..400)
            .map(|i| 2.0 * (i as f64 + 0.5) / 400.0 * 0.6)
            .collect();
        let short = vec![1.0; 400];
        let total = 400.0;
        let short_z: f64 = z.iter().sum();
        let l = lambda_root(&short, &z_exp, total, short_z, (1.0, None));
        let g = total / l - short_z - z_exp.iter().map(|e| e / (l * e).exp_m1()).sum::<f64>();
        assert!(g.abs() < 1e-6 * total, "g({l}) = {g}");
        // Uniform readings on [0, z*]: the likelihood grows as lambda -> 0, the bracket's floor.
        let uniform: Vec<f64> = (0..400).map(|i| 2.0 * (i as f64 + 0.5) / 400.0).collect();
        let sum: f64 = uniform.iter().sum();
        assert_eq!(
            lambda_root(&short, &z_exp, total, sum * 1.01, (1.0, None)),
            LAMBDA_RANGE.0
        );
    }
}
