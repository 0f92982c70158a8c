//! What the motion models share: Gaussian noise drawn for many poses in parallel,
//! reproducibly, and the log of [PR] Table 5.2's zero-mean normal density.

use rand::rngs::Xoshiro256PlusPlus;
use rand::SeedableRng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;

/// Poses moved a block at a time in parallel: `step(draw, pose, out)` moves one `(x, y,
/// theta)` pose into `out`, where `draw(sd)` is a zero-mean normal of standard deviation `sd`
/// from a generator seeded by `seed` and the block, so a draw repeats with its seed.
pub fn par_sample<F>(poses: &[f64], seed: u64, out: &mut [f64], step: F)
where
    F: Fn(&mut dyn FnMut(f64) -> f64, &[f64], &mut [f64]) + Sync,
{
    const BLOCK: usize = 1024;
    out.par_chunks_mut(3 * BLOCK)
        .zip(poses.par_chunks(3 * BLOCK))
        .enumerate()
        .for_each(|(b, (o, p))| {
            let mut rng = Xoshiro256PlusPlus::seed_from_u64(
                seed ^ (b as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15),
            );
            let mut draw = |s: f64| -> f64 {
                let z: f64 = StandardNormal.sample(&mut rng);
                s * z
            };
            for (o, p) in o.chunks_exact_mut(3).zip(p.chunks_exact(3)) {
                step(&mut draw, p, o);
            }
        });
}

/// log of the zero-mean normal density of variance `v` at `e` ([PR] Table 5.2's prob(a, b^2));
/// a zero variance is a point mass (+inf at 0, -inf elsewhere).
pub fn log_normal(e: f64, v: f64) -> f64 {
    if v == 0.0 {
        return if e == 0.0 {
            f64::INFINITY
        } else {
            f64::NEG_INFINITY
        };
    }
    -0.5 * e * e / v - 0.5 * (2.0 * std::f64::consts::PI * v).ln()
}
