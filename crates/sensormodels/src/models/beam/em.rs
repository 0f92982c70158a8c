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
//! sigma_hit's update is the stationary point of the expected complete-data log-likelihood of
//! the Gaussian truncated to [0, max_range] (Table 6.2's closed form, which ignores the
//! truncation, is its first step); it is kept only when it does not lower that
//! likelihood (otherwise sigma stays), so no iteration decreases the log-likelihood
//! (generalised EM). With the range law (a start whose sigma_hit_slope is > 0: sigma =
//! sigma_hit + sigma_hit_slope z*, a deviation from [PR] eq. 6.4) both are learned by
//! Fisher scoring on the same expected log-likelihood ([`law_step`]); a start without a slope
//! learns the constant sigma_hit of [PR].
//!
//! Written for speed (1e6 readings in well under a second): the E-step skips the truncation
//! normalisers where they are 1 to double precision (z* more than 8.5 sigma from both ends; the
//! Gaussian's mass beyond 8.5 sigma is below 1e-16) and causes without support.
//!
//! Every sum the EM takes adds across readings: the E-step's ([`Stats`]) and the M-step's passes
//! (sigma's truncation sums, lambda's score) at an E-step's responsibilities. [`fit_with`] asks a
//! [`Sums`] source for them, so one EM serves readings in memory ([`Readings`], [`fit`]) and
//! readings spread over many machines (the Python binding's source: `sensormodels.fleet`).

use std::borrow::Cow;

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

/// Sums of one E-step over a block of readings, the sufficient statistics of the M-step's
/// closed forms; the blocks' are added as [`Totals`].
#[derive(Debug, Clone, Copy, Default, PartialEq)]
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
    const LEN: usize = 10;

    /// The sums in [`Totals`]' order.
    fn to_array(self) -> [f64; Stats::LEN] {
        let [a, b, c, d] = self.responsibility;
        let (s0, s1) = self.short_score;
        [
            self.log_likelihood,
            a,
            b,
            c,
            d,
            self.hit_squares,
            self.hit_log_mass,
            self.short_z,
            s0,
            s1,
        ]
    }

    fn from_array(v: [f64; Stats::LEN]) -> Stats {
        Stats {
            log_likelihood: v[0],
            responsibility: [v[1], v[2], v[3], v[4]],
            hit_squares: v[5],
            hit_log_mass: v[6],
            short_z: v[7],
            short_score: (v[8], v[9]),
        }
    }
}

/// A sum kept as an unevaluated pair hi + lo, added by Knuth's TwoSum (error-free): sums of
/// blocks of readings added in any grouping give the same `hi` but in the rarest ties (their
/// difference is below 1e-32 of the sum), so a fit does not depend on how its readings are
/// split among workers, as long as each log is cut at multiples of [`BLOCK`]. Written here:
/// two lines of arithmetic, not worth a dependency.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Sum2 {
    hi: f64,
    lo: f64,
}

impl Sum2 {
    /// The sum of one number.
    pub fn of(x: f64) -> Sum2 {
        Sum2 { hi: x, lo: 0.0 }
    }

    /// The sum of both.
    #[allow(clippy::should_implement_trait)]
    pub fn add(self, o: Sum2) -> Sum2 {
        let s = self.hi + o.hi;
        let v = s - self.hi;
        let e = (self.hi - (s - v)) + (o.hi - v) + self.lo + o.lo;
        let hi = s + e;
        Sum2 {
            hi,
            lo: e - (hi - s),
        }
    }

    /// The sum times `w` (exact for w = 1).
    pub fn scaled(self, w: f64) -> Sum2 {
        if w == 1.0 {
            return self;
        }
        Sum2::of(self.hi * w).add(Sum2::of(self.lo * w))
    }

    /// The sum, rounded.
    pub fn value(self) -> f64 {
        self.hi
    }

    /// The pair (hi, lo), for sending; [`Sum2::from_parts`] takes it back.
    pub fn parts(self) -> (f64, f64) {
        (self.hi, self.lo)
    }

    /// The sum of [`Sum2::parts`].
    pub fn from_parts(hi: f64, lo: f64) -> Sum2 {
        Sum2 { hi, lo }
    }
}

/// Readings summed alone before their sums are added as [`Sum2`]: a log cut into chunks of
/// whole blocks sums to the same as the log in one piece.
pub const BLOCK: usize = CHUNK;

