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

use rayon::prelude::*;

use super::{check_bins, Obstacles, RayCast, Start};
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
    /// Slice s holds `zs[starts[s]..starts[s + 1]]`, sorted.
    starts: Vec<u32>,
    zs: Vec<f32>,
}

impl Bin {
    fn slice(&self, v: f64) -> Option<&[f32]> {
        let s = (v - self.v_min).floor();
        if s < 0.0 || s as usize + 1 >= self.starts.len() {
            return None;
        }
        let s = s as usize;
        Some(&self.zs[self.starts[s] as usize..self.starts[s + 1] as usize])
    }
}

/// The CDDT of an [`Obstacles`] view.
#[derive(Debug, Clone)]
pub struct Cddt {
    obstacles: Obstacles,
    bins: Vec<Bin>,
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
                Ok(build_bin(theta, &edges, &spec, pruned))
            })
            .collect::<Result<_>>()?;
        Ok(Cddt {
            obstacles,
            bins: built,
        })
    }

    /// Entries stored over all bins (the transform's size).
    pub fn entries(&self) -> usize {
        self.bins.iter().map(|b| b.zs.len()).sum()
    }

    /// Range in cells from (gx, gy) at heading theta, or None if no stored obstacle lies ahead.
    fn lookup(&self, gx: f64, gy: f64, theta: f64) -> Option<f64> {
        let n = self.bins.len() as i64;
        let k = ((theta * n as f64 / std::f64::consts::PI).round() as i64).rem_euclid(2 * n);
        let (bin, forward) = (&self.bins[(k % n) as usize], k < n);
        let u0 = gx * bin.cos + gy * bin.sin;
        let zs = bin.slice(-gx * bin.sin + gy * bin.cos)?;
        let at = zs.partition_point(|&u| f64::from(u) < u0);
        if forward {
            zs.get(at).map(|&u| (f64::from(u) - bin.half - u0).max(0.0))
        } else {
            let before = zs.partition_point(|&u| f64::from(u) <= u0);
            before
                .checked_sub(1)
                .map(|i| (u0 - f64::from(zs[i]) - bin.half).max(0.0))
        }
    }
}

fn build_bin(angle: f64, edges: &[(f64, f64)], spec: &crate::grid::GridSpec, pruned: bool) -> Bin {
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
