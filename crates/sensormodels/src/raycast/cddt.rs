//! Compressed directional distance transform (Walsh & Karaman 2017, "CDDT: Fast Approximate 2D
//! Ray Casting for Accelerated Localization"), plain and pruned.
//!
//! Headings are split into `bins` over [0, pi); a bin serves its heading and the opposite one.
//! For bin angle a, the map is seen in rotated coordinates u (along a) and v (across it), and
//! cut into slices one cell wide in v. Each slice keeps the sorted u of the centres of the blocked
//! cells whose footprint crosses it. A ray's range is then one binary search in its slice: the
//! first centre ahead of the origin, less half the cell's extent along the ray. Only blocked
//! cells next to an unblocked cell (or the map border) are stored: the others can never be hit
//! first from free space. The pruned form also drops every entry whose neighbours on both sides
//! of its slice are within one cell's extent, i.e. inside a solid run.
//!
//! Deviation from exact casting: the ray runs along the bin's angle (an error of up to
//! pi / (2 bins) in heading) and the slice model places an obstacle at its centre's projection
//! minus half its extent, so ranges are approximate; the benchmark prints the error.

use std::f64::consts::FRAC_PI_2;

use rayon::prelude::*;

use super::{check_bins, prefetch, Obstacles, OffMap, RayCast, Start};
use crate::error::{Error, Result};
use crate::interrupt::Interrupt;

/// One heading bin: its rotation and its slices.
#[derive(Debug, Clone)]
struct Bin {
    cos: f64,
    sin: f64,
    /// Smallest v over the map's corners: slice s covers v in [v_min + s, v_min + s + 1).
    v_min: f64,
    /// Half a cell's extent along the bin's direction: (|cos| + |sin|) / 2.
    half: f64,
    /// The map edges (x = 0, x = width, y = 0, y = height) that no ray of the bin heading
    /// along its angle can reach first, at +inf, the others at 0: see [`Cddt::edge`].
    behind: [f64; 4],
    /// Slice s holds `zs[starts[s]..starts[s + 1]]`, sorted.
    starts: Vec<u32>,
    zs: Vec<f32>,
}

impl Bin {
    /// The slice holding v, or `NO_SLICE` off the slices.
    fn slice(&self, v: f64) -> u32 {
        let s = (v - self.v_min).floor();
        if s < 0.0 || s as usize + 1 >= self.starts.len() {
            return NO_SLICE;
        }
        s as u32
    }

    /// The entries `zs[lo..hi]` of slice `s` (none for `NO_SLICE`).
    fn bounds(&self, s: u32) -> (u32, u32) {
        if s == NO_SLICE {
            return (0, 0);
        }
        (self.starts[s as usize], self.starts[s as usize + 1])
    }
}

/// The CDDT of an [`Obstacles`] view.
#[derive(Debug, Clone)]
pub struct Cddt {
    obstacles: Obstacles,
    bins: Vec<Bin>,
    /// `max_range` in cells.
    max_t: f64,
    /// 1 / (2 bins), for [`Cddt::bin_of`].
    inv_two_bins: f64,
}

/// Bytes a transform may need at its peak, over `bins` headings: per heading its slices (a
/// u32 start and, while built, an empty list of 24 bytes each; at most width + height + 2 of
/// them) and each edge cell in at most two slices (an f32 each).
pub fn estimate_bytes(edges: usize, spec: &crate::grid::GridSpec, bins: usize) -> u64 {
    let slices = (spec.width + spec.height + 2) as u64;
    bins as u64 * (slices * (4 + 24) + 2 * edges as u64 * 4)
}

/// Whether a blocked cell touches an unblocked cell or the border (4-neighbourhood).
fn is_edge(obs: &Obstacles, i: i64, j: i64) -> bool {
    [(1, 0), (-1, 0), (0, 1), (0, -1)].iter().any(|(di, dj)| {
        let (a, b) = (i + di, j + dj);
        !obs.contains(a, b) || !obs.is_blocked(a, b)
    })
}

