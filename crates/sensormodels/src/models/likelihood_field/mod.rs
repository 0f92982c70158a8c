//! The likelihood field model of range finders ([PR] Table 6.3, `likelihood_field_range_finder_
//! model`): a reading is scored by its end point alone, by the distance d to the nearest
//! obstacle,
//!
//! p(z | x, m) = z_hit prob(d, sigma_hit) + z_rand / z_max,
//!
//! with prob(d, sigma) the zero-mean Gaussian density and d capped at `max_distance`; max-range
//! readings are skipped. The field is precomputed once per grid from the exact distance
//! transform as a table of log p per cell, so scoring a beam is one table read.
//!
//! The range law (a deviation from [PR], whose sigma_hit is one number): sigma = sigma_hit +
//! sigma_hit_slope z, with z the beam's own reading, for the end-point error grows with range as
//! the beam model's does. The per-cell table then cannot hold log p (each beam has its own
//! sigma): the field keeps each cell's squared distance in cells, and each scan's end points
//! carry their own row of log p by squared distance ([`ScanPoints`]), so a beam still costs
//! two reads; the scan matcher and the gradient use the constant field only.
//!
//! Choices where [PR] is silent: end points in unknown cells are scored by the field (unknown is
//! free space) or, as Beluga's `model_unknown_space` does, by the uniform 1 / z_max; end points
//! off the map by the field at `max_distance` (as nav2_amcl) or by 1 / z_max.
//!
//! Layout: the table has a one-cell border holding the off-map value, and cell indices are
//! clamped into it, so an end point anywhere reads a valid entry with no branch.

use rayon::prelude::*;
use std::sync::{Arc, OnceLock};

use crate::distance::{capped_squares, distance_transform, MOST_REACH};
use crate::error::{check_len, Error, Result};
use crate::geometry::Pose2;
use crate::grid::{CellState, Grid, GridSpec};
use crate::interrupt::Interrupt;
use kernel::{Kernel, Table};

pub mod em;
pub mod kernel;
pub mod nav2;

pub use kernel::ScanPoints;

/// What an end point in an unknown cell scores.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum UnknownSpace {
    /// The field's value there (unknown counts as free space).
    Free,
    /// The uniform 1 / z_max.
    Uniform,
}

/// What an end point off the map scores.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OffMapPoint {
    /// The field at `max_distance` (nothing is near).
    Far,
    /// The uniform 1 / z_max.
    Uniform,
}

/// The parameters of [PR] Table 6.3.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FieldParams {
    /// Weight of the hit (Gaussian in d) part.
    pub z_hit: f64,
    /// Weight of the random (uniform) part.
    pub z_rand: f64,
    /// Standard deviation of the hit Gaussian at z = 0, metres.
    pub sigma_hit: f64,
    /// Growth of the hit Gaussian's standard deviation with the reading z (m per m, >= 0).
    pub sigma_hit_slope: f64,
    /// The sensor's maximum range z_max, metres.
    pub max_range: f64,
    /// Largest distance looked up, metres (nav2's `laser_likelihood_max_dist`).
    pub max_distance: f64,
}

