//! Ray casting on occupancy grids: the expected range z* of a beam ("Determine expected distances
//! by ray-tracing. Expected distances can be pre-processed", lecture slide "Summary Beam-based
//! Model"). Every method implements [`RayCast`] on an [`Obstacles`] view of a grid:
//!
//! - [`exact::Exact`]: Amanatides-Woo traversal, the reference;
//! - [`bresenham::Bresenham`]: cell-centre Bresenham, as nav2_amcl's `map_calc_range`;
//! - [`marching::Marching`]: ray marching on the exact distance transform;
//! - [`cddt::Cddt`]: compressed directional distance transform, plain and pruned;
//! - [`lut::Lut`]: a precomputed (x, y, theta) table.
//!
//! [`cast_poses`] and [`cast_rays`] run any of them over a batch, in parallel.

pub mod bresenham;
pub mod cddt;
pub mod exact;
pub mod lut;
pub mod marching;
pub mod traversal;

use rayon::prelude::*;

use crate::error::{check_len, Error, Result};
use crate::geometry::Pose2;
use crate::grid::{CellState, Grid, GridSpec};
use crate::interrupt::Interrupt;

/// What an unknown cell is to a ray.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unknown {
    /// Unknown cells stop rays (nav2_amcl's choice).
    Occupied,
    /// Rays pass through unknown cells.
    Free,
}

/// What leaving the map means.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum OffMap {
    /// Nothing is out there: a ray that leaves the map returns `max_range`.
    MaxRange,
    /// The map's border is a wall: a ray ends where it leaves the map, and starts at 0 outside.
    Hit,
}

/// A grid as ray casters see it: which cells stop a ray, how far rays go, what the border is.
#[derive(Debug, Clone)]
pub struct Obstacles {
    spec: GridSpec,
    blocked: Vec<bool>,
    max_range: f64,
    off_map: OffMap,
}

impl Obstacles {
    /// The view of `grid` under the given policies; `max_range` in metres, > 0.
    pub fn new(grid: &Grid, max_range: f64, unknown: Unknown, off_map: OffMap) -> Result<Self> {
        if !(max_range.is_finite() && max_range > 0.0) {
            return Err(Error::invalid(
                "max_range",
                format!("{max_range}; expected a positive finite range in metres"),
            ));
        }
        let blocked = grid
            .cells()
            .iter()
            .map(|c| {
                *c == CellState::Occupied
                    || (*c == CellState::Unknown && unknown == Unknown::Occupied)
            })
            .collect();
        Ok(Obstacles {
            spec: *grid.spec(),
            blocked,
            max_range,
            off_map,
        })
    }

    /// Size and placement of the grid.
    pub fn spec(&self) -> &GridSpec {
        &self.spec
    }

    /// Row-major mask of the cells that stop rays.
    pub fn blocked(&self) -> &[bool] {
        &self.blocked
    }

    /// Longest range returned, metres.
    pub fn max_range(&self) -> f64 {
        self.max_range
    }

    /// Bytes held by the view (its blocked mask).
    pub fn bytes(&self) -> usize {
        self.blocked.len()
    }

    /// The border policy.
    pub fn off_map(&self) -> OffMap {
        self.off_map
    }

    /// Whether cell (i, j) stops rays; cells off the map follow the border policy.
    pub fn is_blocked(&self, i: i64, j: i64) -> bool {
        if self.contains(i, j) {
            self.blocked[self.spec.index(i as usize, j as usize)]
        } else {
            self.off_map == OffMap::Hit
        }
    }

    /// Whether the cell holding grid position (gx, gy) is on the map and blocked: the first
    /// check of every caster, before any trigonometry (most random whole-map rays stop here).
    pub fn starts_blocked(&self, gx: f64, gy: f64) -> bool {
        self.spec
            .cell_at(gx, gy)
            .is_some_and(|(i, j)| self.blocked[self.spec.index(i, j)])
    }

    /// Whether cell (i, j) lies on the map.
    pub fn contains(&self, i: i64, j: i64) -> bool {
        self.spec.contains(i, j)
    }

    /// The interval `[t_in, t_out]` (grid units) in which the ray from grid position (gx, gy)
    /// along unit (dx, dy) lies inside the map rectangle, or None if it never does (slab method).
    pub fn clip(&self, gx: f64, gy: f64, dx: f64, dy: f64) -> Option<(f64, f64)> {
        let (mut t_in, mut t_out) = (0.0f64, f64::INFINITY);
        for (p, d, size) in [
            (gx, dx, self.spec.width as f64),
            (gy, dy, self.spec.height as f64),
        ] {
            if d == 0.0 {
                if p < 0.0 || p >= size {
                    return None;
                }
            } else {
                let (a, b) = ((0.0 - p) / d, (size - p) / d);
                t_in = t_in.max(a.min(b));
                t_out = t_out.min(a.max(b));
            }
        }
        (t_in <= t_out).then_some((t_in, t_out))
    }
}