/// The sums of one M-step pass.
pub type PassSum<const N: usize> = [Sum2; N];

/// Two sums of one M-step pass ([`hit_mass_sums`], [`lambda_sums`]).
pub type PairSum = PassSum<2>;

/// The six sums of a pass of the sigma law's step ([`hit_law_sums`]).
pub type LawSum = PassSum<6>;

/// A pass's sums times `w`.
fn scale_sums<const N: usize>(a: PassSum<N>, w: f64) -> PassSum<N> {
    a.map(|s| s.scaled(w))
}

/// The sums of two sets of readings.
pub fn add_sums<const N: usize>(a: PassSum<N>, b: PassSum<N>) -> PassSum<N> {
    std::array::from_fn(|k| a[k].add(b[k]))
}

fn values(s: PairSum) -> (f64, f64) {
    (s[0].value(), s[1].value())
}

/// The E-step's sums over any set of readings: its blocks' [`Stats`] added as [`Sum2`].
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Totals([Sum2; Stats::LEN]);

impl Totals {
    /// The number of values of [`Totals::to_array`].
    pub const LEN: usize = 2 * Stats::LEN;

    fn of(block: &Stats) -> Totals {
        Totals(block.to_array().map(Sum2::of))
    }

    /// The sums of two sets of readings.
    #[allow(clippy::should_implement_trait)]
    pub fn add(self, o: Totals) -> Totals {
        Totals(std::array::from_fn(|k| self.0[k].add(o.0[k])))
    }

    /// The sums times `w` (a pooled log's weight).
    pub fn scaled(self, w: f64) -> Totals {
        Totals(self.0.map(|s| s.scaled(w)))
    }

    fn stats(&self) -> Stats {
        Stats::from_array(self.0.map(Sum2::value))
    }

    /// The sum of the log-likelihoods.
    pub fn log_likelihood(&self) -> f64 {
        self.0[0].value()
    }

    /// The sums of the responsibilities of hit, short, max and rand.
    pub fn responsibilities(&self) -> [f64; 4] {
        std::array::from_fn(|k| self.0[1 + k].value())
    }

    /// The sums as numbers, each (hi, lo): log-likelihood, the four responsibilities, hit
    /// squares, hit log mass, short z, the lambda score's two sums.
    pub fn to_array(self) -> [f64; Totals::LEN] {
        std::array::from_fn(|k| {
            let (hi, lo) = self.0[k / 2].parts();
            if k % 2 == 0 {
                hi
            } else {
                lo
            }
        })
    }