impl FieldParams {
    /// Checks the weights (>= 0, summing to 1 within 1e-9) and the positive scales.
    pub fn validate(&self) -> Result<()> {
        for (name, w) in [("z_hit", self.z_hit), ("z_rand", self.z_rand)] {
            if !(w.is_finite() && w >= 0.0) {
                return Err(Error::invalid(name, format!("{w}; expected a weight >= 0")));
            }
        }
        if (self.z_hit + self.z_rand - 1.0).abs() > 1e-9 {
            return Err(Error::invalid(
                "z_hit + z_rand",
                format!("{}; expected 1", self.z_hit + self.z_rand),
            ));
        }
        for (name, v) in [
            ("sigma_hit", self.sigma_hit),
            ("max_range", self.max_range),
            ("max_distance", self.max_distance),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::invalid(
                    name,
                    format!("{v}; expected a positive number"),
                ));
            }
        }
        if !(self.sigma_hit_slope.is_finite() && self.sigma_hit_slope >= 0.0) {
            let text = format!("{}; expected a finite number >= 0", self.sigma_hit_slope);
            return Err(Error::invalid("sigma_hit_slope", text));
        }
        Ok(())
    }

    /// The number of squared cell distances [`Self::log_density_by_square`] covers at
    /// `resolution`: up to max_distance and one beyond.
    pub fn squares(&self, resolution: f64) -> usize {
        let cap_cells = self.max_distance / resolution;
        (cap_cells * cap_cells).ceil() as usize + 2
    }

    /// log p at each squared distance between cell centres, in cells squared, up to
    /// max_distance and one beyond. Squared distances between cell centres are whole numbers,
    /// so the field reads log p from this table: one exp and one ln per possible distance
    /// instead of per cell (the build is then the distance transform and one pass).
    pub fn log_density_by_square(&self, resolution: f64) -> Vec<f32> {
        self.log_density_row(resolution, self.sigma_hit)
    }

    /// log p by squared cell distance (as [`Self::log_density_by_square`]) at hit scale `sigma`.
    fn log_density_row(&self, resolution: f64, sigma: f64) -> Vec<f32> {
        (0..self.squares(resolution))
            .map(|k| self.log_density_with((k as f64).sqrt() * resolution, sigma) as f32)
            .collect()
    }

    /// log p of an end point at distance `d` (metres) from the nearest obstacle, for a
    /// reading at z = 0 (sigma_hit).
    pub fn log_density(&self, d: f64) -> f64 {
        self.log_density_with(d, self.sigma_hit)
    }

    /// log p of an end point at distance `d` of a reading `z` (the range law's sigma).
    pub fn log_density_at(&self, d: f64, z: f64) -> f64 {
        self.log_density_with(d, self.sigma_hit + self.sigma_hit_slope * z)
    }

    fn log_density_with(&self, d: f64, s: f64) -> f64 {
        let d = d.min(self.max_distance);
        let gauss = (-0.5 * (d / s) * (d / s)).exp() / (s * (2.0 * std::f64::consts::PI).sqrt());
        (self.z_hit * gauss + self.z_rand / self.max_range).ln()
    }
}

/// Distance in cells from each cell's centre to the nearest occupied cell's (exact).
fn occupied_distances(grid: &Grid) -> Vec<f32> {
    let spec = grid.spec();
    let occupied: Vec<bool> = grid
        .cells()
        .iter()
        .map(|c| *c == CellState::Occupied)
        .collect();
    distance_transform(&occupied, spec.width, spec.height)
}

/// A likelihood field: the log p table of one grid, bordered.
#[derive(Debug, Clone)]
pub struct LikelihoodField {
    params: FieldParams,
    spec: GridSpec,
    /// Width and height of the bordered table.
    cols: usize,
    rows: usize,
    /// Shared with a scan matcher's stack, whose first level it is (a copy was 6.5 MB a
    /// keyframe of laser odometry's local map).
    table: Arc<Vec<f32>>,
    /// Distance to the nearest occupied cell, metres, capped (unbordered): see [`Distance`].
    distance: Distance,
    /// The range law's field (None for one sigma_hit).
    law: Option<Law>,
}

/// Each cell's distance to the nearest occupied cell, metres, capped. A field of blocked cells
/// ([`LikelihoodField::of_blocked`]) keeps its squared cell distances and takes their roots
/// when first asked: matching reads only the table, and the roots (1.6 M square roots and
/// 6.4 MB written a FR079 keyframe of laser odometry's local map) took about 1 ms of the 6 a
/// keyframe's field and stack took on two threads.
#[derive(Debug, Clone)]
struct Distance {
    metres: OnceLock<Vec<f32>>,
    /// The squared distances in cells the metres are taken from (capped_squares', BEYOND past
    /// the reach), the cell size and the cap; None where the metres were given.
    squares: Option<(Vec<u16>, f32, f32)>,
}

impl Distance {
    fn of_metres(metres: Vec<f32>) -> Self {
        Distance {
            metres: OnceLock::from(metres),
            squares: None,
        }
    }

    fn metres(&self) -> &[f32] {
        self.metres.get_or_init(|| {
            let (squares, res, cap) = self
                .squares
                .as_ref()
                .expect("a Distance without its metres holds its squares");
            squares
                .par_iter()
                .map(|&q| (f32::from(q).sqrt() * res).min(*cap))
                .collect()
        })
    }
}

/// A cell scored by the uniform 1 / z_max in the range law's squares (an unknown cell, or
/// off the map, where the options say so).
const UNIFORM: u32 = u32::MAX;

