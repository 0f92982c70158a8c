//! Sonar (lecture "Ultrasound Sensors", [PR] 6.3): the cone ([`cone`]), exact on the grid with
//! its specular echoes, the cone precomputed ([`table`]), and here the scoring of a ring of
//! transducers from many poses with the beam mixture of [PR] Table 6.1 around the cone's z*.

pub mod cone;
pub mod inverse;
pub mod sector;
pub mod table;

use rayon::prelude::*;

use crate::error::{check_len, Error, Result};
use crate::interrupt::Interrupt;
use crate::models::beam::Density;
use crate::raycast::RayCast;

/// Sum over the transducers of log p(z_k | z*_k) for each of N robot poses `(N, 3)`, z*_k cast
/// by `cone` from the pose composed with transducer k's mounting pose (`mounts`, `(K, 3)` in
/// the robot frame, the sensor frame already composed): [PR] Table 6.1's product over beams
/// with the sonar's cone as its ray caster. NaN for a non-finite pose.
pub fn ring_log_likelihood(
    density: Density,
    cone: &dyn RayCast,
    poses: &[f64],
    mounts: &[f64],
    ranges: &[f64],
    out: &mut [f64],
) -> Result<()> {
    if !mounts.len().is_multiple_of(3) || !poses.len().is_multiple_of(3) {
        return Err(Error::invalid(
            "mounts",
            "expected (K, 3) mounting poses and (N, 3) poses",
        ));
    }
    check_len("ranges", ranges, mounts.len() / 3)?;
    check_len("out", out, poses.len() / 3)?;
    let logp = density.for_readings(ranges);
    let stop = Interrupt::current();
    out.par_iter_mut()
        .enumerate()
        .with_min_len(64)
        .try_for_each(|(n, o)| {
            stop.check()?;
            let (x, y, theta) = (poses[3 * n], poses[3 * n + 1], poses[3 * n + 2]);
            if !(x.is_finite() && y.is_finite() && theta.is_finite()) {
                *o = f64::NAN;
                return Ok(());
            }
            let (s, c) = theta.sin_cos();
            *o = mounts
                .chunks_exact(3)
                .enumerate()
                .map(|(k, m)| {
                    let (tx, ty) = (x + c * m[0] - s * m[1], y + s * m[0] + c * m[1]);
                    logp(k, cone.cast(tx, ty, theta + m[2]))
                })
                .sum();
            Ok(())
        })
}

/// The cone ranges `(N, K)` of K transducers (`mounts`, `(K, 3)`) from N robot poses.
pub fn cast_ring(cone: &dyn RayCast, poses: &[f64], mounts: &[f64], out: &mut [f64]) -> Result<()> {
    let k = mounts.len() / 3;
    if !mounts.len().is_multiple_of(3) || !poses.len().is_multiple_of(3) {
        return Err(Error::invalid(
            "mounts",
            "expected (K, 3) mounting poses and (N, 3) poses",
        ));
    }
    check_len("out", out, poses.len() / 3 * k)?;
    if k == 0 {
        return Ok(());
    }
    let stop = Interrupt::current();
    out.par_chunks_mut(k).enumerate().try_for_each(|(n, row)| {
        stop.check()?;
        let robot = crate::geometry::Pose2::from_slice(&poses[3 * n..3 * n + 3]);
        for (v, m) in row.iter_mut().zip(mounts.chunks_exact(3)) {
            let t = robot.compose(&crate::geometry::Pose2::from_slice(m));
            *v = cone.cast(t.x, t.y, t.theta);
        }
        Ok(())
    })
}

/// One fixed-width record `(W,)` per ray of `rays` `(M, 3)` (world), computed by `f` in
/// parallel into `out` `(M, W)`: what [`echo_rays`] and [`surfaces`] share.
fn per_ray<const W: usize>(
    rays: &[f64],
    out: &mut [f64],
    f: impl Fn(f64, f64, f64) -> [f64; W] + Sync,
) -> Result<()> {
    if !rays.len().is_multiple_of(3) {
        return Err(Error::invalid(
            "rays",
            format!("expected an (M, 3) array, got {} values", rays.len()),
        ));
    }
    check_len("out", out, rays.len() / 3 * W)?;
    let stop = Interrupt::current();
    out.par_chunks_mut(W)
        .zip(rays.par_chunks(3))
        .with_min_len(64)
        .try_for_each(|(o, r)| {
            stop.check()?;
            o.copy_from_slice(&f(r[0], r[1], r[2]));
            Ok(())
        })
}

/// The exact cone's echo of M transducer poses `(M, 3)` (world): `(range, x, y)` each, the
/// point NaN where no surface in the cone echoes (see [`cone::Cone::echo`]).
pub fn echo_rays(cone: &cone::Cone, rays: &[f64], out: &mut [f64]) -> Result<()> {
    per_ray(rays, out, |x, y, theta| {
        let (d, ex, ey) = cone.echo(x, y, theta);
        [d, ex, ey]
    })
}

/// The first surface on each of M axes `(M, 3)` (world): `(distance, x, y, normal x,
/// normal y)` each, NaN where there is none (see [`cone::Cone::surface`]).
pub fn surfaces(cone: &cone::Cone, rays: &[f64], out: &mut [f64]) -> Result<()> {
    per_ray(rays, out, |x, y, theta| {
        cone.surface(x, y, theta).unwrap_or([f64::NAN; 5])
    })
}
