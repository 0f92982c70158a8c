//! The beam model of range finders ([PR] Table 6.1): its density ([`density`]), the density
//! precomputed as a table ([`table`]), its learning by EM ([`em`], [PR] Table 6.2), and here the
//! scoring of whole scans from many poses, z* ray cast on the fly.

pub mod density;
pub mod em;
pub mod table;

use rayon::prelude::*;

use crate::error::{check_len, Error, Result};
use crate::geometry::Pose2;
use crate::interrupt::Interrupt;
use crate::raycast::lut::Lut;
use crate::raycast::RayCast;
pub use density::{log_components_many, logpdf_many, BeamParams, MaxRange};
use table::{BeamTable, Key, LutShape};

/// How each beam's log p(z | z*) is evaluated when scoring poses.
#[derive(Debug, Clone, Copy)]
pub enum Density<'a> {
    /// [`BeamParams::logpdf`], exact.
    Exact(&'a BeamParams),
    /// The precomputed table, interpolated (see [`BeamTable`]).
    Table(&'a BeamTable),
}

impl Density<'_> {
    /// The per-beam evaluator of one scan's readings: the table's keys are computed once.
    pub fn for_readings<'b>(&'b self, ranges: &'b [f64]) -> impl Fn(usize, f64) -> f64 + Sync + 'b {
        let keys: Vec<Key> = match self {
            Density::Table(t) => ranges.iter().map(|&z| t.key(z)).collect(),
            Density::Exact(_) => Vec::new(),
        };
        let density = *self;
        move |k: usize, z_exp: f64| match density {
            Density::Exact(p) => p.logpdf(ranges[k], z_exp),
            Density::Table(t) => t.lookup(keys[k], z_exp),
        }
    }

    fn max_range(&self) -> f64 {
        match self {
            Density::Exact(p) => p.max_range,
            Density::Table(t) => t.max_range(),
        }
    }
}

/// nav2_amcl's beam skipping (its likelihood_field_prob model's `do_beamskip`), applied to the
/// beam model: a beam is used only where at least `threshold` of the poses agree with it
/// (|min(z, max_range) - z*| <= `distance`); when more than `error_threshold` of the beams
/// would be skipped, the poses are taken to be lost and every beam is used. It assumes that
/// beams most poses cannot explain hit something the map does not have.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BeamSkip {
    /// Agreement distance, metres (nav2 `beam_skip_distance`, default 0.5).
    pub distance: f64,
    /// Fraction of poses that must agree (nav2 `beam_skip_threshold`, default 0.3).
    pub threshold: f64,
    /// Largest fraction of skipped beams (nav2 `beam_skip_error_threshold`, default 0.9).
    pub error_threshold: f64,
}

/// Sum over beams of log p(z_k | x, m) for each of N robot poses: [PR] Table 6.1's product
/// over beams (the lecture's "Individual measurements are independent given the robot
/// position"), in log space, with the expected ranges z* ray cast on the fly by `caster`.
/// `skip` drops beams as [`BeamSkip`] says. The caller passes only the beams to score (the
/// Python layer drops invalid readings and subsamples). Returns the number of beams used.
#[allow(clippy::too_many_arguments)]
pub fn scan_log_likelihood(
    density: Density,
    caster: &dyn RayCast,
    poses: &[f64],
    sensor_pose: Pose2,
    angles: &[f64],
    ranges: &[f64],
    skip: Option<BeamSkip>,
    out: &mut [f64],
) -> Result<usize> {
    if let Density::Exact(p) = density {
        p.validate()?;
    }
    check_len("ranges", ranges, angles.len())?;
    check_len("out", out, poses.len() / 3)?;
    let scan = Scan {
        poses,
        sensor_pose,
        angles,
        ranges,
    };
    match (caster.as_any().downcast_ref::<Lut>(), density, skip) {
        (Some(lut), Density::Table(table), None) => {
            lut_table_scores(lut, table, &scan, out)?;
            Ok(angles.len())
        }
        (_, _, None) => {
            independent_scores(density, caster, &scan, out)?;
            Ok(angles.len())
        }
        (_, _, Some(skip)) => {
            check_skip(&skip)?;
            skipping_scores(density, caster, &scan, &skip, out)
        }
    }
}

/// One scan's beams and the poses it is scored from.
struct Scan<'a> {
    poses: &'a [f64],
    sensor_pose: Pose2,
    angles: &'a [f64],
    ranges: &'a [f64],
}

impl Scan<'_> {
    /// The sensor's pose when the robot is at pose `n`.
    fn sensor(&self, n: usize) -> Pose2 {
        Pose2::from_slice(&self.poses[3 * n..3 * n + 3]).compose(&self.sensor_pose)
    }
}

/// Every beam scored from every pose, one pose per task (the table's per-scan rows where the
/// density is the table).
fn independent_scores(
    density: Density,
    caster: &dyn RayCast,
    scan: &Scan,
    out: &mut [f64],
) -> Result<()> {
    let logp = density.for_readings(scan.ranges);
    let rows = match density {
        Density::Table(t) => t.scan_rows(scan.ranges).map(|rows| (t, rows)),
        Density::Exact(_) => None,
    };
    let stop = Interrupt::current();
    out.par_iter_mut().enumerate().try_for_each_init(
        || vec![0.0; scan.angles.len()],
        |z_exp, (n, o)| {
            stop.check()?;
            let sensor = scan.sensor(n);
            caster.cast_scan(sensor.x, sensor.y, sensor.theta, scan.angles, z_exp);
            *o = match &rows {
                Some((t, rows)) => t.score_ranges(rows, z_exp),
                None => z_exp.iter().enumerate().map(|(b, &e)| logp(b, e)).sum(),
            };
            Ok(())
        },
    )
}

