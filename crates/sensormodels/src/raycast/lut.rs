//! A precomputed table of ranges: for every unblocked cell and every one of `theta_bins`
//! headings, the exact range from the cell's centre (the cells and distances of
//! [`super::exact::Exact`]), quantised to u16. A query reads the entry of the cell holding its
//! origin and of its nearest heading.
//!
//! Blocked cells need no entry (their range is 0): the table holds the unblocked cells only,
//! with a per-cell index into it, and its size is estimated before anything is allocated and
//! refused above a memory budget. Deviation from exact casting: the origin moves to the cell
//! centre (up to 0.71 cell) and the heading to the nearest bin (up to pi / theta_bins), so the
//! error grows with the range; rays that start off the map are cast exactly.

use std::f64::consts::TAU;

use rayon::prelude::*;

use super::exact::Exact;
use super::marching::{Marching, BLOCKED as BLOCKED_CODE, OFF_MAP};
use super::traversal::Traversal;
use super::{check_bins, prefetch, Obstacles, OffMap, RayCast, CHUNK};
use crate::error::{check_len, Error, Result};
use crate::interrupt::Interrupt;

/// Cells per parallel task of the build: a block's entries (cells x headings u16) stay in L2.
const BUILD_BLOCK: usize = 1024;

/// One cell of a precomputed walk: its offset from the start cell in the bordered grid of
/// [`Marching`], and where the ray enters it.
#[derive(Debug, Clone, Copy)]
struct Step {
    offset: isize,
    t_enter: f64,
}

/// The cells a ray from a cell's centre at one heading crosses, as offsets from that cell: the
/// same for every cell (the start is always (0.5, 0.5) within it), so the build walks this list
/// instead of running a traversal per ray.
struct Walk {
    /// Ends with a step entered at infinity.
    steps: Vec<Step>,
    /// `after[k]`: the first step entered at `k` cells or later, for a jump of whole cells.
    after: Vec<u32>,
    /// 1 / direction per axis (infinite along an axis the ray does not move on).
    inv: (f64, f64),
}

impl Walk {
    fn new(angle: f64, reach: f64, stride: usize) -> Self {
        let (dx, dy) = (angle.cos(), angle.sin());
        let mut steps: Vec<Step> = Traversal::new(0.5, 0.5, dx, dy, reach)
            .map(|c| Step {
                offset: (c.i + c.j * stride as i64) as isize,
                t_enter: c.t_enter,
            })
            .collect();
        // The end: entered at infinity, so every walk stops there.
        steps.push(Step {
            offset: 0,
            t_enter: f64::INFINITY,
        });
        // Up to a jump of the largest radius from the last cell.
        let jumps = reach as usize + 2 + usize::from(u8::MAX);
        let mut after = Vec::with_capacity(jumps);
        let mut p = 0;
        for k in 0..jumps {
            while steps[p].t_enter < k as f64 {
                p += 1;
            }
            after.push(p as u32);
        }
        Walk {
            steps,
            after,
            inv: (1.0 / dx, 1.0 / dy),
        }
    }

    /// Distance (cells) from the centre of cell (i, j) to where the ray leaves a w x h map.
    fn exit(&self, i: usize, j: usize, w: usize, h: usize) -> f64 {
        let axis = |c: usize, n: usize, inv: f64| {
            let centre = c as f64 + 0.5;
            if inv > 0.0 {
                (n as f64 - centre) * inv
            } else {
                -centre * inv
            }
        };
        axis(i, w, self.inv.0).min(axis(j, h, self.inv.1))
    }

    /// One step of `ray`'s walk: its range (cells) once it has one. A free cell's byte is its
    /// safe radius r in whole cells (see [`Marching`]): no cell the ray enters within r of
    /// entering this one is blocked, so the walk goes on at the first step entered at r or
    /// later (the next step where r is 0). Branch-free but for the end: the byte decided
    /// between a step and a jump before, and that branch was unpredictable.
    #[inline(always)]
    fn advance(&self, codes: &[u8], ray: &mut Ray) -> Option<f64> {
        let step = self.steps[ray.p];
        if step.t_enter >= ray.end {
            return Some(ray.miss);
        }
        let code = codes[(ray.base as isize + step.offset) as usize];
        if code >= OFF_MAP {
            return Some(if code == BLOCKED_CODE {
                step.t_enter
            } else {
                ray.miss
            });
        }
        let k = (step.t_enter + f64::from(code)) as usize;
        ray.p = (self.after[k] as usize).max(ray.p + 1);
        None
    }
}