    /// The sums of [`Totals::to_array`]'s numbers.
    pub fn from_array(v: [f64; Totals::LEN]) -> Totals {
        Totals(std::array::from_fn(|k| {
            Sum2::from_parts(v[2 * k], v[2 * k + 1])
        }))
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
    slope: f64,
    lambda: f64,
    /// z_hit / sqrt(2 pi): the hit density's scale times sigma.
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
            slope: p.sigma_hit_slope,
            lambda: p.lambda_short,
            hit_scale: p.z_hit / (2.0 * std::f64::consts::PI).sqrt(),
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
            let sigma = self.sigma + self.slope * ei;
            let inv_sigma = 1.0 / sigma;
            let u = (zi - ei) * inv_sigma;
            tail = tails(ei, sigma, self.r);
            // Beyond 38.6 sigma the Gaussian is below the smallest double.
            if u.abs() < 38.6 {
                e[0] = self.hit_scale * inv_sigma * (-0.5 * u * u).exp() / (1.0 - tail);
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
) -> Totals {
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
        // Block sums added as Sum2, in order (a rayon reduce associates as the work was split,
        // so its last bits change from run to run): the same fit at any thread count.
        .collect::<Vec<_>>()
        .iter()
        .fold(Totals::default(), |sum, block| sum.add(Totals::of(block)))
}

/// Sum over readings `0..n` of `f(i)` (None: left out) by blocks of [`CHUNK`] added as
/// [`Sum2`], in order: the same bits at any thread count and however a log is cut at whole
/// blocks.
fn block_sums<const N: usize>(
    n: usize,
    f: impl Fn(usize) -> Option<[f64; N]> + Sync,
) -> PassSum<N> {
    (0..n.div_ceil(CHUNK))
        .into_par_iter()
        .map(|b| {
            let each = (b * CHUNK..n.min((b + 1) * CHUNK)).filter_map(&f);
            each.fold([0.0; N], |s, v| std::array::from_fn(|k| s[k] + v[k]))
        })
        .collect::<Vec<_>>()
        .into_iter()
        .fold([Sum2::default(); N], |sum, v| {
            add_sums(sum, v.map(Sum2::of))
        })
}

/// Sum of the pairs `f(a_i, b_i)` (None: left out): [`block_sums`] of two slices.
fn pair_sum(a: &[f64], b: &[f64], f: impl Fn(f64, f64) -> Option<(f64, f64)> + Sync) -> PairSum {
    block_sums(a.len(), |i| f(a[i], b[i]).map(|(x, y)| [x, y]))
}

/// Expected complete-data log-likelihood of the hit part at `sigma`, up to a constant;
/// `log_mass_sum` is sum e_hit log(mass) at that sigma.
fn sigma_q(sigma: f64, stats: &Stats, log_mass_sum: f64) -> f64 {
    -0.5 * stats.hit_squares / (sigma * sigma) - stats.responsibility[0] * sigma.ln() - log_mass_sum
}

/// The standard normal density.
fn pdf(x: f64) -> f64 {
    (-0.5 * x * x).exp() / (2.0 * std::f64::consts::PI).sqrt()
}

/// Over the readings near an end (elsewhere the mass is 1 and its derivative 0): the sum of
/// e_hit log(mass) and the sum T of e_hit sigma (d mass / d sigma) / mass, at `sigma`.
fn hit_mass_sums(sigma: f64, hit: &[f64], z_exp: &[f64], r: f64) -> PairSum {
    pair_sum(hit, z_exp, |h, e| {
        if !(h > 0.0 && (e <= FAR * sigma || r - e <= FAR * sigma)) {
            return None;
        }
        let (a, b) = (e / sigma, (r - e) / sigma);
        let mass = 1.0 - tails(e, sigma, r);
        Some((h * mass.ln(), -h * (pdf(a) * a + pdf(b) * b) / mass))
    })
}

/// The sums of the sigma law's step at sigma_i = `sigma` + `slope` z*_i (see [`law_step`]):
/// the hit part's expected complete-data log-likelihood
/// Q = sum e_hit (-u^2 / 2 - ln sigma_i - ln mass_i) with u = (z - z*) / sigma_i (the Gaussian
/// truncated to [0, r]), its gradient in (sigma, slope), and its Fisher information there
/// (2 e_hit / sigma_i^2 times 1, z*, z*^2).
fn hit_law_sums(
    (sigma, slope): (f64, f64),
    hit: &[f64],
    (z, z_exp): (&[f64], &[f64]),
    r: f64,
) -> LawSum {
    block_sums(hit.len(), |i| {
        let (h, e) = (hit[i], z_exp[i]);
        if h.is_nan() || h <= 0.0 {
            return None;
        }
        let s = sigma + slope * e;
        let u = (z[i] - e) / s;
        let (mut q, mut g) = (h * (-0.5 * u * u - s.ln()), h * (u * u - 1.0) / s);
        if e <= FAR * s || r - e <= FAR * s {
            let (a, b) = (e / s, (r - e) / s);
            let mass = 1.0 - tails(e, s, r);
            q -= h * mass.ln();
            g += h * (pdf(a) * a + pdf(b) * b) / (s * mass);
        }
        let f = 2.0 * h / (s * s);
        Some([q, g, g * e, f, f * e, f * e * e])
    })
}

/// The lambda score's sums at `l`, in one pass over the readings: sum e_short z* / (e^x - 1)
/// and sum e_short z*^2 e^x / (e^x - 1)^2 at x = l z* (see [`lambda_root`]).
fn lambda_sums(short: &[f64], z_exp: &[f64], l: f64) -> PairSum {
    pair_sum(short, z_exp, |r, e| {
        if !(r > 0.0 && e > 0.0 && l * e < 40.0) {
            return None;
        }
        let x = l * e;
        let m = if x > 1e-3 { x.exp() - 1.0 } else { x.exp_m1() };
        Some((r * e / m, r * e * e * (m + 1.0) / (m * m)))
    })
}

/// Where the readings are: the sums an EM iteration needs, over readings held in one slice
/// ([`Readings`]) or spread over many machines (the Python binding's source, which adds the
/// sums of chunks on Dask workers). Every sum adds across readings, so the EM below is the same
/// for both: the E-step's [`Stats`], and the M-step's passes (sigma's and lambda's) at the
/// responsibilities of an E-step, named by the parameters it was taken at.
pub trait Sums {
    /// The error of a source (a core error, or a remote one).
    type Error: From<Error>;
    /// The number of readings.
    fn readings(&self) -> usize;
    /// The readings' total weight, which the weights and the trace are per (their number,
    /// unless the source weighs them).
    fn weight(&self) -> f64 {
        self.readings() as f64
    }
    /// The E-step's sums at `p`.
    fn expectation(&mut self, p: &BeamParams) -> std::result::Result<Totals, Self::Error>;
    /// [`hit_mass_sums`] at `sigma`, the responsibilities those of the E-step at `at`.
    fn hit_mass(
        &mut self,
        at: &BeamParams,
        sigma: f64,
    ) -> std::result::Result<PairSum, Self::Error>;
    /// [`lambda_sums`] at `l`, the responsibilities those of the E-step at `at`.
    fn lambda(&mut self, at: &BeamParams, l: f64) -> std::result::Result<PairSum, Self::Error>;
    /// [`hit_law_sums`] at (`sigma`, `slope`), the responsibilities those of the E-step at
    /// `at`.
    fn hit_law(
        &mut self,
        at: &BeamParams,
        law: (f64, f64),
    ) -> std::result::Result<LawSum, Self::Error>;
}

/// Readings and their expected ranges in memory (borrowed, or owned where they outlive a call:
/// a chunk on a worker), with the hit and short responsibilities of the last E-step kept for
/// the M-step's passes (an M-step at other parameters redoes it).
pub struct Readings<'a> {
    z: Cow<'a, [f64]>,
    z_exp: Cow<'a, [f64]>,
    max_range: f64,
    at: Option<BeamParams>,
    totals: Totals,
    hit: Vec<f64>,
    short: Vec<f64>,
}

impl<'a> Readings<'a> {
    /// Readings `z` (valid, clipped to `max_range`) with expected ranges `z_exp` in
    /// [0, max_range].
    pub fn new(
        z: impl Into<Cow<'a, [f64]>>,
        z_exp: impl Into<Cow<'a, [f64]>>,
        max_range: f64,
    ) -> Result<Self> {
        let (z, z_exp) = (z.into(), z_exp.into());
        check_readings(&z, &z_exp, max_range)?;
        let len = z.len();
        Ok(Readings {
            z,
            z_exp,
            max_range,
            at: None,
            totals: Totals::default(),
            hit: vec![0.0; len],
            short: vec![0.0; len],
        })
    }