/// Ratio of one range-law row's sigma to the last's: log p is interpolated linearly in
/// log sigma between rows, off by ln(STEP)^2 / 8 times its second derivative there, which is
/// largest (tens) where the Gaussian meets the uniform, 3-4 sigma out: about 2e-5 nats a beam
/// (1.01 was off by 9e-4 nats a scan of 40 beams against the exact density).
const STEP: f64 = 1.002;

/// Most entries of the range law's rows (f32): 1 GiB.
const MOST_ROW_ENTRIES: usize = 1 << 28;

/// The field of the range law: each bordered cell's squared distance in cells (capped at the
/// last square, or [`UNIFORM`]), and log p by square for sigma = sigma_hit STEP^b, b = 0, 1, ...
/// up to the sigma at max_range.
#[derive(Debug, Clone)]
struct Law {
    squares: Vec<u32>,
    per_row: usize,
    rows: Vec<f32>,
}

impl LikelihoodField {
    /// The field of `grid`: the exact distance transform of its occupied cells, capped at
    /// max_distance, turned into log p per cell.
    pub fn new(
        grid: &Grid,
        params: FieldParams,
        unknown: UnknownSpace,
        off_map: OffMapPoint,
    ) -> Result<Self> {
        params.validate()?;
        let spec = *grid.spec();
        let cells = occupied_distances(grid);
        let cap = params.max_distance as f32;
        let res = spec.resolution as f32;
        let distance: Vec<f32> = cells.iter().map(|&d| (d * res).min(cap)).collect();
        let uniform = (1.0 / params.max_range).ln() as f32;
        let border = match off_map {
            OffMapPoint::Far => params.log_density(params.max_distance) as f32,
            OffMapPoint::Uniform => uniform,
        };
        let by_square = params.log_density_by_square(spec.resolution);
        let far = *by_square.last().unwrap_or(&border);
        let (cols, rows) = (spec.width + 2, spec.height + 2);
        let law = (params.sigma_hit_slope > 0.0)
            .then(|| Law::new(grid, &params, &cells, unknown, off_map))
            .transpose()?;
        let mut table = vec![border; cols * rows];
        let stop = Interrupt::current();
        table
            .par_chunks_mut(cols)
            .skip(1)
            .take(spec.height)
            .enumerate()
            .try_for_each(|(j, line)| {
                stop.check()?;
                for i in 0..spec.width {
                    let k = j * spec.width + i;
                    let d = cells[k];
                    line[i + 1] = if unknown == UnknownSpace::Uniform
                        && grid.cells()[k] == CellState::Unknown
                    {
                        uniform
                    } else {
                        by_square
                            .get((d * d).round() as usize)
                            .copied()
                            .unwrap_or(far)
                    };
                }
                Ok(())
            })?;
        Ok(LikelihoodField {
            params,
            spec,
            cols,
            rows,
            table: Arc::new(table),
            distance: Distance::of_metres(distance),
            law,
        })
    }

    /// The field of a grid of `spec` whose `blocked` cells (row-major) are occupied and every
    /// other cell free, points off it scored as far ([`OffMapPoint::Far`]): the table equal to
    /// [`Self::new`]'s on that grid, its distances from [`capped_squares`] out to where log p
    /// is flat (equal to its far value in f32; at 0.95 / 0.05 and sigma 3 cm, from 7 sigma),
    /// and capped there instead of at max_distance; so that a scan-to-scan match's local
    /// grid is not put through the whole exact transform (on FR079's 360-beam scans it was 5
    /// ms of a 20 ms match; the flat reach, 12 cells at 2 cm, is half the 26 of max_distance's
    /// 0.5 m). One sigma_hit only; the exact transform where the flat reach is more than
    /// [`MOST_REACH`] cells.
    pub fn of_blocked(spec: GridSpec, blocked: &[bool], params: FieldParams) -> Result<Self> {
        params.validate()?;
        check_len("blocked", blocked, spec.len())?;
        if params.sigma_hit_slope > 0.0 {
            return Err(Error::invalid(
                "sigma_hit_slope",
                "expected 0 for a field of cells",
            ));
        }
        let by_square = params.log_density_by_square(spec.resolution);
        let far = *by_square.last().expect("squares() is at least 2");
        // The squares below the first from which log p is `far` need their exact distance.
        let flat = by_square
            .iter()
            .rposition(|&v| v != far)
            .map_or(0, |k| k + 1);
        let reach = (flat as f64).sqrt().ceil() as usize;
        if reach > MOST_REACH {
            let codes: Vec<u8> = blocked.iter().map(|&b| u8::from(b)).collect();
            let grid = Grid::from_codes(spec, &codes)?;
            return Self::new(&grid, params, UnknownSpace::Free, OffMapPoint::Far);
        }
        let squares = capped_squares(blocked, spec.width, spec.height, reach);
        // Every square at or past `flat` (BEYOND included) reads `far`: one lookup, no branch.
        let lookup: Vec<f32> = by_square[..flat].iter().copied().chain([far]).collect();
        let (cols, rows) = (spec.width + 2, spec.height + 2);
        let mut table = vec![far; cols * rows];
        table[cols..]
            .par_chunks_mut(cols)
            .zip(squares.par_chunks(spec.width))
            .for_each(|(line, sq)| {
                for (v, &q) in line[1..=spec.width].iter_mut().zip(sq) {
                    *v = lookup[usize::from(q).min(flat)];
                }
            });
        let res = spec.resolution as f32;
        let cap = (params.max_distance as f32).min(reach as f32 * res);
        let distance = Distance {
            metres: OnceLock::new(),
            squares: Some((squares, res, cap)),
        };
        Ok(LikelihoodField {
            params,
            spec,
            cols,
            rows,
            table: Arc::new(table),
            distance,
            law: None,
        })
    }