/// A ray of the build in flight: its table row, its cell's bordered index, where it leaves the
/// map or reaches the range limit (cells), its range if it meets nothing, and its walk's step.
#[derive(Debug, Clone, Copy)]
struct Ray {
    row: usize,
    base: usize,
    end: f64,
    miss: f64,
    p: usize,
}

/// Rays walked in turn: a walk is a chain of dependent loads (the jump's step, then the cell's
/// byte), so one ray at a time waits on each; several in turn overlap them (basement_hallways_5cm
/// with unknown cells free, 108 headings, one thread: 14.1 s of CPU with one ray at a time).
const LANES: usize = 8;

/// The ranges (cells) of `walk` from the rays `rays` yields, LANES in turn, each written with
/// `done(row, cells)`.
fn cast_all(
    walk: &Walk,
    codes: &[u8],
    mut rays: impl Iterator<Item = Ray>,
    mut done: impl FnMut(usize, f64),
) {
    let mut lanes: [Option<Ray>; LANES] = std::array::from_fn(|_| rays.next());
    while lanes.iter().any(Option::is_some) {
        for lane in &mut lanes {
            if let Some(ray) = lane {
                if let Some(cells) = walk.advance(codes, ray) {
                    done(ray.row, cells);
                    *lane = rays.next();
                }
            }
        }
    }
}

/// A zeroed table of `entries` and the padding entry of [`Lut::assemble`], allocated at once
/// (pushing the padding onto a full table copied it, 300 MB on basement_hallways, into a new
/// allocation of twice its size) and advised to huge pages before its first write: its random
/// reads missed the TLB on nearly every ray, and huge pages took 7-10 % off a cast
/// (basement_hallways, 108 headings, both policies; the build unchanged).
fn padded_table(entries: usize) -> Vec<u16> {
    let mut table = vec![0u16; entries + 1];
    super::advise_huge(&mut table);
    table
}

/// The index of every blocked cell: table row 0 is all zeros, so that a blocked start needs no
/// branch.
const BLOCKED: u32 = 0;

/// A (heading, cell) table of quantised ranges.
#[derive(Debug, Clone)]
pub struct Lut {
    exact: Exact,
    theta_bins: usize,
    quantum: f64,
    /// Per cell: its row in the table (0 for blocked cells).
    index: Vec<u32>,
    /// Cell-major: entry (row, bin) at `row * theta_bins + bin`.
    table: Vec<u16>,
    inv_resolution: f64,
    bins_per_radian: f64,
}

/// Bytes a table for `obstacles` with `theta_bins` headings needs: the u16 entries of the
/// unblocked cells (and of the blocked row), a u32 index per cell, the build's distance
/// transform and bordered grid (5 bytes a cell), and its walks (one a heading, at most two cells
/// and one jump entry per unit of [`walk_length`]).
pub fn estimate_bytes(obstacles: &Obstacles, theta_bins: usize) -> u64 {
    let free = obstacles.blocked().iter().filter(|b| !**b).count() as u64;
    let reach = walk_length(obstacles);
    let walk = (2.0 * reach + 2.0) as u64 * std::mem::size_of::<Step>() as u64
        + (reach + 257.0) as u64 * 4;
    (free + 1) * theta_bins as u64 * 2
        + obstacles.blocked().len() as u64 * 9
        + theta_bins as u64 * walk
}

/// How far (cells) a build walk goes: the range limit, but never past the map (width + height
/// cells take any ray from a cell off it): a 1,000 km limit on a small map walked 20 M cells a
/// heading.
fn walk_length(obstacles: &Obstacles) -> f64 {
    let spec = obstacles.spec();
    let max_t = obstacles.max_range() / spec.resolution;
    max_t.min((spec.width + spec.height) as f64 + 2.0)
}

/// Range represented by one u16 step: a millimetre where 65.535 m covers `max_range`.
pub fn quantum_for(max_range: f64) -> f64 {
    (max_range / f64::from(u16::MAX)).max(0.001)
}