    /// The readings and their expected ranges.
    pub fn data(&self) -> (&[f64], &[f64]) {
        (&self.z, &self.z_exp)
    }

    /// The max range the readings are clipped to.
    pub fn max_range(&self) -> f64 {
        self.max_range
    }

    /// The responsibilities at `p` (at these readings' max range: a pooled fit shares the
    /// other parameters among lasers of different ranges), from the last E-step if it was
    /// taken there; the parameters used.
    fn at(&mut self, p: &BeamParams) -> Result<BeamParams> {
        let p = BeamParams {
            max_range: self.max_range,
            ..*p
        };
        if self.at != Some(p) {
            p.validate()?;
            self.totals = expectation(&p, &self.z, &self.z_exp, &mut self.hit, &mut self.short);
            self.at = Some(p);
        }
        Interrupt::current().check()?;
        Ok(p)
    }
}

impl Sums for Readings<'_> {
    type Error = Error;

    fn readings(&self) -> usize {
        self.z.len()
    }

    fn expectation(&mut self, p: &BeamParams) -> Result<Totals> {
        self.at(p)?;
        Ok(self.totals)
    }

    fn hit_mass(&mut self, at: &BeamParams, sigma: f64) -> Result<PairSum> {
        let at = self.at(at)?;
        Ok(hit_mass_sums(sigma, &self.hit, &self.z_exp, at.max_range))
    }

    fn lambda(&mut self, at: &BeamParams, l: f64) -> Result<PairSum> {
        self.at(at)?;
        Ok(lambda_sums(&self.short, &self.z_exp, l))
    }