    /// Whether the field is the range law's (sigma grows with the reading).
    pub fn has_range_law(&self) -> bool {
        self.law.is_some()
    }

    /// The model's parameters.
    pub fn params(&self) -> &FieldParams {
        &self.params
    }

    /// The grid's geometry.
    pub fn spec(&self) -> &GridSpec {
        &self.spec
    }

    /// The largest log p: an end point on an obstacle.
    pub fn peak(&self) -> f64 {
        self.params.log_density(0.0)
    }

    /// The log p table, bordered: (height + 2) rows of (width + 2), row 0 at the bottom.
    pub fn table(&self) -> (&[f32], usize, usize) {
        (&self.table, self.cols, self.rows)
    }

    /// The table itself, shared (a scan matcher's stack takes it as its first level).
    pub(crate) fn shared_table(&self) -> Arc<Vec<f32>> {
        Arc::clone(&self.table)
    }

    /// Distance (metres, capped) from each cell's centre to the nearest occupied cell's.
    pub fn distance(&self) -> &[f32] {
        self.distance.metres()
    }

    /// End points `(ex, ey)` in the sensor frame, in cells, of the readings to score: max-range
    /// (and beyond), NaN and negative readings are left out, as [PR] Table 6.3 skips z_max.
    pub fn scan_points(&self, angles: &[f64], ranges: &[f64]) -> Result<ScanPoints> {
        check_len("ranges", ranges, angles.len())?;
        let inv = 1.0 / self.spec.resolution;
        let (mut x, mut y) = (Vec::new(), Vec::new());
        for (&a, &z) in angles.iter().zip(ranges) {
            if z.is_finite() && z >= 0.0 && z < self.params.max_range && a.is_finite() {
                x.push((z * a.cos() * inv) as f32);
                y.push((z * a.sin() * inv) as f32);
            }
        }
        Ok(self.with_rows(ScanPoints {
            x,
            y,
            ..ScanPoints::default()
        }))
    }

    /// `points` with each point's range-law rows (its range from the sensor), where the field
    /// is the range law's.
    fn with_rows(&self, mut points: ScanPoints) -> ScanPoints {
        if let Some(law) = &self.law {
            let res = self.spec.resolution;
            for (&x, &y) in points.x.iter().zip(&points.y) {
                let z = f64::from(x).hypot(f64::from(y)) * res;
                points.rows.push(law.row_of(&self.params, z));
            }
        }
        points
    }

    /// End points given in the sensor frame in metres (`xs`, `ys`), as the kernels read them:
    /// for sensors whose beams do not share an origin (a sonar ring's axes). Non-finite
    /// points are left out.
    pub fn points(&self, xs: &[f64], ys: &[f64]) -> Result<ScanPoints> {
        check_len("ys", ys, xs.len())?;
        let inv = 1.0 / self.spec.resolution;
        let keep = xs
            .iter()
            .zip(ys)
            .filter(|(x, y)| x.is_finite() && y.is_finite());
        let (x, y) = keep
            .map(|(x, y)| ((x * inv) as f32, (y * inv) as f32))
            .unzip();
        Ok(self.with_rows(ScanPoints {
            x,
            y,
            ..ScanPoints::default()
        }))
    }

