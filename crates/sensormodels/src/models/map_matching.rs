//! Map matching, [PR] 6.5 and equation 6.34: a local map built from the last scans, in the
//! robot's frame, is laid on the global map at each pose, and the pose scored by the
//! correlation coefficient of the two maps' occupancy over the cells both know:
//!
//! rho = sum (m - mean)(l - mean) / sqrt(sum (m - mean)^2 sum (l - mean)^2),
//! mean = (sum m + sum l) / (2 N)   (one mean for both maps, as eq. 6.34 has it),
//!
//! each local cell looked up at its centre's world position (nearest global cell). The sums are
//! one pass of the six moments per pose.

use rayon::prelude::*;

use crate::error::{check_len, Error, Result};
use crate::geometry::Pose2;
use crate::grid::GridSpec;
use crate::interrupt::Interrupt;

/// The correlation of the local map's known cells `(K, 3)` = (x, y in the robot frame,
/// occupancy probability) with the global map `global` (`spec`'s cells, row-major from the
/// bottom, NaN unknown) at each pose `(N, 3)`, and how many cells overlapped, into `out`
/// (N, 2); the correlation is NaN where fewer than two cells overlap, a map is constant over
/// them, or the pose is not finite.
pub fn correlations(
    global: &[f64],
    spec: &GridSpec,
    local: &[f64],
    poses: &[f64],
    out: &mut [f64],
) -> Result<()> {
    check_len("global", global, spec.len())?;
    if !local.len().is_multiple_of(3) {
        return Err(Error::invalid("local", "expected (K, 3): x, y, occupancy"));
    }
    if local
        .chunks_exact(3)
        .any(|c| !c.iter().all(|v| v.is_finite()))
    {
        return Err(Error::invalid(
            "local",
            "expected finite cells (unknown ones left out)",
        ));
    }
    check_len("out", out, 2 * (poses.len() / 3))?;
    let stop = Interrupt::current();
    out.par_chunks_mut(2)
        .enumerate()
        .with_min_len(16)
        .try_for_each(|(k, v)| {
            stop.check()?;
            let p = &poses[3 * k..3 * k + 3];
            let (rho, n) = if p.iter().all(|x| x.is_finite()) {
                correlation(global, spec, local, Pose2::from_slice(p))
            } else {
                (f64::NAN, 0.0)
            };
            v[0] = rho;
            v[1] = n;
            Ok(())
        })
}

fn correlation(global: &[f64], spec: &GridSpec, local: &[f64], pose: Pose2) -> (f64, f64) {
    let (c, s) = (pose.theta.cos(), pose.theta.sin());
    let inv = 1.0 / spec.resolution;
    let (mut n, mut sa, mut sb, mut saa, mut sbb, mut sab) = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0);
    for cell in local.chunks_exact(3) {
        let x = pose.x + c * cell[0] - s * cell[1];
        let y = pose.y + s * cell[0] + c * cell[1];
        let (gx, gy) = ((x - spec.origin_x) * inv, (y - spec.origin_y) * inv);
        if !(gx >= 0.0 && gy >= 0.0 && gx < spec.width as f64 && gy < spec.height as f64) {
            continue;
        }
        let m = global[gy as usize * spec.width + gx as usize];
        if m.is_nan() {
            continue;
        }
        let l = cell[2];
        n += 1.0;
        sa += m;
        sb += l;
        saa += m * m;
        sbb += l * l;
        sab += m * l;
    }
    if n < 2.0 {
        return (f64::NAN, n);
    }
    let mean = (sa + sb) / (2.0 * n);
    let cross = sab - mean * (sa + sb) + n * mean * mean;
    let va = saa - 2.0 * mean * sa + n * mean * mean;
    let vb = sbb - 2.0 * mean * sb + n * mean * mean;
    if va <= 0.0 || vb <= 0.0 {
        return (f64::NAN, n);
    }
    (cross / (va * vb).sqrt(), n)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_map_matched_with_itself_correlates_one_and_its_negative_minus_one() {
        let spec = GridSpec::new(4, 3, 1.0, 0.0, 0.0).unwrap();
        let global: Vec<f64> = (0..12).map(|k| ((k * 7) % 5) as f64 / 4.0).collect();
        // The local map: every global cell centre, at the identity pose.
        let cells = |flip: bool| -> Vec<f64> {
            (0..12)
                .flat_map(|k| {
                    let v = global[k];
                    [
                        (k % 4) as f64 + 0.5,
                        (k / 4) as f64 + 0.5,
                        if flip { 1.0 - v } else { v },
                    ]
                })
                .collect()
        };
        let mut out = [0.0; 4];
        let poses = [0.0, 0.0, 0.0, f64::NAN, 0.0, 0.0];
        correlations(&global, &spec, &cells(false), &poses, &mut out).unwrap();
        assert!((out[0] - 1.0).abs() < 1e-12 && out[1] == 12.0 && out[2].is_nan());
        correlations(&global, &spec, &cells(true), &poses[..3], &mut out[..2]).unwrap();
        assert!((out[0] + 1.0).abs() < 1e-12, "{}", out[0]);
    }
}