    fn hit_law(&mut self, at: &BeamParams, law: (f64, f64)) -> Result<LawSum> {
        let at = self.at(at)?;
        let data = (&self.z[..], &self.z_exp[..]);
        Ok(hit_law_sums(law, &self.hit, data, at.max_range))
    }
}

/// Readings of several logs fitted as one (a pooled fit): each log's sums added, in order, each
/// log at its own laser's max range and with a weight (1: every reading counts alike; 1 / its
/// readings: every log counts alike, however long).
pub struct Pooled<'a> {
    logs: Vec<Readings<'a>>,
    weights: Vec<f64>,
}

impl<'a> Pooled<'a> {
    /// The logs, every reading weighted alike.
    pub fn new(logs: Vec<Readings<'a>>) -> Self {
        let weights = vec![1.0; logs.len()];
        Pooled { logs, weights }
    }

    /// The logs, each log's readings weighted by its weight (finite, > 0).
    pub fn weighted(logs: Vec<Readings<'a>>, weights: Vec<f64>) -> Result<Self> {
        check_len("weights", &weights, logs.len())?;
        if let Some(bad) = weights.iter().position(|w| !(w.is_finite() && *w > 0.0)) {
            let text = format!(
                "weight {bad} is {}; expected a finite number > 0",
                weights[bad]
            );
            return Err(Error::invalid("weights", text));
        }
        Ok(Pooled { logs, weights })
    }

    /// Each log's sums of `f`, weighted, added in order.
    fn sum<T>(
        &mut self,
        zero: T,
        add: impl Fn(T, T) -> T,
        scale: impl Fn(T, f64) -> T,
        mut f: impl FnMut(&mut Readings<'a>) -> Result<T>,
    ) -> Result<T> {
        let mut total = zero;
        for (log, &w) in self.logs.iter_mut().zip(&self.weights) {
            total = add(total, scale(f(log)?, w));
        }
        Ok(total)
    }
}

impl Sums for Pooled<'_> {
    type Error = Error;

    fn readings(&self) -> usize {
        self.logs.iter().map(|r| r.readings()).sum()
    }

    fn weight(&self) -> f64 {
        let each = self.logs.iter().zip(&self.weights);
        each.map(|(r, w)| r.readings() as f64 * w).sum()
    }

    fn expectation(&mut self, p: &BeamParams) -> Result<Totals> {
        self.sum(Totals::default(), Totals::add, Totals::scaled, |log| {
            log.expectation(p)
        })
    }

    fn hit_mass(&mut self, at: &BeamParams, sigma: f64) -> Result<PairSum> {
        self.sum(PairSum::default(), add_sums, scale_sums, |log| {
            log.hit_mass(at, sigma)
        })
    }

    fn lambda(&mut self, at: &BeamParams, l: f64) -> Result<PairSum> {
        self.sum(PairSum::default(), add_sums, scale_sums, |log| {
            log.lambda(at, l)
        })
    }

    fn hit_law(&mut self, at: &BeamParams, law: (f64, f64)) -> Result<LawSum> {
        self.sum(LawSum::default(), add_sums, scale_sums, |log| {
            log.hit_law(at, law)
        })
    }
}