    /// Sum of log p over a scan's end points for each robot pose `(N, 3)` (nearest cell),
    /// `sensor_pose` composed; NaN for a non-finite pose.
    pub fn score(
        &self,
        points: &ScanPoints,
        poses: &[f64],
        sensor_pose: Pose2,
        out: &mut [f64],
    ) -> Result<()> {
        let kernel = Kernel::detect();
        let (mount_sin, mount_cos) = sensor_pose.theta.sin_cos();
        let stop = Interrupt::current();
        // Blocks of poses per task: a pose of 60 beams is too little work to schedule alone.
        out.par_iter_mut()
            .enumerate()
            .with_min_len(512)
            .try_for_each(|(n, o)| {
                stop.check()?;
                let (x, y, theta) = (poses[3 * n], poses[3 * n + 1], poses[3 * n + 2]);
                if !(x.is_finite() && y.is_finite() && theta.is_finite()) {
                    *o = f64::NAN;
                    return Ok(());
                }
                // One sin_cos per pose: the mount's rotation by the angle-sum formulas (trig was
                // most of a pose's time next to the vector loop over its beams).
                let (s, c) = theta.sin_cos();
                let sx = x + c * sensor_pose.x - s * sensor_pose.y;
                let sy = y + s * sensor_pose.x + c * sensor_pose.y;
                let (cos, sin) = (c * mount_cos - s * mount_sin, s * mount_cos + c * mount_sin);
                let frame = self.frame(sx, sy, cos, sin);
                *o = match &self.law {
                    Some(law) => law.sum(&self.view(), points, frame, &self.params),
                    None => kernel.sum(&self.view(), points, frame),
                };
                Ok(())
            })
    }

    /// The kernels' frame: the sensor's position (x, y) in the bordered table's cell units and
    /// the cosine and sine of its heading.
    fn frame(&self, x: f64, y: f64, cos: f64, sin: f64) -> [f32; 4] {
        let inv = 1.0 / self.spec.resolution;
        [
            ((x - self.spec.origin_x) * inv + 1.0) as f32,
            ((y - self.spec.origin_y) * inv + 1.0) as f32,
            cos as f32,
            sin as f32,
        ]
    }

    /// The bordered table as the scoring kernels read it.
    fn view(&self) -> Table<'_> {
        Table {
            values: &self.table,
            cols: self.cols,
            rows: self.rows,
        }
    }

    /// Sum of log p over a scan's end points at one robot pose with bilinear interpolation
    /// between cell centres, and its gradient with respect to the pose (x, y, theta).
    pub fn value_gradient(
        &self,
        points: &ScanPoints,
        pose: Pose2,
        sensor_pose: Pose2,
    ) -> (f64, [f64; 3]) {
        let (mut value, mut grad) = (0.0, [0.0; 3]);
        self.for_each_point(points, pose, sensor_pose, |v, g| {
            value += v;
            for (total, d) in grad.iter_mut().zip(g) {
                *total += d;
            }
        });
        (value, grad)
    }

    /// Each end point's bilinear log p at robot pose `pose` and its gradient with respect to
    /// the pose (x, y in metres, theta in radians), the mount composed: the one place of the
    /// chain rule that the gradient and the Gauss-Newton refinement share.
    pub fn for_each_point(
        &self,
        points: &ScanPoints,
        pose: Pose2,
        sensor_pose: Pose2,
        mut f: impl FnMut(f64, [f64; 3]),
    ) {
        let p = pose.compose(&sensor_pose);
        let inv = 1.0 / self.spec.resolution;
        let (c, s) = (p.theta.cos(), p.theta.sin());
        let (px, py) = (
            (p.x - self.spec.origin_x) * inv + 1.0,
            (p.y - self.spec.origin_y) * inv + 1.0,
        );
        // d(sensor)/d(robot theta), in cells: the mount's offset rotates with the robot.
        let (mx, my) = (
            (-pose.theta.sin() * sensor_pose.x - pose.theta.cos() * sensor_pose.y) * inv,
            (pose.theta.cos() * sensor_pose.x - pose.theta.sin() * sensor_pose.y) * inv,
        );
        for (&ex, &ey) in points.x.iter().zip(&points.y) {
            let (ex, ey) = (f64::from(ex), f64::from(ey));
            let (rx, ry) = (c * ex - s * ey, s * ex + c * ey);
            let (v, du, dv) = self.bilinear(px + rx, py + ry);
            // Cells to metres: d/dx = inv d/du.
            f(v, [du * inv, dv * inv, du * (-ry + mx) + dv * (rx + my)]);
        }
    }

    /// Bilinear value between cell centres at (gx, gy) (bordered cell units) and its partial
    /// derivatives in cell units.
    pub fn bilinear(&self, gx: f64, gy: f64) -> (f64, f64, f64) {
        let (u, v) = (gx - 0.5, gy - 0.5);
        let max_i = (self.cols - 2) as f64;
        let max_j = (self.rows - 2) as f64;
        let (i0, j0) = (u.floor().clamp(0.0, max_i), v.floor().clamp(0.0, max_j));
        let (a, b) = ((u - i0).clamp(0.0, 1.0), (v - j0).clamp(0.0, 1.0));
        let k = j0 as usize * self.cols + i0 as usize;
        let at = |k: usize| f64::from(self.table[k]);
        let (f00, f10, f01, f11) = (at(k), at(k + 1), at(k + self.cols), at(k + self.cols + 1));
        let value =
            (1.0 - a) * (1.0 - b) * f00 + a * (1.0 - b) * f10 + (1.0 - a) * b * f01 + a * b * f11;
        let du = (1.0 - b) * (f10 - f00) + b * (f11 - f01);
        let dv = (1.0 - a) * (f01 - f00) + a * (f11 - f10);
        (value, du, dv)
    }
}