/// Checks a heading-bin count (cddt, pcddt, lut): at least one.
pub fn check_bins(theta_bins: usize) -> Result<()> {
    if theta_bins == 0 {
        Err(Error::invalid(
            "theta_bins",
            "0; expected at least 1 heading bin",
        ))
    } else {
        Ok(())
    }
}

/// A ray on the grid, once the cases every method answers alike are settled
/// ([`Obstacles::start`]): grid position, unit direction, the interval `[t_in, t_out]` in which it
/// lies on the map, and the longest range, all in cells.
#[derive(Debug, Clone, Copy)]
pub struct GridRay {
    /// Start, in grid units.
    pub gx: f64,
    /// Start, in grid units.
    pub gy: f64,
    /// Unit direction.
    pub dx: f64,
    /// Unit direction.
    pub dy: f64,
    /// Distance at which the ray enters the map (0 when it starts on it).
    pub t_in: f64,
    /// Distance at which it leaves the map.
    pub t_out: f64,
    /// `max_range` in cells.
    pub max_t: f64,
}

/// How a cast begins: answered already, or a ray to follow.
#[derive(Debug, Clone, Copy)]
pub enum Start {
    /// The range in metres: NaN for a non-finite input, 0 in a blocked cell or outside a walled
    /// map, `max_range` for a ray that never meets the map.
    Done(f64),
    /// A ray that meets the map with its start unblocked.
    Ray(GridRay),
}

impl Obstacles {
    /// Settles the cases common to every method: non-finite input, a blocked start, a start off
    /// the map (by the border policy); otherwise the ray clipped to the map.
    pub fn start(&self, x: f64, y: f64, theta: f64) -> Start {
        if !(x.is_finite() && y.is_finite() && theta.is_finite()) {
            return Start::Done(f64::NAN);
        }
        let (gx, gy) = self.spec.world_to_grid(x, y);
        if self.starts_blocked(gx, gy) {
            return Start::Done(0.0);
        }
        self.start_unblocked(gx, gy, theta.cos(), theta.sin())
    }

    /// [`Obstacles::start`] past its first checks, for a caller that made them: finite input
    /// at grid position (gx, gy), not in a blocked cell, along unit direction (dx, dy).
    pub fn start_unblocked(&self, gx: f64, gy: f64, dx: f64, dy: f64) -> Start {
        match (self.clip(gx, gy, dx, dy), self.off_map) {
            (None, OffMap::Hit) => Start::Done(0.0),
            (None, OffMap::MaxRange) => Start::Done(self.max_range),
            (Some((t_in, _)), OffMap::Hit) if t_in > 0.0 => Start::Done(0.0),
            (Some((t_in, t_out)), _) => {
                let max_t = self.max_cells();
                Start::Ray(GridRay {
                    gx,
                    gy,
                    dx,
                    dy,
                    t_in,
                    t_out,
                    max_t,
                })
            }
        }
    }

    /// `max_range` in cells, rounded down where needed so that it does not come back above
    /// `max_range` in metres (found by fuzzing: 50 m at some resolutions read 50.00000000000001;
    /// every caster's range is at most this many cells times the resolution).
    pub fn max_cells(&self) -> f64 {
        let mut cells = self.max_range / self.spec.resolution;
        while cells * self.spec.resolution > self.max_range {
            cells = cells.next_down();
        }
        cells
    }

    /// Range in cells of a ray that met nothing on the map: the border, or `max_range`.
    pub fn miss(&self, ray: &GridRay) -> f64 {
        match self.off_map {
            OffMap::Hit => ray.t_out.min(ray.max_t),
            OffMap::MaxRange => ray.max_t,
        }
    }
}

/// A ray-casting method.
pub trait RayCast: Sync + Send {
    /// Range in metres from world point (x, y) along world heading `theta` to the first blocked
    /// cell, at most `max_range`; 0 when (x, y) is in a blocked cell; NaN for a non-finite input.
    fn cast(&self, x: f64, y: f64, theta: f64) -> f64;

    /// Bytes of memory the caster holds (its grid view and any pre-processing).
    fn bytes(&self) -> usize;

    /// Casts the rays of a flat `(M, 3)` slice into `out` (M values); methods whose cost is
    /// memory latency override it to overlap their loads.
    fn cast_many(&self, rays: &[f64], out: &mut [f64]) {
        for (value, ray) in out.iter_mut().zip(rays.chunks_exact(3)) {
            *value = self.cast(ray[0], ray[1], ray[2]);
        }
    }

    /// The caster as its own type, for loops fused with one method (the beam model's table
    /// mode with the lookup table): a downcast instead of a method naming every such type here.
    fn as_any(&self) -> &dyn std::any::Any;

    /// The view whose [`Obstacles::start`] this method's `cast` begins with, if it does; a
    /// scan from a blocked cell is then settled once instead of beam by beam.
    fn standard_start(&self) -> Option<&Obstacles> {
        None
    }