/// The M-step of sigma_hit for the Gaussian truncated to [0, max_range]: the stationary point
/// of the expected log-likelihood, sigma^2 = S / (n + T(sigma)) with S = sum e_hit (z - z*)^2,
/// n = sum e_hit (Table 6.2's closed form is T = 0, the untruncated Gaussian), by fixed-point
/// iteration from the closed form; kept only if it does not lower the expected log-likelihood.
fn sigma_step<S: Sums>(
    p: &BeamParams,
    stats: &Stats,
    source: &mut S,
) -> std::result::Result<f64, S::Error> {
    let (n, squares) = (stats.responsibility[0], stats.hit_squares);
    let mut sigma = (squares / n).sqrt();
    if sigma.is_nan() || sigma <= 0.0 {
        return Ok(p.sigma_hit);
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
    let mut sums = values(source.hit_mass(p, sigma)?);
    let mut value = h(sigma, sums.1);
    let mut previous: Option<(f64, f64)> = None;
    for _ in 0..12 {
        if !value.is_finite() || value.abs() <= 1e-15 * sigma {
            break;
        }
        let step = match previous {
            Some((s0, v0)) if v0 != value => -value * (sigma - s0) / (value - v0),
            _ => value,
        };
        previous = Some((sigma, value));
        sigma = (sigma + step).max(0.5 * sigma);
        sums = values(source.hit_mass(p, sigma)?);
        value = h(sigma, sums.1);
    }
    let keep = sigma_q(sigma, stats, sums.0) >= sigma_q(p.sigma_hit, stats, stats.hit_log_mass);
    Ok(if keep { sigma } else { p.sigma_hit })
}

/// Floor of a learned sigma_hit_slope: a slope the data push to 0 stays free (a slope of 0 is
/// the constant law, which [`maximisation`] keeps constant).
pub const SLOPE_FLOOR: f64 = 1e-9;

/// The M-step of the sigma law sigma_i = sigma_hit + sigma_hit_slope z*_i: Q of
/// [`hit_law_sums`] maximised over both by Fisher scoring from the current law (the Gaussian's
/// expected information in place of the Hessian: positive definite wherever the z* differ),
/// each step halved until Q does not decrease, sigma_hit kept above half its value and the
/// slope above [`SLOPE_FLOOR`]. From a warm start (the last EM iteration's law) two to four
/// passes over the readings.
fn law_step<S: Sums>(p: &BeamParams, source: &mut S) -> std::result::Result<(f64, f64), S::Error> {
    let mut law = (p.sigma_hit, p.sigma_hit_slope);
    let mut sums = source.hit_law(p, law)?.map(Sum2::value);
    for _ in 0..30 {
        let [_, g0, g1, f00, f01, f11] = sums;
        let det = f00 * f11 - f01 * f01;
        let step = if det > 0.0 {
            ((f11 * g0 - f01 * g1) / det, (f00 * g1 - f01 * g0) / det)
        } else {
            (g0 / f00, 0.0)
        };
        let mut t = 1.0;
        let accepted = loop {
            let next = (
                (law.0 + t * step.0).max(0.5 * law.0),
                (law.1 + t * step.1).max(SLOPE_FLOOR),
            );
            let at = source.hit_law(p, next)?.map(Sum2::value);
            if at[0] >= sums[0] {
                break Some((next, at));
            }
            t *= 0.5;
            if t < 1e-3 {
                break None;
            }
        };
        let Some((next, at)) = accepted else { break };
        let small = (next.0 - law.0).abs() <= 1e-12 * law.0
            && (next.1 - law.1).abs() <= 1e-12 * law.1.max(1e-6);
        (law, sums) = (next, at);
        if small || !step.0.is_finite() {
            break;
        }
    }
    Ok(law)
}

/// The lambda score g and its derivative g' at `l` from [`lambda_sums`]' `(a, b)`, for
/// `total` = sum e_short and `short_z` = sum e_short z.
fn lambda_score(total: f64, short_z: f64, l: f64, (a, b): (f64, f64)) -> (f64, f64) {
    (total / l - short_z - a, -total / (l * l) + b)
}

/// The exact M-step of lambda_short: the root of g (decreasing: the log-likelihood is concave)
/// by Newton's method from `start`, kept inside a bracket that shrinks with every evaluation
/// (bisection in log lambda where Newton would leave it); an end of [`LAMBDA_RANGE`] when the
/// root lies beyond it. The ends are evaluated only when the iteration heads for them: from a
/// warm start (the previous EM iteration's lambda) the root takes two or three passes.
/// `sums(l)` is [`lambda_sums`] at `l`; the start's may come with the E-step's.
fn lambda_root<E>(
    total: f64,
    short_z: f64,
    start: (f64, Option<(f64, f64)>),
    mut sums: impl FnMut(f64) -> std::result::Result<PairSum, E>,
) -> std::result::Result<f64, E> {
    let mut score = |l: f64| sums(l).map(|s| lambda_score(total, short_z, l, values(s)));
    let (floor, ceiling) = LAMBDA_RANGE;
    // The bracket [lo, hi] holds the root once both ends are known to have the right sign.
    let (mut lo, mut hi) = (floor, ceiling);
    let (mut lo_known, mut hi_known) = (false, false);
    let (l0, first_sums) = start;
    let mut l = l0.clamp(floor, ceiling);
    let mut first = first_sums
        .filter(|_| l == l0)
        .map(|s| lambda_score(total, short_z, l, s));
    for _ in 0..200 {
        let (g, dg) = match first.take() {
            Some(v) => v,
            None => score(l)?,
        };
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
            if score(ceiling)?.0 >= 0.0 {
                return Ok(ceiling);
            }
            hi_known = true;
            (lo * hi).sqrt()
        } else if !lo_known {
            if score(floor)?.0 <= 0.0 {
                return Ok(floor);
            }
            lo_known = true;
            (lo * hi).sqrt()
        } else {
            (lo * hi).sqrt()
        };
        // Newton converges quadratically: a step of 1e-8 leaves an error near 1e-16.
        if (next - l).abs() <= 1e-8 * l || hi - lo <= 1e-12 * hi {
            return Ok(next.clamp(floor, ceiling));
        }
        l = next;
    }
    Ok(l)
}