impl Law {
    /// The range law's squares of `grid` (exact cell distances `cells`) and rows.
    fn new(
        grid: &Grid,
        params: &FieldParams,
        cells: &[f32],
        unknown: UnknownSpace,
        off_map: OffMapPoint,
    ) -> Result<Law> {
        let spec = grid.spec();
        let per_row = params.squares(spec.resolution);
        let top = params.sigma_hit + params.sigma_hit_slope * params.max_range;
        let count = ((top / params.sigma_hit).ln() / STEP.ln()).ceil() as usize + 2;
        if count.saturating_mul(per_row) > MOST_ROW_ENTRIES {
            let text = format!(
                "{}: {count} rows of {per_row} squared distances exceed {MOST_ROW_ENTRIES} \
                 entries (a coarser grid, a smaller max_distance or slope)",
                params.sigma_hit_slope
            );
            return Err(Error::invalid("sigma_hit_slope", text));
        }
        let rows: Vec<f32> = (0..count)
            .into_par_iter()
            .flat_map_iter(|b| {
                let sigma = params.sigma_hit * STEP.powi(b as i32);
                params.log_density_row(spec.resolution, sigma)
            })
            .collect();
        let border = match off_map {
            OffMapPoint::Far => (per_row - 1) as u32,
            OffMapPoint::Uniform => UNIFORM,
        };
        let (cols, height) = (spec.width + 2, spec.height + 2);
        let mut squares = vec![border; cols * height];
        for j in 0..spec.height {
            for i in 0..spec.width {
                let k = j * spec.width + i;
                let d = cells[k];
                let uniform =
                    unknown == UnknownSpace::Uniform && grid.cells()[k] == CellState::Unknown;
                squares[(j + 1) * cols + i + 1] = if uniform {
                    UNIFORM
                } else {
                    ((d * d).round() as usize).min(per_row - 1) as u32
                };
            }
        }
        Ok(Law {
            squares,
            per_row,
            rows,
        })
    }

    /// Where a reading of range `z` reads its log p: the row below its sigma and the weight
    /// of the row above (linear in log sigma).
    fn row_of(&self, params: &FieldParams, z: f64) -> (u32, f32) {
        let ratio = (params.sigma_hit + params.sigma_hit_slope * z) / params.sigma_hit;
        let at = (ratio.ln() / STEP.ln()).max(0.0);
        let last = (self.rows.len() / self.per_row - 2) as f64;
        let b = at.floor().min(last);
        (b as u32, (at - b).min(1.0) as f32)
    }