/// The table's rows of `cells` (unblocked, row-major indices), cell-major: all headings of a
/// cell adjacent, so a scan from one pose reads a few cache lines. Built in parallel blocks of
/// cells: within a block, one heading at a time over the block's cells, so that heading's walk
/// and the cells it crosses stay in cache (all headings of one cell and then the next was
/// slower: the walks did not fit). The walks jump on ray marching's safe radii: cell by cell,
/// a ray in open space walked up to the whole map (basement_hallways_5cm with unknown cells
/// free, 108 headings: 40 s of CPU).
fn fill(
    table: &mut [u16],
    cells: &[usize],
    obstacles: &Obstacles,
    theta_bins: usize,
) -> Result<()> {
    let spec = *obstacles.spec();
    let marching = Marching::new(obstacles.clone());
    let bordered = marching.bordered();
    let max_t = obstacles.max_range() / spec.resolution;
    let quantum = quantum_for(obstacles.max_range()) / spec.resolution;
    let reach = walk_length(obstacles);
    let walks: Vec<Walk> = (0..theta_bins)
        .map(|b| Walk::new(b as f64 * TAU / theta_bins as f64, reach, bordered.stride()))
        .collect();
    let hit_border = obstacles.off_map() == OffMap::Hit;
    let stop = Interrupt::current();
    table
        .par_chunks_mut(BUILD_BLOCK * theta_bins)
        .zip(cells.par_chunks(BUILD_BLOCK))
        .try_for_each(|(block, block_cells)| {
            stop.check()?;
            for (bin, walk) in walks.iter().enumerate() {
                let rays = block_cells.iter().enumerate().map(|(row, &k)| {
                    let (i, j) = (k % spec.width, k / spec.width);
                    let out = walk.exit(i, j, spec.width, spec.height);
                    Ray {
                        row,
                        base: bordered.index(i as i64, j as i64) as usize,
                        end: out.min(max_t),
                        miss: if hit_border { out.min(max_t) } else { max_t },
                        p: 0,
                    }
                });
                cast_all(walk, bordered.codes(), rays, |row, cells| {
                    block[row * theta_bins + bin] =
                        (cells / quantum).round().min(f64::from(u16::MAX)) as u16;
                });
            }
            Ok(())
        })
}

impl Lut {
    /// Builds the table in parallel, refusing if it would need more than `memory_limit` bytes.
    pub fn new(obstacles: Obstacles, theta_bins: usize, memory_limit: u64) -> Result<Self> {
        check_bins(theta_bins)?;
        let need = estimate_bytes(&obstacles, theta_bins);
        let free = obstacles.blocked().iter().filter(|b| !**b).count();
        if need > memory_limit {
            return Err(Error::invalid(
                "memory_limit",
                format!(
                    "the lookup table would need {:.1} MB ({free} cells x {theta_bins} headings), \
                     above the limit of {:.1} MB",
                    need as f64 / 1e6,
                    memory_limit as f64 / 1e6
                ),
            ));
        }
        let mut index = vec![BLOCKED; obstacles.blocked().len()];
        let mut cells = Vec::with_capacity(free);
        for (k, (slot, blocked)) in index.iter_mut().zip(obstacles.blocked()).enumerate() {
            if !blocked {
                cells.push(k);
                *slot = cells.len() as u32;
            }
        }
        // The blocked cells' row of zeros, then a row a free cell.
        let rows = (cells.len() + 1) * theta_bins;
        let mut table = padded_table(rows);
        fill(&mut table[theta_bins..rows], &cells, &obstacles, theta_bins)?;
        Ok(Lut::assemble(
            Exact::new(obstacles),
            theta_bins,
            index,
            table,
        ))
    }

    /// The caster from its parts, `table` ending in one entry of padding (a 32-bit gather of
    /// the last entry stays inside the allocation).
    fn assemble(exact: Exact, theta_bins: usize, index: Vec<u32>, table: Vec<u16>) -> Self {
        let obs = exact.obstacles();
        Lut {
            quantum: quantum_for(obs.max_range()),
            inv_resolution: 1.0 / obs.spec().resolution,
            bins_per_radian: theta_bins as f64 / std::f64::consts::TAU,
            exact,
            theta_bins,
            index,
            table,
        }
    }