/// One E-step's outcome: the parameters it was taken at and its sums.
#[derive(Clone, Copy)]
struct Expected {
    params: BeamParams,
    stats: Stats,
}

impl Expected {
    /// The E-step at `params`.
    fn at<S: Sums>(params: BeamParams, source: &mut S) -> std::result::Result<Self, S::Error> {
        let stats = source.expectation(&params)?.stats();
        Ok(Expected { params, stats })
    }

    /// The M-step from this E-step: the EM update of its parameters.
    fn update<S: Sums>(&self, source: &mut S) -> std::result::Result<BeamParams, S::Error> {
        maximisation(&self.params, &self.stats, source)
    }

    fn log_likelihood(&self) -> f64 {
        self.stats.log_likelihood
    }
}

/// The parameters as a vector for extrapolation: the weights, log sigma, log lambda and log
/// slope (0 for the constant law, which stays constant).
fn to_vector(p: &BeamParams) -> [f64; 7] {
    let slope = if p.sigma_hit_slope > 0.0 {
        p.sigma_hit_slope.ln()
    } else {
        0.0
    };
    [
        p.z_hit,
        p.z_short,
        p.z_max,
        p.z_rand,
        p.sigma_hit.ln(),
        p.lambda_short.ln(),
        slope,
    ]
}

/// SQUAREM's extrapolation (Varadhan & Roland 2008, scheme S3) from three successive EM
/// iterates, or None when it gives no valid parameters (all weights clipped to 0).
fn extrapolate(p0: &BeamParams, p1: &BeamParams, p2: &BeamParams) -> Option<BeamParams> {
    let (x0, x1, x2) = (to_vector(p0), to_vector(p1), to_vector(p2));
    let r: [f64; 7] = std::array::from_fn(|k| x1[k] - x0[k]);
    let v: [f64; 7] = std::array::from_fn(|k| x2[k] - 2.0 * x1[k] + x0[k]);
    let norm = |a: &[f64; 7]| a.iter().map(|x| x * x).sum::<f64>().sqrt();
    if norm(&v) == 0.0 {
        return None;
    }
    // alpha = -1 is the plain second EM iterate; only steps beyond it are worth the check.
    let alpha = (-norm(&r) / norm(&v)).min(-1.0);
    let x: [f64; 7] = std::array::from_fn(|k| x0[k] - 2.0 * alpha * r[k] + alpha * alpha * v[k]);
    let w: [f64; 4] = std::array::from_fn(|k| x[k].max(0.0));
    let sum: f64 = w.iter().sum();
    let mut p = *p0;
    [p.z_hit, p.z_short, p.z_max, p.z_rand] = w.map(|v| v / sum);
    p.sigma_hit = x[4].exp();
    p.lambda_short = x[5].exp().clamp(LAMBDA_RANGE.0, LAMBDA_RANGE.1);
    if p0.sigma_hit_slope > 0.0 {
        p.sigma_hit_slope = x[6].exp().max(SLOPE_FLOOR);
    }
    p.validate().ok().map(|_| p)
}

/// EM fit of the beam model to readings `z` (valid, clipped to max_range) with expected ranges
/// `z_exp` (in [0, max_range]), from `start`: [`fit_with`] on the readings in memory.
pub fn fit(
    z: &[f64],
    z_exp: &[f64],
    start: BeamParams,
    max_iterations: usize,
    tolerance: f64,
    accelerate: bool,
) -> Result<EmFit> {
    start.validate()?;
    let mut readings = Readings::new(z, z_exp, start.max_range)?;
    fit_with(&mut readings, start, max_iterations, tolerance, accelerate)
}