    /// Casts the beams of one scan, bearings `angles` from sensor pose (x, y, theta), into
    /// `out`; methods whose beams from one origin share work override it.
    fn cast_scan(&self, x: f64, y: f64, theta: f64, angles: &[f64], out: &mut [f64]) {
        if let Some(obs) = self.standard_start() {
            if obs.blocked_scan(x, y, theta, angles, out) {
                return;
            }
        }
        for (value, a) in out.iter_mut().zip(angles) {
            *value = self.cast(x, y, theta + a);
        }
    }
}

impl Obstacles {
    /// Settles a whole scan whose origin is in a blocked cell (every range 0, as
    /// [`Obstacles::start`] would say beam by beam); false, leaving `out` alone, otherwise. A
    /// cloud of poses spread over a map has most of them in walls or unknown space.
    pub fn blocked_scan(
        &self,
        x: f64,
        y: f64,
        theta: f64,
        angles: &[f64],
        out: &mut [f64],
    ) -> bool {
        let finite = x.is_finite() && y.is_finite() && theta.is_finite();
        let (gx, gy) = self.spec.world_to_grid(x, y);
        if finite && self.starts_blocked(gx, gy) && angles.iter().all(|a| a.is_finite()) {
            out.iter_mut().for_each(|v| *v = 0.0);
            return true;
        }
        false
    }
}

/// Rays in batches of this many per parallel task: large enough to amortise scheduling (and
/// the size of `Lut::cast_many`'s key buffer on the stack).
pub(crate) const CHUNK: usize = 2048;

/// Ranges `(N, K)` of K beams (bearings `angles` in the sensor frame) from N robot poses, the
/// sensor's mounting pose composed first. NaN in a pose gives NaN ranges for that pose.
pub fn cast_poses(
    caster: &dyn RayCast,
    poses: &[f64],
    angles: &[f64],
    sensor_pose: Pose2,
    out: &mut [f64],
) -> Result<()> {
    if !poses.len().is_multiple_of(3) {
        return Err(Error::invalid(
            "poses",
            format!("expected an (N, 3) array, got {} values", poses.len()),
        ));
    }
    let k = angles.len();
    check_len("out", out, poses.len() / 3 * k)?;
    if k == 0 {
        return Ok(());
    }
    let stop = Interrupt::current();
    out.par_chunks_mut(k).enumerate().try_for_each(|(n, row)| {
        stop.check()?;
        let sensor = Pose2::from_slice(&poses[3 * n..3 * n + 3]).compose(&sensor_pose);
        caster.cast_scan(sensor.x, sensor.y, sensor.theta, angles, row);
        Ok(())
    })
}

/// Ranges `(M,)` of M arbitrary rays `(x, y, theta)`; NaN in a ray gives NaN.
pub fn cast_rays(caster: &dyn RayCast, rays: &[f64], out: &mut [f64]) -> Result<()> {
    if !rays.len().is_multiple_of(3) {
        return Err(Error::invalid(
            "rays",
            format!("expected an (M, 3) array, got {} values", rays.len()),
        ));
    }
    check_len("out", out, rays.len() / 3)?;
    let stop = Interrupt::current();
    out.par_chunks_mut(CHUNK)
        .zip(rays.par_chunks(3 * CHUNK))
        .try_for_each(|(o, r)| {
            stop.check()?;
            caster.cast_many(r, o);
            Ok(())
        })
}

/// Starts loading the cache line of `data[i]` without waiting for it (a hint: out of range or
/// off x86_64 it does nothing). A load in a loop holds its place in the processor's window until
/// the line arrives, so a batch of random loads from a table larger than the caches keeps only
/// as many in flight as that window has room for; a prefetch retires at once.
#[inline(always)]
pub(crate) fn prefetch<T>(data: &[T], i: usize) {
    #[cfg(target_arch = "x86_64")]
    if let Some(item) = data.get(i) {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        // SAFETY: a prefetch reads nothing architecturally and never faults; the pointer is
        // to an element of `data`.
        unsafe { _mm_prefetch::<_MM_HINT_T0>((item as *const T).cast::<i8>()) };
    }
}

/// Asks the kernel to back `data` with huge pages (transparent huge pages in `madvise` mode):
/// the random reads of large tables then miss the TLB far less. Advice only: nothing changes
/// where the kernel has none to give, or off Linux.
pub(crate) fn advise_huge<T>(data: &mut [T]) {
    #[cfg(target_os = "linux")]
    {
        const HUGE: usize = 2 << 20;
        let start = data.as_mut_ptr() as usize;
        let end = start + std::mem::size_of_val(data);
        let (first, last) = (start.div_ceil(HUGE) * HUGE, end / HUGE * HUGE);
        if last > first {
            // SAFETY: the range lies inside `data`'s allocation; MADV_HUGEPAGE changes how its
            // pages are backed, never their contents.
            unsafe {
                libc::madvise(
                    first as *mut libc::c_void,
                    last - first,
                    libc::MADV_HUGEPAGE,
                );
            }
        }
    }
}