    /// A table from saved parts (see [`Lut::parts`]), checked for consistency.
    pub fn from_parts(
        obstacles: Obstacles,
        theta_bins: usize,
        index: Vec<u32>,
        table: Vec<u16>,
    ) -> Result<Self> {
        check_bins(theta_bins)?;
        check_len("index", &index, obstacles.blocked().len())?;
        let rows = obstacles.blocked().iter().filter(|b| !**b).count() + 1;
        check_len("table", &table, rows * theta_bins)?;
        let consistent = index
            .iter()
            .zip(obstacles.blocked())
            .all(|(i, b)| (*i == BLOCKED) == *b);
        let blocked_row_zero = table[..theta_bins].iter().all(|&v| v == 0);
        if !consistent || index.iter().any(|&i| i as usize >= rows) || !blocked_row_zero {
            return Err(Error::invalid(
                "index",
                "does not match this grid's blocked cells (saved for another map or policy?)",
            ));
        }
        let mut padded = padded_table(table.len());
        padded[..table.len()].copy_from_slice(&table);
        Ok(Lut::assemble(
            Exact::new(obstacles),
            theta_bins,
            index,
            padded,
        ))
    }

    /// The number of heading bins, the per-cell index and the table, for saving.
    pub fn parts(&self) -> (usize, &[u32], &[u16]) {
        (
            self.theta_bins,
            &self.index,
            &self.table[..self.table.len() - 1],
        )
    }

    /// Bytes held by the table and its index.
    pub fn table_bytes(&self) -> u64 {
        (self.table.len() * 2 + self.index.len() * 4) as u64
    }

    /// The cell holding world point (x, y), or None off the map or for non-finite input.
    fn cell_of(&self, x: f64, y: f64) -> Option<usize> {
        let spec = self.exact.obstacles().spec();
        // Multiplications by a precomputed reciprocal: divisions were most of a query's cost.
        let i = ((x - spec.origin_x) * self.inv_resolution).floor();
        let j = ((y - spec.origin_y) * self.inv_resolution).floor();
        let on_map = i >= 0.0 && j >= 0.0 && i < spec.width as f64 && j < spec.height as f64;
        on_map.then(|| spec.index(i as usize, j as usize))
    }

    /// The nearest heading bin of a finite heading; the wrap-around in floating point (an
    /// integer modulo cost more).
    fn bin_of(&self, theta: f64) -> usize {
        let bins = self.theta_bins as f64;
        let k = self.heading_in_bins(theta).round();
        let mut bin = k - bins * (k / bins).floor();
        if bin >= bins {
            bin -= bins;
        }
        bin as usize
    }

    /// (cell, heading bin) of a ray, or None for a ray that needs the exact caster
    /// (non-finite, or starting off the map).
    fn cell_and_bin(&self, x: f64, y: f64, theta: f64) -> Option<(usize, usize)> {
        if !theta.is_finite() {
            return None;
        }
        self.cell_of(x, y).map(|cell| (cell, self.bin_of(theta)))
    }

    /// Where the table row (one u16 per heading bin) of the cell holding (x, y) starts in
    /// [`Lut::entries`], or None off the map and for non-finite input.
    pub fn row_start(&self, x: f64, y: f64) -> Option<usize> {
        self.cell_of(x, y)
            .map(|cell| self.index[cell] as usize * self.theta_bins)
    }

    /// Starts loading the index entry of the cell holding (x, y), which [`Lut::row_start`]
    /// reads (a hint: nothing off the map).
    pub fn prefetch_index(&self, x: f64, y: f64) {
        if let Some(cell) = self.cell_of(x, y) {
            prefetch(&self.index, cell);
        }
    }

    /// Starts loading the table row starting at `row` (from [`Lut::row_start`]), every cache
    /// line of it.
    pub fn prefetch_row(&self, row: usize) {
        const PER_LINE: usize = 64 / std::mem::size_of::<u16>();
        for entry in (row..row + self.theta_bins).step_by(PER_LINE) {
            prefetch(&self.table, entry);
        }
        prefetch(&self.table, row + self.theta_bins - 1);
    }

    /// All entries, cell-major, followed by one u16 of padding (so a 32-bit gather of the last
    /// entry stays in bounds).
    pub fn entries(&self) -> &[u16] {
        &self.table
    }

    /// The number of heading bins.
    pub fn theta_bins(&self) -> usize {
        self.theta_bins
    }