/// EM fit of the beam model to the readings of `source` from `start`; stops when the mean
/// log-likelihood per reading changes by less than `tolerance` from one iteration to the next,
/// or after `max_iterations`. The same iterations whether the readings are in one slice or on
/// many machines: only the order in which the sums are added differs.
///
/// With `accelerate`, an iteration is a SQUAREM cycle (Varadhan & Roland 2008): two EM steps,
/// an extrapolation along them and one more EM step from there, kept only if its
/// log-likelihood is at least that of the first plain step (else the second plain step is
/// taken), so the trace still never decreases; same fixed point as plain EM, in a fraction of
/// the steps (a deviation from [PR] for speed only).
pub fn fit_with<S: Sums>(
    source: &mut S,
    start: BeamParams,
    max_iterations: usize,
    tolerance: f64,
    accelerate: bool,
) -> std::result::Result<EmFit, S::Error> {
    start.validate()?;
    let n = source.weight();
    if n == 0.0 {
        return Err(Error::invalid("z", "no readings to fit").into());
    }
    let mut current = Expected::at(start, source)?;
    let mut trace = vec![current.log_likelihood() / n];
    let mut converged = false;
    let mut iterations = 0;
    let stop = Interrupt::current();
    while iterations < max_iterations && !converged {
        stop.check()?;
        iterations += 1;
        let one = Expected::at(current.update(source)?, source)?;
        current = if accelerate {
            squarem(current.params, one, source)?
        } else {
            one
        };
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

/// The rest of a SQUAREM cycle from `base` after its first plain step `one`: the extrapolated
/// point's EM step if it is no worse than `one` (so the trace never decreases), else the
/// second plain step. A NaN (a wild extrapolation) is rejected too.
fn squarem<S: Sums>(
    base: BeamParams,
    one: Expected,
    source: &mut S,
) -> std::result::Result<Expected, S::Error> {
    let second = one.update(source)?;
    if let Some(p) = extrapolate(&base, &one.params, &second) {
        let from = Expected::at(p, source)?;
        let candidate = Expected::at(from.update(source)?, source)?;
        if candidate.log_likelihood() >= one.log_likelihood() {
            return Ok(candidate);
        }
    }
    Expected::at(second, source)
}

/// Readings in [0, max_range] and as many expected ranges, also in [0, max_range].
pub fn check_readings(z: &[f64], z_exp: &[f64], r: f64) -> Result<()> {
    check_len("z_exp", z_exp, z.len())?;
    if z.is_empty() {
        return Err(Error::invalid("z", "no readings to fit"));
    }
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
fn maximisation<S: Sums>(
    p: &BeamParams,
    stats: &Stats,
    source: &mut S,
) -> std::result::Result<BeamParams, S::Error> {
    let mut next = *p;
    let n = source.weight();
    let w = stats.responsibility.map(|v| v / n);
    let sum: f64 = w.iter().sum();
    [next.z_hit, next.z_short, next.z_max, next.z_rand] = w.map(|v| v / sum);
    if stats.responsibility[0] > 0.0 && p.sigma_hit_slope > 0.0 {
        (next.sigma_hit, next.sigma_hit_slope) = law_step(p, source)?;
    } else if stats.responsibility[0] > 0.0 {
        next.sigma_hit = sigma_step(p, stats, source)?;
    }
    let n_short = stats.responsibility[1];
    if n_short > 0.0 {
        let start = (p.lambda_short, Some(stats.short_score));
        next.lambda_short = lambda_root(n_short, stats.short_z, start, |l| source.lambda(p, l))?;
    }
    Ok(next)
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
        let sums = |l: f64| Ok::<_, ()>(lambda_sums(&short, &z_exp, l));
        let l = lambda_root(total, short_z, (1.0, None), sums).unwrap();
        let g = total / l - short_z - z_exp.iter().map(|e| e / (l * e).exp_m1()).sum::<f64>();
        assert!(g.abs() < 1e-6 * total, "g({l}) = {g}");
        // Uniform readings on [0, z*]: the likelihood grows as lambda -> 0, the bracket's floor.
        let uniform: Vec<f64> = (0..400).map(|i| 2.0 * (i as f64 + 0.5) / 400.0).collect();
        let sum: f64 = uniform.iter().sum();
        assert_eq!(
            lambda_root(total, sum * 1.01, (1.0, None), sums).unwrap(),
            LAMBDA_RANGE.0
        );
    }
}
