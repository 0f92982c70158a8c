//! Ray marching on the exact distance transform ("sphere tracing" on a grid), with an exact
//! finish: the result equals the [`super::exact::Exact`] range.
//!
//! The distance transform gives, for each cell, the distance d between its centre and the
//! nearest blocked cell's centre. A point anywhere in that cell is then at least d - sqrt(2) from
//! any point of any blocked cell, so a step of d - sqrt(2) can never skip one. Far from obstacles
//! the ray advances by such steps; once it is within a couple of cells of an obstacle it walks
//! cell by cell (Amanatides-Woo) for a few cells, then marches on.
//! Batches (a scan's beams, a chunk of rays) run on [`batch`]: the same rule (a
//! jump of the safe radius d - sqrt(2), whole cells, wherever it is at least one cell), with the
//! exact walk's steps in between, several rays at a time and without branches.
//! Deviation from range_libc's ray marching: range_libc steps by d and stops below a threshold,
//! which can cut corners; the conservative step and exact finish trade a few steps for exactness.

mod avx512;
pub mod batch;
mod directions;
mod lanes;

use crate::distance::distance_transform;
use crate::raycast::exact::walk;
use crate::raycast::{Obstacles, RayCast, Start};
pub(crate) use lanes::{Bordered, BLOCKED, OFF_MAP};

/// Distance from any point of a cell to any point of a cell whose centres are d apart: >= d - this.
const CELL_SPAN: f64 = std::f64::consts::SQRT_2;
/// Walk cell by cell when the safe step would be shorter than this (cells).
const MIN_STEP: f64 = 1.0;
/// Cells walked exactly each time the ray comes near an obstacle.
const WALK: f64 = 3.0;

/// Ray marching on the distance transform of an [`Obstacles`] view.
#[derive(Debug, Clone)]
pub struct Marching {
    obstacles: Obstacles,
    distance: Vec<f32>,
    bordered: Bordered,
}

impl Marching {
    /// Builds the distance transform of the blocked cells (linear time, parallel).
    pub fn new(obstacles: Obstacles) -> Self {
        let spec = obstacles.spec();
        let distance = distance_transform(obstacles.blocked(), spec.width, spec.height);
        // A margin below the safe step keeps f32 rounding of the distance from reaching it.
        let radius = |k: usize| distance[k] - CELL_SPAN as f32 - 1e-3;
        let bordered = Bordered::with_radii(&obstacles, radius);
        Marching {
            obstacles,
            distance,
            bordered,
        }
    }

    /// The bordered byte grid of safe radii it marches on.
    pub(crate) fn bordered(&self) -> &Bordered {
        &self.bordered
    }

    /// The distance transform it marches on, in cells.
    pub fn distance(&self) -> &[f32] {
        &self.distance
    }

    fn safe_step(&self, i: i64, j: i64) -> f64 {
        let spec = self.obstacles.spec();
        f64::from(self.distance[spec.index(i as usize, j as usize)]) - CELL_SPAN
    }

    /// Range in cells, from the clipped start `t` (on the map) to at most `end` cells.
    fn march(&self, gx: f64, gy: f64, dx: f64, dy: f64, mut t: f64, end: f64) -> Option<f64> {
        let obs = &self.obstacles;
        let (w, h) = (obs.spec().width as i64 - 1, obs.spec().height as i64 - 1);
        while t < end {
            let (px, py) = (gx + t * dx, gy + t * dy);
            let (i, j) = (
                (px.floor() as i64).clamp(0, w),
                (py.floor() as i64).clamp(0, h),
            );
            let step = self.safe_step(i, j);
            if step >= MIN_STEP {
                t += step;
                continue;
            }
            // Near an obstacle: walk the next few cells exactly, then march on.
            let window = (end - t).min(WALK);
            if let Some(hit) = walk(obs, px, py, dx, dy, window) {
                return Some(t + hit);
            }
            t += window;
        }
        None
    }
}

impl RayCast for Marching {
    fn as_any(&self) -> &dyn std::any::Any {
        self
    }

    fn standard_start(&self) -> Option<&Obstacles> {
        Some(&self.obstacles)
    }

    fn bytes(&self) -> usize {
        self.obstacles.bytes() + 4 * self.distance.len() + self.bordered.bytes()
    }

    fn cast_many(&self, rays: &[f64], out: &mut [f64]) {
        self.bordered.cast_many(&self.obstacles, rays, out);
    }

    fn cast_scan(&self, x: f64, y: f64, theta: f64, angles: &[f64], out: &mut [f64]) {
        self.bordered
            .cast_scan(&self.obstacles, (x, y, theta), angles, out);
    }

    fn cast(&self, x: f64, y: f64, theta: f64) -> f64 {
        let ray = match self.obstacles.start(x, y, theta) {
            Start::Done(range) => return range,
            Start::Ray(ray) => ray,
        };
        let end = ray.t_out.min(ray.max_t);
        let cells = match self.march(ray.gx, ray.gy, ray.dx, ray.dy, ray.t_in, end) {
            Some(t) => t.min(ray.max_t),
            None => self.obstacles.miss(&ray),
        };
        cells * self.obstacles.spec().resolution
    }
}