    /// Heading bins per radian: bin b holds heading b / bins_per_radian.
    pub fn bins_per_radian(&self) -> f64 {
        self.bins_per_radian
    }

    /// A heading in bins (not yet wrapped into [0, bins)). Far from zero the product alone
    /// loses the bin in rounding (found by fuzzing: a heading of 1e300 rad gave a bin past the
    /// table), so there the angle is first reduced to [0, 2 pi); the branch costs nothing for
    /// the headings a robot has.
    pub fn heading_in_bins(&self, theta: f64) -> f64 {
        let theta = if theta.abs() < 1e6 {
            theta
        } else {
            theta.rem_euclid(TAU)
        };
        theta * self.bins_per_radian
    }

    /// Metres per u16 step of the table's entries.
    pub fn quantum(&self) -> f64 {
        self.quantum
    }

    /// Table position of (cell, bin).
    fn slot(&self, cell: usize, bin: usize) -> usize {
        self.index[cell] as usize * self.theta_bins + bin
    }

    fn value(&self, slot: usize) -> f64 {
        (f64::from(self.table[slot]) * self.quantum).min(self.exact.obstacles().max_range())
    }
}

/// A ray of a batch that the table cannot answer (see `cast_many`).
const NO_KEY: (usize, usize) = (usize::MAX, usize::MAX);

impl RayCast for Lut {
    fn as_any(&self) -> &dyn std::any::Any {
        self
    }

    /// One pose's beams read one row of the cell-major table: a few cache lines.
    fn cast_scan(&self, x: f64, y: f64, theta: f64, angles: &[f64], out: &mut [f64]) {
        match self.cell_of(x, y) {
            Some(cell) if theta.is_finite() && angles.iter().all(|a| a.is_finite()) => {
                let row =
                    &self.table[self.index[cell] as usize * self.theta_bins..][..self.theta_bins];
                for (value, a) in out.iter_mut().zip(angles) {
                    *value = (f64::from(row[self.bin_of(theta + a)]) * self.quantum)
                        .min(self.exact.obstacles().max_range());
                }
            }
            _ => {
                for (value, a) in out.iter_mut().zip(angles) {
                    *value = self.exact.cast(x, y, theta + a);
                }
            }
        }
    }

    fn bytes(&self) -> usize {
        self.exact.obstacles().bytes() + self.table_bytes() as usize
    }

    fn cast(&self, x: f64, y: f64, theta: f64) -> f64 {
        match self.cell_and_bin(x, y, theta) {
            Some((cell, bin)) => self.value(self.slot(cell, bin)),
            None => self.exact.cast(x, y, theta),
        }
    }

    /// Three passes a chunk of `CHUNK` rays: every ray's cell and bin, then the index reads,
    /// then the table reads. Both reads are independent random loads from arrays larger than
    /// the caches; with no branch between them the processor keeps many in flight, where
    /// `cast` in a loop waits for each. Each pass prefetches what the next reads: the loads
    /// alone filled the processor's window (1.8x on 1e6 rays of basement_hallways, both
    /// policies, in one process). The keys live on the stack (32 KB, in L1): no heap
    /// allocation per call (`cast_rays` hands over `CHUNK` rays a call already).
    fn cast_many(&self, rays: &[f64], out: &mut [f64]) {
        let mut keys = [NO_KEY; CHUNK];
        for (rays, out) in rays.chunks(3 * CHUNK).zip(out.chunks_mut(CHUNK)) {
            let keys = &mut keys[..out.len()];
            for (key, r) in keys.iter_mut().zip(rays.chunks_exact(3)) {
                *key = self.cell_and_bin(r[0], r[1], r[2]).unwrap_or(NO_KEY);
                prefetch(&self.index, key.0);
            }
            for key in keys.iter_mut().filter(|k| **k != NO_KEY) {
                key.0 = self.slot(key.0, key.1);
                prefetch(&self.table, key.0);
            }
            for ((value, &(slot, _)), ray) in out.iter_mut().zip(&*keys).zip(rays.chunks_exact(3)) {
                *value = if slot == NO_KEY.0 {
                    self.exact.cast(ray[0], ray[1], ray[2])
                } else {
                    self.value(slot)
                };
            }
        }
    }
}
