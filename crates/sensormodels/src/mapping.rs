//! Occupancy grid mapping with known poses ([PR] Table 9.1, `occupancy_grid_mapping`, with the
//! inverse range sensor model of Table 9.2), in log-odds.
//!
//! Each beam is walked exactly ([`crate::raycast::traversal`]): the cells it crosses before its
//! end point get `log_odds_free`, the cell holding the end point gets `log_odds_occupied`.
//! Deviation from [PR]: Table 9.2 marks as occupied the cells within alpha / 2 of the end point
//! along the beam and within beta / 2 of its bearing; here alpha is one cell (the end point's
//! cell) and beta is the beam itself, the usual choice on a laser's narrow beams. The prior
//! l0 is 0 (p = 0.5), so Table 9.1's `- l0` term vanishes.
//!
//! Log-odds updates add, so the sum over scans does not depend on their order: scans are split
//! into one chunk per thread, each chunk summed into a grid of its own, and the grids added.

use rayon::prelude::*;

use crate::error::{check_finite, check_len, Error, Result};
use crate::geometry::{check_poses, Pose2};
use crate::grid::GridSpec;
use crate::interrupt::Interrupt;
use crate::raycast::traversal::Traversal;

/// The inverse range sensor model's parameters and the scans' validity limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InverseSensorModel {
    /// Log-odds added to the cell of a return's end point (> 0).
    pub log_odds_occupied: f32,
    /// Log-odds added to each cell a beam crosses before its end point (< 0).
    pub log_odds_free: f32,
    /// Readings below this are invalid and skipped, metres.
    pub range_min: f64,
    /// Readings at or beyond this are no-returns, metres.
    pub range_max: f64,
    /// No-returns clear free space up to this range and mark nothing, metres.
    pub clear_range: f64,
}

impl InverseSensorModel {
    /// Checks signs and ranges; each error names the offending field.
    pub fn validate(&self) -> Result<()> {
        if self.log_odds_occupied.is_nan() || self.log_odds_occupied <= 0.0 {
            return Err(Error::invalid(
                "log_odds_occupied",
                format!("{}; expected > 0", self.log_odds_occupied),
            ));
        }
        if self.log_odds_free.is_nan() || self.log_odds_free >= 0.0 {
            return Err(Error::invalid(
                "log_odds_free",
                format!("{}; expected < 0", self.log_odds_free),
            ));
        }
        if !(self.range_min >= 0.0 && self.range_min < self.range_max) {
            return Err(Error::invalid(
                "range_min",
                format!(
                    "{} with range_max {}; expected 0 <= range_min < range_max",
                    self.range_min, self.range_max
                ),
            ));
        }
        if !(self.clear_range >= 0.0 && self.clear_range.is_finite()) {
            return Err(Error::invalid(
                "clear_range",
                format!("{}; expected a finite range >= 0", self.clear_range),
            ));
        }
        Ok(())
    }
}

/// M scans of K beams with their poses: the input of [`accumulate_scans`].
#[derive(Debug, Clone, Copy)]
pub struct ScanBatch<'a> {
    /// Flat `(M, K)` ranges, metres; REP-117 codes allowed (NaN, +inf, -inf).
    pub ranges: &'a [f64],
    /// The K beam bearings in the sensor frame, radians.
    pub angles: &'a [f64],
    /// Flat `(M, 3)` robot poses.
    pub poses: &'a [f64],
    /// The sensor's mounting pose on the robot.
    pub sensor_pose: Pose2,
}

/// What happened to the beams of a batch: nothing is dropped without being counted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct MappingCounts {
    /// Returns that marked an end point occupied.
    pub hits: usize,
    /// No-returns, that only cleared free space.
    pub cleared: usize,
    /// Invalid readings (NaN, -inf, below range_min), not used.
    pub skipped: usize,
    /// Cell updates that fell off the grid and were not applied.
    pub off_grid_updates: usize,
}

impl MappingCounts {
    fn add(mut self, other: MappingCounts) -> MappingCounts {
        self.hits += other.hits;
        self.cleared += other.cleared;
        self.skipped += other.skipped;
        self.off_grid_updates += other.off_grid_updates;
        self
    }
}

/// Adds the log-odds updates of every beam of `batch` to `log_odds` (flat, row-major, `spec`).
pub fn accumulate_scans(
    log_odds: &mut [f32],
    spec: &GridSpec,
    batch: &ScanBatch,
    model: &InverseSensorModel,
) -> Result<MappingCounts> {
    model.validate()?;
    check_len("log_odds", log_odds, spec.len())?;
    let m = check_poses("poses", batch.poses)?;
    check_finite("angles", batch.angles)?;
    let k = batch.angles.len();
    check_len("ranges", batch.ranges, m * k)?;
    if m == 0 || k == 0 {
        return Ok(MappingCounts::default());
    }
    let chunk = m.div_ceil(rayon::current_num_threads().max(1));
    let stop = Interrupt::current();
    let partials: Vec<(Vec<f32>, MappingCounts)> = (0..m)
        .step_by(chunk)
        .collect::<Vec<_>>()
        .into_par_iter()
        .map(|first| {
            let mut local = vec![0.0f32; spec.len()];
            let mut counts = MappingCounts::default();
            for s in first..(first + chunk).min(m) {
                stop.check()?;
                counts = counts.add(integrate_scan(&mut local, spec, batch, s, model));
            }
            Ok((local, counts))
        })
        .collect::<Result<_>>()?;
    let mut total = MappingCounts::default();
    for (local, counts) in partials {
        log_odds.iter_mut().zip(&local).for_each(|(l, d)| *l += d);
        total = total.add(counts);
    }
    Ok(total)
}