impl Cddt {
    /// Builds the transform with `bins` heading bins over [0, pi); `pruned` drops run interiors.
    /// Refuses, saying what it needs, where [`estimate_bytes`] exceeds `memory_limit`.
    pub fn new(obstacles: Obstacles, bins: usize, pruned: bool, memory_limit: u64) -> Result<Self> {
        check_bins(bins)?;
        let spec = *obstacles.spec();
        let edges: Vec<(f64, f64)> = (0..spec.len())
            .filter(|&k| obstacles.blocked()[k])
            .map(|k| ((k % spec.width) as i64, (k / spec.width) as i64))
            .filter(|&(i, j)| is_edge(&obstacles, i, j))
            .map(|(i, j)| (i as f64 + 0.5, j as f64 + 0.5))
            .collect();
        let need = estimate_bytes(edges.len(), &spec, bins);
        if need > memory_limit {
            return Err(Error::invalid(
                "memory_limit",
                format!(
                    "the transform would need up to {:.1} MB ({} edge cells x {bins} headings), \
                     above the limit of {:.1} MB",
                    need as f64 / 1e6,
                    edges.len(),
                    memory_limit as f64 / 1e6
                ),
            ));
        }
        let stop = Interrupt::current();
        let built = (0..bins)
            .into_par_iter()
            .map(|b| {
                stop.check()?;
                let theta = b as f64 * std::f64::consts::PI / bins as f64;
                Ok(build_bin(theta, bins, &edges, &spec, pruned))
            })
            .collect::<Result<_>>()?;
        Ok(Cddt {
            max_t: obstacles.max_cells(),
            inv_two_bins: 0.5 / bins as f64,
            obstacles,
            bins: built,
        })
    }

    /// Entries stored over all bins (the transform's size).
    pub fn entries(&self) -> usize {
        self.bins.iter().map(|b| b.zs.len()).sum()
    }

    /// The bin of a finite heading, and whether the ray runs along the bin's angle (forward)
    /// or against it: heading k pi / bins, k rounded and wrapped to [0, 2 bins). In floating
    /// point: integer division by the run-time bin count is a slow instruction on every
    /// cast's path, and integers below 2^53 are exact in floating point. Far from zero the
    /// product alone loses the bin (see `Lut::heading_in_bins`), so there the angle is first
    /// reduced to [0, 2 pi).
    fn bin_of(&self, theta: f64) -> (usize, bool) {
        self.unkey(self.key_of(theta))
    }

    /// [`Cddt::bin_of`] as one number: the wrapped k in [0, 2 bins), forward below `bins`.
    fn key_of(&self, theta: f64) -> u32 {
        let n = self.bins.len() as f64;
        let theta = if theta.abs() < NEAR {
            theta
        } else {
            theta.rem_euclid(std::f64::consts::TAU)
        };
        let k = (theta * n / std::f64::consts::PI).round();
        let mut w = k - 2.0 * n * (k * self.inv_two_bins).floor();
        if w < 0.0 {
            w += 2.0 * n;
        } else if w >= 2.0 * n {
            w -= 2.0 * n;
        }
        w as u32
    }

    /// The bin and direction of a key of [`Cddt::key_of`].
    fn unkey(&self, key: u32) -> (usize, bool) {
        let n = self.bins.len();
        let w = key as usize;
        if w < n {
            (w, true)
        } else {
            (w - n, false)
        }
    }

    /// Where the ray from (gx, gy) at heading theta looks: its bin's direction and slice.
    fn query(&self, gx: f64, gy: f64, theta: f64) -> Query {
        self.query_in(self.bin_of(theta), gx, gy)
    }

    /// [`Cddt::query`] in bin `b`, forward or not (the bin of its heading).
    fn query_in(&self, (b, forward): (usize, bool), gx: f64, gy: f64) -> Query {
        let bin = &self.bins[b];
        Query {
            bin: b as u32,
            forward,
            u0: gx * bin.cos + gy * bin.sin,
            slice: bin.slice(-gx * bin.sin + gy * bin.cos),
        }
    }

    /// The entries of the query's slice, `zs[lo..hi]` of its bin.
    fn bounds(&self, q: &Query) -> (u32, u32) {
        self.bins[q.bin as usize].bounds(q.slice)
    }

