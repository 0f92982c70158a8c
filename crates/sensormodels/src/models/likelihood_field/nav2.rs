//! nav2_amcl's likelihood field scoring, reproduced for comparison.

use rayon::prelude::*;

use super::LikelihoodField;
use crate::error::{check_len, Error, Result};
use crate::geometry::Pose2;
use crate::interrupt::Interrupt;

/// nav2_amcl's likelihood field scoring (`LikelihoodFieldModel::sensorFunction`), reproduced
/// for comparison: for every `step`-th beam (step = (K - 1) / (max_beams - 1)), skipping
/// max-range and NaN readings, the end point's cell by nav2's rounding (a half-cell shift), its
/// distance z to the nearest occupied cell capped at max_distance (max_distance off the map),
/// pz = z_hit exp(-z^2 / (2 sigma^2)) + z_rand / max_range, and the factor p = 1 + sum pz^3
/// that multiplies the particle's weight.
#[allow(clippy::too_many_arguments)]
pub fn nav2_weights(
    field: &LikelihoodField,
    poses: &[f64],
    sensor_pose: Pose2,
    angles: &[f64],
    ranges: &[f64],
    max_beams: usize,
    out: &mut [f64],
) -> Result<()> {
    check_len("ranges", ranges, angles.len())?;
    check_len("out", out, poses.len() / 3)?;
    if max_beams < 2 {
        return Err(Error::invalid(
            "max_beams",
            format!("{max_beams}; nav2 needs at least 2"),
        ));
    }
    let prm = field.params;
    let step = ((angles.len().max(1) - 1) / (max_beams - 1)).max(1);
    let beams: Vec<(f64, f64)> = (0..angles.len())
        .step_by(step)
        .map(|k| (angles[k], ranges[k]))
        .filter(|(_, z)| !z.is_nan() && *z < prm.max_range)
        .collect();
    let spec = field.spec;
    let distance = field.distance();
    let denominator = 2.0 * prm.sigma_hit * prm.sigma_hit;
    let stop = Interrupt::current();
    out.par_iter_mut().enumerate().try_for_each(|(n, o)| {
        stop.check()?;
        let p = Pose2::from_slice(&poses[3 * n..3 * n + 3]).compose(&sensor_pose);
        let mut total = 1.0;
        for &(a, z) in &beams {
            let (hx, hy) = (p.x + z * (p.theta + a).cos(), p.y + z * (p.theta + a).sin());
            // nav2's MAP_GXWX: floor((x - origin) / scale + 0.5) with its centred origin.
            let i = ((hx - spec.origin_x) / spec.resolution + 0.5).floor() as i64;
            let j = ((hy - spec.origin_y) / spec.resolution + 0.5).floor() as i64;
            let d = if spec.contains(i, j) {
                f64::from(distance[spec.index(i as usize, j as usize)])
            } else {
                prm.max_distance
            };
            let pz = prm.z_hit * (-(d * d) / denominator).exp() + prm.z_rand / prm.max_range;
            total += pz * pz * pz;
        }
        *o = total;
        Ok(())
    })
}