/// The updates of scan `s` of the batch.
fn integrate_scan(
    log_odds: &mut [f32],
    spec: &GridSpec,
    batch: &ScanBatch,
    s: usize,
    model: &InverseSensorModel,
) -> MappingCounts {
    let k = batch.angles.len();
    let sensor = Pose2::from_slice(&batch.poses[3 * s..3 * s + 3]).compose(&batch.sensor_pose);
    let (gx, gy) = spec.world_to_grid(sensor.x, sensor.y);
    let mut counts = MappingCounts::default();
    for (&a, &z) in batch.angles.iter().zip(&batch.ranges[s * k..(s + 1) * k]) {
        let is_return = z.is_finite() && z < model.range_max;
        if z.is_nan() || z < model.range_min {
            counts.skipped += 1;
            continue;
        }
        let (dx, dy) = ((sensor.theta + a).cos(), (sensor.theta + a).sin());
        let t_end = if is_return { z } else { model.clear_range } / spec.resolution;
        // The end point's cell by the grid's own rule (floor), whichever way the ray runs.
        let end_cell = is_return.then(|| {
            (
                (gx + t_end * dx).floor() as i64,
                (gy + t_end * dy).floor() as i64,
            )
        });
        for c in Traversal::new(gx, gy, dx, dy, t_end) {
            if c.t_exit > t_end || Some((c.i, c.j)) == end_cell {
                continue; // Not crossed before the end point: a no-return's last cell is not known free.
            }
            add(log_odds, spec, c.i, c.j, model.log_odds_free, &mut counts);
        }
        if let Some((i, j)) = end_cell {
            add(log_odds, spec, i, j, model.log_odds_occupied, &mut counts);
        }
        if is_return {
            counts.hits += 1;
        } else {
            counts.cleared += 1;
        }
    }
    counts
}

/// Adds `delta` to cell (i, j), or counts the update as off the grid.
fn add(
    log_odds: &mut [f32],
    spec: &GridSpec,
    i: i64,
    j: i64,
    delta: f32,
    counts: &mut MappingCounts,
) {
    if spec.contains(i, j) {
        log_odds[spec.index(i as usize, j as usize)] += delta;
    } else {
        counts.off_grid_updates += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model() -> InverseSensorModel {
        InverseSensorModel {
            log_odds_occupied: 1.0,
            log_odds_free: -0.5,
            range_min: 0.0,
            range_max: 10.0,
            clear_range: 5.0,
        }
    }

    #[test]
    fn one_beam_marks_free_then_occupied() {
        let spec = GridSpec::new(6, 1, 1.0, 0.0, 0.0).unwrap();
        let mut l = vec![0.0f32; 6];
        let batch = ScanBatch {
            ranges: &[3.0],
            angles: &[0.0],
            poses: &[0.5, 0.5, 0.0],
            sensor_pose: Pose2::default(),
        };
        let counts = accumulate_scans(&mut l, &spec, &batch, &model()).unwrap();
        // Beam from x = 0.5 to 3.5: cells 0, 1, 2 free, cell 3 holds the end point.
        assert_eq!(l, vec![-0.5, -0.5, -0.5, 1.0, 0.0, 0.0]);
        assert_eq!(
            counts,
            MappingCounts {
                hits: 1,
                ..Default::default()
            }
        );
    }

    #[test]
    fn no_return_clears_to_cut_off_only() {
        let spec = GridSpec::new(8, 1, 1.0, 0.0, 0.0).unwrap();
        let mut l = vec![0.0f32; 8];
        let batch = ScanBatch {
            ranges: &[f64::INFINITY, f64::NAN, 0.5],
            angles: &[0.0, 0.0, 0.0],
            poses: &[0.5, 0.5, 0.0],
            sensor_pose: Pose2::default(),
        };
        let mut m = model();
        m.range_min = 1.0;
        let counts = accumulate_scans(&mut l, &spec, &batch, &m).unwrap();
        // Clear range 5 m from x = 0.5 ends at 5.5: cells 0..4 free, cell 5 untouched.
        assert_eq!(l, vec![-0.5, -0.5, -0.5, -0.5, -0.5, 0.0, 0.0, 0.0]);
        assert_eq!(
            counts,
            MappingCounts {
                cleared: 1,
                skipped: 2,
                ..Default::default()
            }
        );
    }

    #[test]
    fn order_of_scans_does_not_matter() {
        let spec = GridSpec::new(20, 20, 0.5, -5.0, -5.0).unwrap();
        let angles: Vec<f64> = (0..30).map(|i| -1.5 + 0.1 * i as f64).collect();
        let ranges: Vec<f64> = (0..90).map(|i| 1.0 + (i % 7) as f64 * 0.4).collect();
        let poses = [0.0, 0.0, 0.1, 1.0, -1.0, 2.0, -2.0, 1.5, -1.0];
        let mut swapped_r = ranges[60..].to_vec();
        swapped_r.extend_from_slice(&ranges[..60]);
        let swapped_p = [-2.0, 1.5, -1.0, 0.0, 0.0, 0.1, 1.0, -1.0, 2.0];
        let run = |r: &[f64], p: &[f64]| {
            let mut l = vec![0.0f32; spec.len()];
            let b = ScanBatch {
                ranges: r,
                angles: &angles,
                poses: p,
                sensor_pose: Pose2::new(0.1, 0.0, 0.0),
            };
            accumulate_scans(&mut l, &spec, &b, &model()).unwrap();
            l
        };
        let (a, b) = (run(&ranges, &poses), run(&swapped_r, &swapped_p));
        assert!(a.iter().zip(&b).all(|(x, y)| (x - y).abs() < 1e-5));
        assert!(a.iter().any(|&v| v > 0.0));
    }
}