    /// The first step of the search of `q` in `zs[lo..hi]`: the half that holds its answer,
    /// where `search` gives what it gives on the whole.
    fn halve(&self, q: &Query, (lo, hi): (u32, u32)) -> (u32, u32) {
        if hi - lo < 2 {
            return (lo, hi);
        }
        let mid = lo + (hi - lo) / 2;
        let u = f64::from(self.bins[q.bin as usize].zs[mid as usize]);
        let right = if q.forward { u < q.u0 } else { u <= q.u0 };
        // Forward: entries below mid are all < u0 when zs[mid] < u0 (the answer is at or after
        // mid + 1); else the answer is at or before mid. Backward alike with <=, keeping mid
        // as the candidate "last <= u0".
        match (q.forward, right) {
            (true, true) => (mid + 1, hi),
            (true, false) => (lo, mid + 1),
            (false, true) => (mid, hi),
            (false, false) => (lo, mid),
        }
    }

    /// Starts loading the middle entry of `zs[lo..hi]`, the next step's read.
    fn prefetch_middle(&self, q: &Query, (lo, hi): (u32, u32)) {
        if hi > lo {
            prefetch(&self.bins[q.bin as usize].zs, (lo + (hi - lo) / 2) as usize);
        }
    }

    /// The search of a query in its slice's entries `zs[lo..hi]`: range in cells to the first
    /// stored obstacle ahead, or None.
    fn search(&self, q: &Query, (lo, hi): (u32, u32)) -> Option<f64> {
        let bin = &self.bins[q.bin as usize];
        let zs = &bin.zs[lo as usize..hi as usize];
        // One search a ray, for its own direction (the slice's first entry ahead or last behind).
        if q.forward {
            let at = zs.partition_point(|&u| f64::from(u) < q.u0);
            zs.get(at)
                .map(|&u| (f64::from(u) - bin.half - q.u0).max(0.0))
        } else {
            let before = zs.partition_point(|&u| f64::from(u) <= q.u0);
            before
                .checked_sub(1)
                .map(|i| (q.u0 - f64::from(zs[i]) - bin.half).max(0.0))
        }
    }

    /// Range in cells from (gx, gy) at heading theta, or None if no stored obstacle lies ahead.
    fn lookup(&self, gx: f64, gy: f64, theta: f64) -> Option<f64> {
        let q = self.query(gx, gy, theta);
        self.search(&q, self.bounds(&q))
    }

    /// A ray of `cast` that starts in a free cell of the map (most rays), ready for its
    /// search: the query and the distance to the map's nearest edge. `Err(Some(0))` in a
    /// blocked cell; `Err(None)` for the rays `cast` settles on its full path.
    fn on_map(&self, x: f64, y: f64, theta: f64) -> OnMap {
        let (gx, gy, edge) = self.origin(x, y, theta)?;
        Ok((self.query(gx, gy, theta), edge))
    }

    /// [`Cddt::on_map`] before the query: the start's grid position and the distance to the
    /// map's nearest edge.
    fn origin(
        &self,
        x: f64,
        y: f64,
        theta: f64,
    ) -> std::result::Result<(f64, f64, f64), Option<f64>> {
        let spec = self.obstacles.spec();
        let (gx, gy) = spec.world_to_grid(x, y);
        let (i, j) = spec.cell_at(gx, gy).ok_or(None)?;
        if !theta.is_finite() {
            return Err(None);
        }
        if self.obstacles.blocked()[spec.index(i, j)] {
            return Err(Some(0.0));
        }
        let edge = gx
            .min(gy)
            .min(spec.width as f64 - gx)
            .min(spec.height as f64 - gy);
        Ok((gx, gy, edge))
    }

    /// A distance (cells) within which a ray of query `q` from (gx, gy) stays on the map: the
    /// nearest of the edges it heads for, as a unit direction takes at least as long to reach
    /// an edge as the distance to it; in floating point too, the clip's quotient of that
    /// distance by a component at most 1 rounding to no less. The edges it cannot head for
    /// follow from its bin's angle (`Bin::behind`); the heading must be below [`NEAR`].
    fn edge(&self, gx: f64, gy: f64, q: &Query) -> f64 {
        let spec = self.obstacles.spec();
        let [x0, xw, y0, yh] = self.bins[q.bin as usize].behind;
        let [x0, xw, y0, yh] = if q.forward {
            [x0, xw, y0, yh]
        } else {
            [xw, x0, yh, y0]
        };
        (gx + x0)
            .min(spec.width as f64 - gx + xw)
            .min(gy + y0)
            .min(spec.height as f64 - gy + yh)
    }