/// Beam skipping in two passes: every (pose, beam) log density and whether the beam agrees,
/// then the sums over the beams enough poses agree with. Returns the beams used.
fn skipping_scores(
    density: Density,
    caster: &dyn RayCast,
    scan: &Scan,
    skip: &BeamSkip,
    out: &mut [f64],
) -> Result<usize> {
    let logp = density.for_readings(scan.ranges);
    let (n, k) = (out.len(), scan.angles.len());
    let mut logs = vec![0.0f64; n * k];
    let mut agree = vec![false; n * k];
    let max_range = density.max_range();
    let stop = Interrupt::current();
    logs.par_chunks_mut(k.max(1))
        .zip(agree.par_chunks_mut(k.max(1)))
        .enumerate()
        .try_for_each_init(
            || vec![0.0; k],
            |z_exp, (p, (row, flags))| {
                stop.check()?;
                let sensor = scan.sensor(p);
                caster.cast_scan(sensor.x, sensor.y, sensor.theta, scan.angles, z_exp);
                for b in 0..k {
                    row[b] = logp(b, z_exp[b]);
                    let z = scan.ranges[b].min(max_range);
                    flags[b] = (z - z_exp[b]).abs() <= skip.distance;
                }
                Ok(())
            },
        )?;
    let used = skip.used(&agree, n, k);
    out.par_iter_mut()
        .zip(logs.par_chunks(k.max(1)))
        .for_each(|(o, row)| {
            *o = row
                .iter()
                .zip(&used)
                .filter(|(_, u)| **u)
                .map(|(v, _)| v)
                .sum();
        });
    Ok(used.iter().filter(|u| **u).count())
}

impl BeamSkip {
    /// Which of `k` beams to use, from whether each of `n` poses agrees with each beam
    /// (row-major `n x k`): those at least `threshold` of the poses agree with, or every beam
    /// where more than `error_threshold` of them would go.
    fn used(&self, agree: &[bool], n: usize, k: usize) -> Vec<bool> {
        let mut used: Vec<bool> = (0..k)
            .map(|b| {
                (0..n).filter(|&p| agree[p * k + b]).count() as f64 >= self.threshold * n as f64
            })
            .collect();
        let skipped = used.iter().filter(|u| !**u).count();
        if skipped as f64 > self.error_threshold * k as f64 {
            used.iter_mut().for_each(|u| *u = true);
        }
        used
    }
}

/// The lookup table and the density table fused: per pose one table row of z* (a few cache
/// lines), per beam a heading bin, one u16 and two adjacent f32 reads
/// ([`BeamTable::score_lut_row`]). Poses off the map, and scans the fused loop cannot take, go
/// the general way. A task takes [`POSES`] poses in passes: their cells' index entries
/// prefetched, then their rows, then the scoring. The index and the rows are random loads
/// from tables larger than the caches, and a pose at a time waited on its two in turn (1.73x
/// range_libc's particle scenario on basement_hallways, measured in one process).
fn lut_table_scores(lut: &Lut, table: &BeamTable, scan: &Scan, out: &mut [f64]) -> Result<()> {
    let (angles, ranges) = (scan.angles, scan.ranges);
    let keys = table.scan_keys(angles, ranges, lut.bins_per_radian());
    let shape = LutShape {
        bins: lut.theta_bins(),
        column_scale: (lut.quantum() * table.inv_delta()) as f32,
    };
    let general: Vec<Key> = ranges.iter().map(|&z| table.key(z)).collect();
    let stop = Interrupt::current();
    out.par_chunks_mut(POSES)
        .enumerate()
        .try_for_each(|(chunk, outs)| {
            stop.check()?;
            let sensors: Vec<Pose2> = (0..outs.len())
                .map(|k| scan.sensor(chunk * POSES + k))
                .collect();
            for s in &sensors {
                lut.prefetch_index(s.x, s.y);
            }
            let rows: Vec<Option<usize>> =
                sensors.iter().map(|s| lut.row_start(s.x, s.y)).collect();
            for &row in rows.iter().flatten() {
                lut.prefetch_row(row);
            }
            for ((o, sensor), row) in outs.iter_mut().zip(&sensors).zip(rows) {
                *o = match (&keys, row) {
                    (Some(keys), Some(row)) if sensor.theta.is_finite() => table.score_lut_row(
                        keys,
                        lut.entries(),
                        row,
                        shape,
                        lut.heading_in_bins(sensor.theta),
                    ),
                    _ => {
                        let mut z_exp = vec![0.0; angles.len()];
                        lut.cast_scan(sensor.x, sensor.y, sensor.theta, angles, &mut z_exp);
                        general
                            .iter()
                            .zip(&z_exp)
                            .map(|(&key, &e)| table.lookup(key, e))
                            .sum()
                    }
                };
            }
            Ok(())
        })
}

/// Poses a task of [`lut_table_scores`] takes: their rows (a few hundred bytes each) stay in
/// the first-level cache between the prefetch and the scoring.
const POSES: usize = 32;

fn check_skip(skip: &BeamSkip) -> Result<()> {
    if !(skip.distance.is_finite() && skip.distance >= 0.0) {
        return Err(Error::invalid(
            "beam_skip_distance",
            format!("{}; expected a distance >= 0 in metres", skip.distance),
        ));
    }
    for (name, v) in [
        ("beam_skip_threshold", skip.threshold),
        ("beam_skip_error_threshold", skip.error_threshold),
    ] {
        if !(0.0..=1.0).contains(&v) {
            return Err(Error::invalid(
                name,
                format!("{v}; expected a fraction in [0, 1]"),
            ));
        }
    }
    Ok(())
}