    /// Sum of log p at the cells of `points` in `frame` (as the kernels' sums), each point
    /// at its own sigma.
    fn sum(&self, table: &Table, points: &ScanPoints, frame: [f32; 4], p: &FieldParams) -> f64 {
        let [px, py, c, s] = frame;
        let uniform = -p.max_range.ln();
        let mut total = 0.0;
        for k in 0..points.x.len() {
            let (ex, ey) = (points.x[k], points.y[k]);
            let cell = table.index(px + c * ex - s * ey, py + s * ex + c * ey);
            let sq = self.squares[cell];
            total += if sq == UNIFORM {
                uniform
            } else {
                let (b, w) = points.rows[k];
                let at = b as usize * self.per_row + sq as usize;
                let (lo, hi) = (self.rows[at], self.rows[at + self.per_row]);
                f64::from(lo + w * (hi - lo))
            };
        }
        total
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn room() -> Grid {
        // 12 x 9 cells of 0.5 m: a wall along column 10, one unknown cell at (2, 2).
        let spec = GridSpec::new(12, 9, 0.5, -1.0, 2.0).unwrap();
        let codes: Vec<u8> = (0..spec.len())
            .map(|k| match (k % 12, k / 12) {
                (10, _) => 1,
                (2, 2) => 2,
                _ => 0,
            })
            .collect();
        Grid::from_codes(spec, &codes).unwrap()
    }

    fn params() -> FieldParams {
        FieldParams {
            z_hit: 0.8,
            z_rand: 0.2,
            sigma_hit: 0.4,
            sigma_hit_slope: 0.0,
            max_range: 10.0,
            max_distance: 2.0,
        }
    }

    #[test]
    fn field_of_blocked_cells_equals_the_field_of_their_grid() {
        let mut rng = crate::testing::Uniform::new(5);
        for (w, h, res, max_distance) in
            [(40, 31, 0.02, 0.5), (25, 60, 0.05, 0.12), (7, 9, 0.5, 2.0)]
        {
            let spec = GridSpec::new(w, h, res, -0.3, 1.7).unwrap();
            let grid = crate::testing::cluttered(spec, 0.01, &mut rng);
            let blocked: Vec<bool> = grid
                .cells()
                .iter()
                .map(|c| *c == CellState::Occupied)
                .collect();
            let params = FieldParams {
                max_distance,
                sigma_hit: 0.03,
                ..params()
            };
            let want =
                LikelihoodField::new(&grid, params, UnknownSpace::Free, OffMapPoint::Far).unwrap();
            let got = LikelihoodField::of_blocked(spec, &blocked, params).unwrap();
            assert_eq!(got.table(), want.table());
            // The distances: equal out to where log p is flat, at least that far beyond.
            let flat = got.distance().iter().copied().fold(0.0f32, f32::max);
            assert!(flat > 0.0);
            for (&g, &w) in got.distance().iter().zip(want.distance()) {
                assert!(g == w || (g == flat && w >= flat), "{g} vs {w}");
            }
        }
    }

    #[test]
    fn field_values_equal_brute_force() {
        let grid = room();
        for unknown in [UnknownSpace::Free, UnknownSpace::Uniform] {
            let f = LikelihoodField::new(&grid, params(), unknown, OffMapPoint::Far).unwrap();
            let (table, cols, _) = f.table();
            for j in 0..9 {
                for i in 0..12 {
                    // Brute force: the nearest wall cell's centre is in column 10.
                    let d = ((10.0 - i as f64).abs() * 0.5).min(2.0);
                    let want = if unknown == UnknownSpace::Uniform && (i, j) == (2, 2) {
                        (0.1f64).ln()
                    } else {
                        params().log_density(d)
                    };
                    let got = f64::from(table[(j + 1) * cols + i + 1]);
                    assert!((got - want).abs() < 1e-5, "({i}, {j}): {got} vs {want}");
                }
            }
        }
    }

    #[test]
    fn range_law_scores_each_end_point_at_its_own_sigma() {
        // The law's sum against brute force: each end point's cell, its distance to the wall
        // in column 10, log p at sigma_hit + slope z; unknown and off-map cells uniform.
        let law = FieldParams {
            sigma_hit: 0.1,
            sigma_hit_slope: 0.05,
            ..params()
        };
        let grid = room();
        let f =
            LikelihoodField::new(&grid, law, UnknownSpace::Uniform, OffMapPoint::Uniform).unwrap();
        assert!(f.has_range_law());
        let angles: Vec<f64> = (0..40).map(|k| -2.0 + 0.1 * k as f64).collect();
        let ranges: Vec<f64> = (0..40).map(|k| 0.2 + 0.16 * k as f64).collect();
        let pts = f.scan_points(&angles, &ranges).unwrap();
        let pose = Pose2::new(1.13, 3.41, 0.37);
        let mut got = [0.0];
        f.score(
            &pts,
            &[pose.x, pose.y, pose.theta],
            Pose2::new(0.0, 0.0, 0.0),
            &mut got,
        )
        .unwrap();
        let mut want = 0.0;
        for (a, z) in angles.iter().zip(&ranges) {
            let (x, y) = (
                pose.x + z * (pose.theta + a).cos(),
                pose.y + z * (pose.theta + a).sin(),
            );
            let (i, j) = (((x + 1.0) / 0.5).floor(), ((y - 2.0) / 0.5).floor());
            want += if !(0.0..12.0).contains(&i) || !(0.0..9.0).contains(&j) || (i, j) == (2.0, 2.0)
            {
                -(10.0f64).ln()
            } else {
                law.log_density_at(((10.0 - i).abs() * 0.5).min(2.0), *z)
            };
        }
        assert!((got[0] - want).abs() < 1e-3, "{} vs {want}", got[0]);
        // Slope 0 is the constant field, to the table's f32.
        let flat = LikelihoodField::new(&grid, params(), UnknownSpace::Free, OffMapPoint::Far);
        assert!(!flat.unwrap().has_range_law());
    }

    #[test]
    fn gradient_equals_finite_differences() {
        let f =
            LikelihoodField::new(&room(), params(), UnknownSpace::Free, OffMapPoint::Far).unwrap();
        let angles: Vec<f64> = (0..20).map(|k| -1.0 + 0.1 * k as f64).collect();
        let ranges = vec![2.3; 20];
        let pts = f.scan_points(&angles, &ranges).unwrap();
        let mount = Pose2::new(0.1, -0.05, 0.2);
        let pose = Pose2::new(1.13, 3.41, 0.37);
        let (_, g) = f.value_gradient(&pts, pose, mount);
        let h = 1e-6;
        for (k, d) in [[h, 0.0, 0.0], [0.0, h, 0.0], [0.0, 0.0, h]]
            .iter()
            .enumerate()
        {
            let plus = Pose2::new(pose.x + d[0], pose.y + d[1], pose.theta + d[2]);
            let minus = Pose2::new(pose.x - d[0], pose.y - d[1], pose.theta - d[2]);
            let fd = (f.value_gradient(&pts, plus, mount).0
                - f.value_gradient(&pts, minus, mount).0)
                / (2.0 * h);
            assert!(
                (fd - g[k]).abs() < 1e-4 * (1.0 + fd.abs()),
                "d{k}: {fd} vs {}",
                g[k]
            );
        }
    }

    #[test]
    fn every_kernel_gives_the_scalar_sum() {
        let f =
            LikelihoodField::new(&room(), params(), UnknownSpace::Free, OffMapPoint::Far).unwrap();
        let angles: Vec<f64> = (0..53).map(|k| -2.6 + 0.1 * k as f64).collect();
        let ranges: Vec<f64> = (0..53).map(|k| 0.3 + 0.07 * k as f64).collect();
        let pts = f.scan_points(&angles, &ranges).unwrap();
        for pose in [Pose2::new(1.13, 3.41, 0.37), Pose2::new(-8.0, 30.0, 2.0)] {
            let frame = f.frame(pose.x, pose.y, pose.theta.cos(), pose.theta.sin());
            let want = kernel::sum_scalar(&f.view(), &pts, frame, 0);
            #[cfg(target_arch = "x86_64")]
            {
                if std::arch::is_x86_feature_detected!("avx2") {
                    let got = unsafe { kernel::sum_avx2(&f.view(), &pts, frame) };
                    assert!((got - want).abs() < 1e-3, "avx2 {got} vs {want}");
                }
                if std::arch::is_x86_feature_detected!("avx512f") {
                    let got = unsafe { kernel::sum_avx512(&f.view(), &pts, frame) };
                    assert!((got - want).abs() < 1e-3, "avx512 {got} vs {want}");
                }
            }
        }
    }
}