    /// The answer of [`RayCast::cast`] from an on-map start's search, without trigonometry: a
    /// range nearer than the map's nearest edge lies on the map whatever the heading, and where
    /// rays that leave the map end at `max_range`, neither a ray that meets nothing nor one
    /// whose obstacle lies at or past `max_range` needs the clip (it ends at `max_range` on the
    /// map or off it). None where the clip decides ([`Cddt::clipped`] then answers).
    fn finish(&self, found: Option<f64>, edge: f64) -> Option<f64> {
        let unclipped = self.obstacles.off_map() == OffMap::MaxRange;
        let cells = match found {
            Some(t) if t <= edge || (unclipped && t >= self.max_t) => t,
            None if unclipped => f64::INFINITY,
            _ => return None,
        };
        Some(cells.min(self.max_t) * self.obstacles.spec().resolution)
    }

    /// The answer of [`RayCast::cast`] for a ray from a free cell of the map whose search `q`
    /// found `found` and whose clip decides: [`Cddt::finish`]'s within the edges the ray heads
    /// for (most of the rays that reach past the nearest edge head away from it), else
    /// [`Cddt::cast_full`]'s, whose ray starts where this one does (t_in 0) and so searches the
    /// same slice again: the search is reused (58 % of range_libc's particle scenario on
    /// basement_hallways reached past the nearest edge).
    fn clipped(&self, (x, y, theta): (f64, f64, f64), q: &Query, found: Option<f64>) -> f64 {
        let (gx, gy) = self.obstacles.spec().world_to_grid(x, y);
        if theta.abs() < NEAR {
            if let Some(range) = self.finish(found, self.edge(gx, gy, q)) {
                return range;
            }
        }
        let ray = match self
            .obstacles
            .start_unblocked(gx, gy, theta.cos(), theta.sin())
        {
            Start::Done(range) => return range,
            Start::Ray(ray) => ray,
        };
        let cells = match found {
            Some(t) if ray.t_in + t <= ray.t_out => ray.t_in + t,
            _ => self.obstacles.miss(&ray),
        };
        cells.min(ray.max_t) * self.obstacles.spec().resolution
    }

    /// [`RayCast::cast`] past the on-map shortcut: through [`Obstacles::start`] and the clip.
    fn cast_full(&self, x: f64, y: f64, theta: f64) -> f64 {
        let ray = match self.obstacles.start(x, y, theta) {
            Start::Done(range) => return range,
            Start::Ray(ray) => ray,
        };
        let (sx, sy) = (ray.gx + ray.t_in * ray.dx, ray.gy + ray.t_in * ray.dy);
        let (i, j) = (sx.floor() as i64, sy.floor() as i64);
        let cells = if self.obstacles.contains(i, j) && self.obstacles.is_blocked(i, j) {
            ray.t_in // entering the map into a blocked cell
        } else {
            match self.lookup(sx, sy, theta) {
                Some(t) if ray.t_in + t <= ray.t_out => ray.t_in + t,
                _ => self.obstacles.miss(&ray),
            }
        };
        cells.min(ray.max_t) * self.obstacles.spec().resolution
    }
}

/// A ray's lookup: its bin, direction within the bin, position along the bin's direction, and
/// its slice.
#[derive(Debug, Clone, Copy)]
struct Query {
    bin: u32,
    forward: bool,
    u0: f64,
    slice: u32,
}

/// The searches of a batch are halved pass by pass (see `cast_queries`) until each has at most
/// this many entries left: 16 f32, one cache line (two where unaligned), read at once.
const LINE: u32 = 16;

/// The slice of a point beyond a bin's slices.
const NO_SLICE: u32 = u32::MAX;

/// [`Cddt::cast_scan`]'s key of a beam whose heading is not finite (keys are below 2 bins).
const NOT_FINITE: u32 = u32::MAX - 1;

/// Headings below this in magnitude (radians) are binned as they are; beyond it they are
/// first reduced to [0, 2 pi) (see [`Cddt::bin_of`]), which can move them far from their bin.
const NEAR: f64 = 1e6;

/// A key no beam has, before a scan's first beam.
const NO_KEY: u32 = u32::MAX;

/// `Bin::behind` of the bin of direction (cos, sin), one of `bins`. A heading binned there is
/// within half a bin of its angle (and rounding, far below 1e-6 rad for headings under
/// [`NEAR`]): its direction's components have the bin's signs where those are farther than
/// that from zero.
fn behind(cos: f64, sin: f64, bins: usize) -> [f64; 4] {
    let reach = (FRAC_PI_2 / bins as f64 + 1e-6).min(FRAC_PI_2).sin();
    let inf = |c: bool| if c { f64::INFINITY } else { 0.0 };
    if reach < 1.0 {
        [
            inf(cos > reach),
            inf(cos < -reach),
            inf(sin > reach),
            inf(sin < -reach),
        ]
    } else {
        [0.0; 4]
    }
}

/// The bin at `angle`, one of `bins`.
fn build_bin(
    angle: f64,
    bins: usize,
    edges: &[(f64, f64)],
    spec: &crate::grid::GridSpec,
    pruned: bool,
) -> Bin {
    let (sin, cos) = angle.sin_cos();
    let half = 0.5 * (cos.abs() + sin.abs());
    let (w, h) = (spec.width as f64, spec.height as f64);
    let corners_v = [0.0, w * -sin, h * cos, -w * sin + h * cos];
    let v_min = corners_v.iter().copied().fold(f64::INFINITY, f64::min);
    let v_max = corners_v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let slices = (v_max - v_min).ceil() as usize + 1;
    let mut lists: Vec<Vec<f32>> = vec![Vec::new(); slices];
    for &(x, y) in edges {
        let (u, v) = (x * cos + y * sin, -x * sin + y * cos);
        let first = ((v - half - v_min).floor().max(0.0)) as usize;
        let last = ((v + half - v_min).floor() as usize).min(slices - 1);
        for list in &mut lists[first..=last] {
            list.push(u as f32);
        }
    }
    let mut starts = Vec::with_capacity(slices + 1);
    let mut zs = Vec::new();
    for mut list in lists {
        list.sort_unstable_by(f32::total_cmp);
        starts.push(zs.len() as u32);
        if pruned {
            let extent = (2.0 * half) as f32 + 1e-4;
            let n = list.len();
            zs.extend(
                (0..n)
                    .filter(|&k| {
                        let gap_before = k == 0 || list[k] - list[k - 1] > extent;
                        let gap_after = k + 1 == n || list[k + 1] - list[k] > extent;
                        gap_before || gap_after
                    })
                    .map(|k| list[k]),
            );
        } else {
            zs.extend(list);
        }
    }
    starts.push(zs.len() as u32);
    Bin {
        cos,
        sin,
        v_min,
        half,
        behind: behind(cos, sin, bins),
        starts,
        zs,
    }
}

impl RayCast for Cddt {
    fn as_any(&self) -> &dyn std::any::Any {
        self
    }

    fn standard_start(&self) -> Option<&Obstacles> {
        Some(&self.obstacles)
    }

    fn bytes(&self) -> usize {
        self.obstacles.bytes()
            + self
                .bins
                .iter()
                .map(|b| 4 * (b.zs.len() + b.starts.len()))
                .sum::<usize>()
    }

    fn cast(&self, x: f64, y: f64, theta: f64) -> f64 {
        match self.on_map(x, y, theta) {
            Ok((q, edge)) => {
                let found = self.search(&q, self.bounds(&q));
                self.finish(found, edge)
                    .unwrap_or_else(|| self.clipped((x, y, theta), &q, found))
            }
            Err(answer) => answer.unwrap_or_else(|| self.cast_full(x, y, theta)),
        }
    }

    /// A scan's beams through the passes of `cast_many`, the origin's cell read once and one
    /// search for each run of beams in the same bin and direction: they share its slice and
    /// its answer, and a scan's beams are denser than the bins (range_libc's scenario: 360
    /// beams over 216 bin directions; a UST-10LX: 1,081 beams over 162 in its 270 degrees).
    fn cast_scan(&self, x: f64, y: f64, theta: f64, angles: &[f64], out: &mut [f64]) {
        if self.obstacles.blocked_scan(x, y, theta, angles, out) {
            return;
        }
        let Ok((gx, gy, edge)) = self.origin(x, y, theta) else {
            for (value, a) in out.iter_mut().zip(angles) {
                *value = self.cast(x, y, theta + a);
            }
            return;
        };
        // Every beam's key first, then the runs without a branch on whether a beam starts one:
        // with beams about as dense as the bins that is a coin toss, and each miss stalled the
        // keys' long chains of arithmetic in flight behind it.
        let keys: Vec<u32> = angles
            .iter()
            .map(|a| {
                let heading = theta + a;
                if heading.is_finite() {
                    self.key_of(heading)
                } else {
                    NOT_FINITE
                }
            })
            .collect();
        let mut run_keys = vec![0u32; keys.len()];
        let (mut count, mut last) = (0, NO_KEY);
        let run_of: Vec<usize> = keys
            .iter()
            .map(|&key| {
                count += usize::from(key != last);
                run_keys[count - 1] = key;
                last = key;
                count - 1
            })
            .collect();
        let runs: Vec<OnMap> = run_keys[..count]
            .iter()
            .map(|&key| match key {
                NOT_FINITE => Err(None),
                _ => Ok((self.query_in(self.unkey(key), gx, gy), edge)),
            })
            .collect();
        let found = self.searches(&runs);
        for ((value, a), r) in out.iter_mut().zip(angles).zip(run_of) {
            *value = self.answer(&runs[r], found[r], || (x, y, theta + a));
        }
    }

    /// `cast` of a batch of rays through the passes of [`Cddt::searches`], each start
    /// cell's blocked flag prefetched first: `on_map` waited on it (65 % of its time).
    fn cast_many(&self, rays: &[f64], out: &mut [f64]) {
        let spec = self.obstacles.spec();
        for r in rays.chunks_exact(3) {
            let (gx, gy) = spec.world_to_grid(r[0], r[1]);
            if let Some((i, j)) = spec.cell_at(gx, gy) {
                prefetch(self.obstacles.blocked(), spec.index(i, j));
            }
        }
        let queries: Vec<_> = rays
            .chunks_exact(3)
            .map(|r| self.on_map(r[0], r[1], r[2]))
            .collect();
        let found = self.searches(&queries);
        for (k, (value, q)) in out.iter_mut().zip(&queries).enumerate() {
            *value = self.answer(q, found[k], || {
                (rays[3 * k], rays[3 * k + 1], rays[3 * k + 2])
            });
        }
    }
}

impl Cddt {
    /// The searches of a batch's rays, each ray's [`Cddt::on_map`] (None for a ray settled
    /// without one), in passes: the slice bounds of every query, then halving steps of every
    /// search until each has a cache line of entries left (`LINE`), then the rest. The bounds
    /// and the entries are random loads from tables larger than the caches; one ray at a time
    /// waits for each in turn, where a pass of independent loads keeps many in flight (1.6-1.9x
    /// the one-by-one loop on basement_hallways). Each pass is preceded by a pass of
    /// prefetches of the lines it reads: the loads alone filled the processor's window
    /// (1.5-2.1x on 1e6 rays of basement_hallways against one halving and no prefetch; the
    /// benchmark's rays, both policies, in one process).
    fn searches(&self, queries: &[OnMap]) -> Vec<Option<f64>> {
        let mut bounds = self.slice_bounds(queries);
        self.narrow(queries, &mut bounds);
        queries
            .iter()
            .zip(bounds)
            .map(|(q, b)| q.as_ref().ok().and_then(|(q, _)| self.search(q, b)))
            .collect()
    }

    /// The answer of a ray from its [`Cddt::on_map`] and its search `found`; `ray()` is its
    /// (x, y, theta), for the rays the shortcut cannot answer.
    fn answer(&self, q: &OnMap, found: Option<f64>, ray: impl FnOnce() -> (f64, f64, f64)) -> f64 {
        match q {
            Ok((q, edge)) => self
                .finish(found, *edge)
                .unwrap_or_else(|| self.clipped(ray(), q, found)),
            Err(answer) => answer.unwrap_or_else(|| {
                let (x, y, theta) = ray();
                self.cast_full(x, y, theta)
            }),
        }
    }

    /// Every query's slice bounds (none for a ray settled without a search), the slices'
    /// starts prefetched in a pass first.
    fn slice_bounds(&self, queries: &[OnMap]) -> Vec<(u32, u32)> {
        for (q, _) in queries.iter().flatten() {
            if q.slice != NO_SLICE {
                prefetch(&self.bins[q.bin as usize].starts, q.slice as usize);
            }
        }
        queries
            .iter()
            .map(|q| q.as_ref().map_or((0, 0), |(q, _)| self.bounds(q)))
            .collect()
    }

    /// Halves the searches `bounds` pass by pass until each has at most `LINE` entries left,
    /// the middle entries a pass reads prefetched in a pass before it; then prefetches the
    /// lines left to each search.
    fn narrow(&self, queries: &[OnMap], bounds: &mut [(u32, u32)]) {
        let mut wide: Vec<usize> = (0..bounds.len())
            .filter(|&k| queries[k].is_ok() && bounds[k].1 - bounds[k].0 > LINE)
            .collect();
        while !wide.is_empty() {
            for &k in &wide {
                if let Ok((q, _)) = &queries[k] {
                    self.prefetch_middle(q, bounds[k]);
                }
            }
            for &k in &wide {
                if let Ok((q, _)) = &queries[k] {
                    bounds[k] = self.halve(q, bounds[k]);
                }
            }
            wide.retain(|&k| bounds[k].1 - bounds[k].0 > LINE);
        }
        for (b, q) in bounds.iter().zip(queries) {
            if let (Ok((q, _)), true) = (q, b.1 > b.0) {
                let zs = &self.bins[q.bin as usize].zs;
                prefetch(zs, b.0 as usize);
                prefetch(zs, b.1 as usize - 1);
            }
        }
    }
}

/// What [`Cddt::on_map`] makes of a ray.
type OnMap = std::result::Result<(Query, f64), Option<f64>>;

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::{Grid, GridSpec};
    use crate::raycast::Unknown;
    use crate::testing::{cluttered, Uniform};

    /// The on-map shortcut, the batch passes and the scans give `cast_full`'s answer to the
    /// bit: rays from free, blocked and off-map starts, along and against every bin, both
    /// border policies, non-finite and far-from-zero headings.
    #[test]
    fn shortcut_and_batch_agree_with_the_full_path() {
        // Sparse clutter, and dense clutter whose slices hold many times `LINE` entries (the
        // batch's searches then take several halving passes).
        for density in [0.04, 0.45] {
            agree_with_the_full_path(density);
        }
    }

    fn agree_with_the_full_path(density: f64) {
        let mut random = Uniform::new(99);
        let grid = cluttered(
            GridSpec::new(60, 45, 0.1, -1.0, 2.0).unwrap(),
            density,
            &mut random,
        );
        let mut next = || random.next();
        let mut rays = Vec::new();
        for k in 0..3000 {
            let (x, y) = (-1.5 + 7.0 * next(), 1.5 + 5.5 * next());
            let theta = match k % 50 {
                0 => f64::NAN,
                1 => 1e9 * next(),
                _ => 20.0 * next() - 10.0,
            };
            rays.extend([x, y, theta]);
        }
        for off_map in [OffMap::MaxRange, OffMap::Hit] {
            for pruned in [false, true] {
                let obs = Obstacles::new(&grid, 2.5, Unknown::Free, off_map).unwrap();
                let cddt = Cddt::new(obs, 36, pruned, u64::MAX).unwrap();
                let longest = cddt
                    .bins
                    .iter()
                    .flat_map(|b| b.starts.windows(2))
                    .map(|w| w[1] - w[0]);
                if density > 0.4 && !pruned {
                    assert!(
                        longest.max().unwrap() > 2 * LINE,
                        "no slice longer than 2 LINE"
                    );
                }
                let mut many = vec![0.0; rays.len() / 3];
                cddt.cast_many(&rays, &mut many);
                let mut shortcuts = 0;
                for (r, got) in rays.chunks_exact(3).zip(&many) {
                    let full = cddt.cast_full(r[0], r[1], r[2]);
                    let one = cddt.cast(r[0], r[1], r[2]);
                    assert_eq!(one.to_bits(), full.to_bits(), "ray {r:?}: {one} vs {full}");
                    assert_eq!(got.to_bits(), full.to_bits(), "ray {r:?}: {got} vs {full}");
                    shortcuts += usize::from(cddt.on_map(r[0], r[1], r[2]).is_ok());
                }
                // Fewer rays start free in the dense clutter.
                let least = if density < 0.1 { 1500 } else { 800 };
                assert!(shortcuts > least, "only {shortcuts} rays took the shortcut");
                // Beams sparser than the bins, and dense ones (about nine a bin, in runs that
                // share a search), with a bearing that is not finite.
                let sparse: Vec<f64> = (0..90).map(|k| -3.0 + 0.07 * k as f64).collect();
                let mut dense: Vec<f64> = (0..300).map(|k| -1.5 + 0.01 * k as f64).collect();
                dense[150] = f64::INFINITY;
                for angles in [sparse, dense] {
                    let mut scan = vec![0.0; angles.len()];
                    for r in rays.chunks_exact(3).take(300) {
                        cddt.cast_scan(r[0], r[1], r[2], &angles, &mut scan);
                        for (a, got) in angles.iter().zip(&scan) {
                            let full = cddt.cast_full(r[0], r[1], r[2] + a);
                            assert_eq!(got.to_bits(), full.to_bits(), "scan {r:?} + {a}");
                        }
                    }
                }
            }
        }
    }

    /// Rays within half a bin of the axes from near each edge of the map, where a bin's
    /// component is zero but for rounding and a heading's has either sign: the edges a ray
    /// can reach first (`Cddt::edge`) keep `cast_full`'s answer to the bit.
    #[test]
    fn rays_along_the_axes_agree_with_the_full_path() {
        use std::f64::consts::PI;
        let mut random = Uniform::new(3);
        let spec = GridSpec::new(60, 45, 0.1, -1.0, 2.0).unwrap();
        let grid = cluttered(spec, 0.05, &mut random);
        for bins in [2, 36, 37] {
            let half = PI / (2 * bins) as f64;
            let mut rays = Vec::new();
            for k in 0..4 {
                for f in [-0.999, -0.5, -0.01, 0.01, 0.5, 0.999] {
                    let theta = k as f64 * FRAC_PI_2 + f * half;
                    for _ in 0..40 {
                        // A point within half a cell of an edge, anywhere along it.
                        let (along, off) = (random.next(), 0.05 * random.next());
                        let (x, y) = match (random.next() * 4.0) as usize {
                            0 => (-1.0 + off, 2.0 + 4.5 * along),
                            1 => (5.0 - off, 2.0 + 4.5 * along),
                            2 => (-1.0 + 6.0 * along, 2.0 + off),
                            _ => (-1.0 + 6.0 * along, 6.5 - off),
                        };
                        rays.extend([x, y, theta]);
                    }
                }
            }
            for off_map in [OffMap::MaxRange, OffMap::Hit] {
                let obs = Obstacles::new(&grid, 10.0, Unknown::Free, off_map).unwrap();
                let cddt = Cddt::new(obs, bins, false, u64::MAX).unwrap();
                let mut many = vec![0.0; rays.len() / 3];
                cddt.cast_many(&rays, &mut many);
                for (r, got) in rays.chunks_exact(3).zip(&many) {
                    let full = cddt.cast_full(r[0], r[1], r[2]);
                    assert_eq!(got.to_bits(), full.to_bits(), "{bins} bins, ray {r:?}");
                    let mut one = [0.0];
                    cddt.cast_scan(r[0], r[1], 0.0, &[r[2]], &mut one);
                    assert_eq!(one[0].to_bits(), full.to_bits(), "{bins} bins, scan {r:?}");
                }
            }
        }
    }

    /// The floating-point bin equals the integer rounding and wrapping it replaces, at and
    /// beside every bin boundary, over several turns either way.
    #[test]
    fn bin_of_equals_integer_wrapping() {
        let grid = Grid::from_codes(GridSpec::new(4, 4, 0.1, 0.0, 0.0).unwrap(), &[0; 16]).unwrap();
        for bins in [1, 7, 36, 108] {
            let obs = Obstacles::new(&grid, 1.0, Unknown::Free, OffMap::MaxRange).unwrap();
            let cddt = Cddt::new(obs, bins, false, u64::MAX).unwrap();
            let n = bins as i64;
            for step in -8 * n..8 * n {
                let edge = (step as f64 + 0.5) * std::f64::consts::PI / n as f64;
                for theta in [
                    edge.next_down(),
                    edge,
                    edge.next_up(),
                    edge - 0.3 / n as f64,
                ] {
                    let k = ((theta * n as f64 / std::f64::consts::PI).round() as i64)
                        .rem_euclid(2 * n);
                    assert_eq!(cddt.bin_of(theta), ((k % n) as usize, k < n), "{theta}");
                }
            }
        }
    }
}
