//! Correlative scan matching on a likelihood field (Olson 2009, "Real-time correlative scan
//! matching"), with branch and bound over a stack of max-pooled fields (Olson 2015, "M3RSM";
//! the fast correlative matcher of Cartographer, Hess et al. 2016).
//!
//! A candidate is a sensor pose in a window around a guess: whole-cell translations and angles
//! in steps of `angular_step`; its score is the sum over the scan's end points of the field's
//! log p in the cell each falls in ([PR] Table 6.3, nearest cell). Level h of the stack holds,
//! per cell, the largest value of the 2^h x 2^h block of cells from it, so a level-h score of
//! an offset bounds the scores of all 2^h x 2^h offsets it covers; searching the blocks best
//! first and dropping those whose bound does not beat the best full-resolution score found
//! returns exactly what the exhaustive search returns.

use rayon::prelude::*;
use std::sync::atomic::{AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Mutex, MutexGuard, PoisonError};

use crate::error::{Error, Result};
use crate::geometry::Pose2;
use crate::interrupt::Interrupt;
use crate::models::likelihood_field::{LikelihoodField, ScanPoints};
use crate::rows::max_of;

/// The search window around the guess.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Window {
    /// Half-width of the translation window, metres (each axis).
    pub linear: f64,
    /// Half-width of the rotation window, radians.
    pub angular: f64,
    /// Angle between candidates, radians.
    pub angular_step: f64,
}

impl Window {
    fn validate(&self) -> Result<()> {
        for (name, v) in [
            ("window linear", self.linear),
            ("window angular", self.angular),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::invalid(
                    name,
                    format!("{v}; expected a half-width >= 0"),
                ));
            }
        }
        if !(self.angular_step.is_finite() && self.angular_step > 0.0) {
            return Err(Error::invalid(
                "angular_step",
                format!("{}; expected a positive angle", self.angular_step),
            ));
        }
        Ok(())
    }
}

/// The best candidate of a search.
#[derive(Debug, Clone, Copy)]
pub struct Candidate {
    /// Angle index (0 at -angular).
    pub angle: usize,
    /// Translation in cells.
    pub dx: i32,
    /// Translation in cells.
    pub dy: i32,
    /// Sum of log p over the end points.
    pub score: f64,
}

impl Candidate {
    fn none() -> Self {
        Candidate {
            angle: 0,
            dx: 0,
            dy: 0,
            score: f64::NEG_INFINITY,
        }
    }
}

/// Where a candidate stands among those that tie with it, first first: the nearest the guess
/// (the angle's steps from the window's middle, then the squared shift in cells), then the
/// lowest angle, dy, dx. Where the scan cannot tell candidates apart (along a corridor whose
/// ends it does not see, every shift scores the same), the search keeps to the guess instead
/// of a corner of its window.
type Standing = (usize, i64, usize, i32, i32);

/// Behind every standing.
const LAST: Standing = (usize::MAX, i64::MAX, usize::MAX, i32::MAX, i32::MAX);

/// The best leaf branch and bound's threads have found, shared, with its standing: its score
/// is read without the lock to prune on.
struct Best {
    score: AtomicU64,
    leaf: Mutex<(Candidate, Standing)>,
}

impl Best {
    fn new() -> Self {
        Best {
            score: AtomicU64::new(f64::NEG_INFINITY.to_bits()),
            leaf: Mutex::new((Candidate::none(), LAST)),
        }
    }

    fn score(&self) -> f64 {
        f64::from_bits(self.score.load(Ordering::Relaxed))
    }

    fn leaf(&self) -> MutexGuard<'_, (Candidate, Standing)> {
        self.leaf.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Whether a branch bounded by `bound`, none of whose leaves stands before `first`, can
    /// hold a leaf that wins over the best: a higher score, or a tie that stands before it (so
    /// that the winner does not depend on which thread found what first).
    fn may_lose_to(&self, bound: f64, first: Standing) -> bool {
        let score = self.score();
        bound > score || (bound == score && first < self.leaf().1)
    }

    fn offer(&self, leaf: Candidate, standing: Standing) {
        let mut best = self.leaf();
        if wins((leaf, standing), *best) {
            *best = (leaf, standing);
            self.score.store(leaf.score.to_bits(), Ordering::Relaxed);
        }
    }
}

/// Whether `a` wins over `b`: the higher score, or a tie and the standing first.
fn wins(a: (Candidate, Standing), b: (Candidate, Standing)) -> bool {
    a.0.score > b.0.score || (a.0.score == b.0.score && a.1 < b.1)
}

/// One thread's state through the descent: the count it scored, the shared best.
struct Descent<'a> {
    scored: usize,
    best: &'a Best,
    stop: Interrupt,
}

/// The max-pooled stack of a field's log p table.
#[derive(Debug, Clone)]
pub struct Pyramid {
    cols: usize,
    rows: usize,
    /// Level 0 is the field's own table, shared.
    levels: Vec<Arc<Vec<f32>>>,
}

impl Pyramid {
    /// Levels 0 (the table) to `depth - 1`; level h from level h - 1 by the maximum of four
    /// cells 2^(h-1) apart (the block clipped at the table's edge): a row of level h is the
    /// larger of two rows of h - 1 each pooled along itself ([`pool_row`], into two rows of
    /// scratch that stay in L1), so that a level is read once and written once (pooling into
    /// a level-sized temporary first wrote each level twice; the four clipped loads of a cell
    /// before that were 4.4 ms of a 20 ms scan-to-scan match).
    pub fn new(field: &LikelihoodField, depth: usize) -> Self {
        let (_, cols, rows) = field.table();
        let mut levels = vec![field.shared_table()];
        for h in 1..depth.max(1) {
            let half = 1usize << (h - 1);
            let below = &levels[h - 1];
            let mut next = vec![0f32; cols * rows];
            let scratch = || (vec![0f32; cols], vec![0f32; cols]);
            next.par_chunks_mut(cols)
                .enumerate()
                .for_each_init(scratch, |(a, b), (j, line)| {
                    let up = (j + half).min(rows - 1);
                    pool_row(a, &below[j * cols..][..cols], half);
                    pool_row(b, &below[up * cols..][..cols], half);
                    max_of(line, a, b);
                });
            levels.push(Arc::new(next));
        }
        Pyramid { cols, rows, levels }
    }

    /// Number of levels.
    pub fn depth(&self) -> usize {
        self.levels.len()
    }

    /// Score at `level` of `angle`'s end points shifted by (dx, dy), clamped into the bordered
    /// table (whose border holds the off-map value): the points that no shift within the
    /// angle's reach takes past the edge by flat index and without the clamp, in eight sums
    /// at once (one chain of dependent f64 adds a point was most of the search's time), the
    /// others clamped.
    fn score(&self, level: usize, angle: &Angle, dx: i32, dy: i32) -> f64 {
        let grid = &self.levels[level];
        if dx.abs() > angle.reach || dy.abs() > angle.reach {
            return self.clamped(grid, angle.cells(self.cols), dx, dy);
        }
        let offset = dx as isize + dy as isize * self.cols as isize;
        let outside = angle.outside.iter().copied();
        sum_at(grid, &angle.inside, offset) + self.clamped(grid, outside, dx, dy)
    }

    fn clamped(
        &self,
        grid: &[f32],
        cells: impl Iterator<Item = (i32, i32)>,
        dx: i32,
        dy: i32,
    ) -> f64 {
        let (last_i, last_j) = (self.cols as i32 - 1, self.rows as i32 - 1);
        cells
            .map(|(i, j)| {
                let (i, j) = ((i + dx).clamp(0, last_i), (j + dy).clamp(0, last_j));
                f64::from(grid[j as usize * self.cols + i as usize])
            })
            .sum()
    }
}

/// The sum of `grid` at each of `cells` moved by `offset`, in eight running sums.
fn sum_at(grid: &[f32], cells: &[u32], offset: isize) -> f64 {
    let mut sums = [0f64; 8];
    let chunks = cells.chunks_exact(8);
    let rest = chunks.remainder();
    let at = |k: u32| f64::from(grid[(k as isize + offset) as usize]);
    for chunk in chunks {
        for (sum, &k) in sums.iter_mut().zip(chunk) {
            *sum += at(k);
        }
    }
    for (sum, &k) in sums.iter_mut().zip(rest) {
        *sum += at(k);
    }
    sums.iter().sum()
}

/// Shifts beyond the search window that scoring still takes on its fast path (the
/// covariance's neighbours of a candidate at the window's edge).
const SLACK: i32 = 4;

/// One candidate angle's end-point cells with the sensor at the guess, split into those at
/// least `reach` cells inside the bordered table (as flat indices) and the rest.
struct Angle {
    inside: Vec<u32>,
    outside: Vec<(i32, i32)>,
    reach: i32,
}

impl Angle {
    fn new(
        cells: impl ExactSizeIterator<Item = (i32, i32)>,
        reach: i32,
        cols: usize,
        rows: usize,
    ) -> Self {
        let (cols_i, rows_i) = (cols as i32, rows as i32);
        let (mut inside, mut outside) = (Vec::with_capacity(cells.len()), Vec::new());
        for (i, j) in cells {
            if i >= reach && i < cols_i - reach && j >= reach && j < rows_i - reach {
                inside.push((j as usize * cols + i as usize) as u32);
            } else {
                outside.push((i, j));
            }
        }
        Angle {
            inside,
            outside,
            reach,
        }
    }

    /// Every cell, as (column, row) of the bordered table of `cols` columns.
    fn cells(&self, cols: usize) -> impl Iterator<Item = (i32, i32)> + '_ {
        let of = move |k: u32| ((k as usize % cols) as i32, (k as usize / cols) as i32);
        self.inside
            .iter()
            .map(move |&k| of(k))
            .chain(self.outside.iter().copied())
    }
}

/// Each cell of `line` and the cell `half` to its right (the row's last where that is past
/// the edge), the larger, into `out` ([`max_of`], on the widest vectors the processor has).
fn pool_row(out: &mut [f32], line: &[f32], half: usize) {
    let cols = line.len();
    let inside = cols.saturating_sub(half);
    max_of(&mut out[..inside], line, &line[half.min(cols)..]);
    let last = line[cols - 1];
    for (v, &x) in out[inside..].iter_mut().zip(&line[inside..]) {
        *v = x.max(last);
    }
}

/// A scan discretised for the search: per candidate angle, the cell of each end point with the
/// sensor at the guess.
pub struct Discretised {
    cells: Vec<Angle>,
    angles: Vec<f64>,
    window_cells: i32,
}

impl Discretised {
    /// The end points rotated to each angle of `window` around the sensor pose `guess`.
    pub fn new(
        field: &LikelihoodField,
        points: &ScanPoints,
        guess: Pose2,
        window: &Window,
    ) -> Result<Self> {
        window.validate()?;
        let spec = field.spec();
        let steps = (window.angular / window.angular_step).ceil() as i64;
        let inv = 1.0 / spec.resolution;
        let (px, py) = (
            (guess.x - spec.origin_x) * inv + 1.0,
            (guess.y - spec.origin_y) * inv + 1.0,
        );
        if !(px.is_finite() && py.is_finite() && guess.theta.is_finite()) {
            return Err(Error::invalid("initial pose", "expected a finite pose"));
        }
        let angles: Vec<f64> = (-steps..=steps)
            .map(|k| guess.theta + k as f64 * window.angular_step)
            .collect();
        let window_cells = (window.linear * inv).round() as i32;
        let (_, cols, rows) = field.table();
        let cells = angles
            .par_iter()
            .map(|&a| {
                let (c, s) = (a.cos(), a.sin());
                let cells = points.x.iter().zip(&points.y).map(|(&ex, &ey)| {
                    let (ex, ey) = (f64::from(ex), f64::from(ey));
                    (
                        (px + c * ex - s * ey).floor() as i32,
                        (py + s * ex + c * ey).floor() as i32,
                    )
                });
                Angle::new(cells, window_cells + SLACK, cols, rows)
            })
            .collect();
        Ok(Discretised {
            cells,
            angles,
            window_cells,
        })
    }

    /// The sensor pose of a candidate.
    pub fn pose(&self, field: &LikelihoodField, guess: Pose2, c: &Candidate) -> Pose2 {
        let res = field.spec().resolution;
        Pose2::new(
            guess.x + f64::from(c.dx) * res,
            guess.y + f64::from(c.dy) * res,
            self.angles[c.angle],
        )
    }

    /// The number of candidate angles.
    pub fn angle_count(&self) -> usize {
        self.angles.len()
    }

    /// Every candidate scored at full resolution: the reference branch and bound must equal
    /// (ties won by the [`Standing`] first).
    pub fn exhaustive(&self, pyramid: &Pyramid) -> Result<Candidate> {
        let w = self.window_cells;
        let stop = Interrupt::current();
        let best = (0..self.angles.len())
            .into_par_iter()
            .map(|angle| {
                stop.check()?;
                let mut best = (Candidate::none(), LAST);
                for dy in -w..=w {
                    for dx in -w..=w {
                        let score = pyramid.score(0, &self.cells[angle], dx, dy);
                        let c = Candidate {
                            angle,
                            dx,
                            dy,
                            score,
                        };
                        let here = (c, self.standing(&c, 1));
                        if wins(here, best) {
                            best = here;
                        }
                    }
                }
                Ok(best)
            })
            .try_reduce(
                || (Candidate::none(), LAST),
                |a, b| Ok(if wins(b, a) { b } else { a }),
            )?;
        Ok(best.0)
    }

    /// The first [`Standing`] of the full-resolution candidates in the branch of `c` that
    /// spans `span` cells from (c.dx, c.dy) up in each axis.
    fn standing(&self, c: &Candidate, span: i32) -> Standing {
        let nearest = |low: i32| {
            let high = low + span - 1;
            i64::from(if low <= 0 && high >= 0 {
                0
            } else {
                low.abs().min(high.abs())
            })
        };
        let (x, y) = (nearest(c.dx), nearest(c.dy));
        let steps = c.angle.abs_diff(self.angles.len() / 2);
        (steps, x * x + y * y, c.angle, c.dy, c.dx)
    }

    /// Branch and bound from the top level of `pyramid`: the best full-resolution candidate
    /// (the exhaustive search's, ties included: [`Standing`]), and how many candidates were
    /// scored at any level. The roots are taken best first by every thread of the pool from
    /// one queue, each pruning on the best leaf any has found (one thread's descent was half
    /// of a FR079 local-map match, with the other core idle); a branch whose bound ties the
    /// best is descended where it may hold a tie that stands before the best, so the winner
    /// does not depend on which thread came first.
    pub fn branch_and_bound(&self, pyramid: &Pyramid) -> Result<(Candidate, usize)> {
        let top = pyramid.depth() - 1;
        let mut roots = self.roots(pyramid)?;
        self.best_first(&mut roots, 1 << top);
        let (best, next) = (Best::new(), AtomicUsize::new(0));
        let stop = Interrupt::current();
        let threads = rayon::current_num_threads().clamp(1, roots.len().max(1));
        let scored = (0..threads)
            .into_par_iter()
            .map(|_| {
                let mut search = Descent {
                    scored: 0,
                    best: &best,
                    stop: stop.clone(),
                };
                while let Some(&root) = roots.get(next.fetch_add(1, Ordering::Relaxed)) {
                    if root.score < best.score() {
                        break; // best first: no later root can hold a better leaf
                    }
                    self.descend(pyramid, top, vec![root], &mut search)?;
                }
                Ok(search.scored)
            })
            .collect::<Result<Vec<_>>>()?;
        let found = best.leaf().0;
        Ok((found, roots.len() + scored.iter().sum::<usize>()))
    }

    /// `candidates` (branches of `span` cells a side) by score, the highest first, ties by
    /// [`Standing`]: among ties, the branch that may hold the winner is descended first.
    fn best_first(&self, candidates: &mut [Candidate], span: i32) {
        candidates.sort_by(|a, b| {
            let standing = |c| self.standing(c, span);
            (b.score.total_cmp(&a.score)).then_with(|| standing(a).cmp(&standing(b)))
        });
    }

    /// The top level's candidates over the window, scored.
    fn roots(&self, pyramid: &Pyramid) -> Result<Vec<Candidate>> {
        let top = pyramid.depth() - 1;
        let (w, step) = (self.window_cells, 1i32 << top);
        let mut roots = Vec::new();
        for a in 0..self.angles.len() {
            let mut dy = -w;
            while dy <= w {
                let mut dx = -w;
                while dx <= w {
                    roots.push(Candidate {
                        angle: a,
                        dx,
                        dy,
                        score: 0.0,
                    });
                    dx += step;
                }
                dy += step;
            }
        }
        let stop = Interrupt::current();
        roots.par_iter_mut().try_for_each(|c| {
            stop.check()?;
            c.score = pyramid.score(top, &self.cells[c.angle], c.dx, c.dy);
            Ok(())
        })?;
        Ok(roots)
    }

    fn descend(
        &self,
        pyramid: &Pyramid,
        level: usize,
        mut candidates: Vec<Candidate>,
        search: &mut Descent,
    ) -> Result<()> {
        self.best_first(&mut candidates, 1 << level);
        for c in candidates {
            // Sorted best first: once a bound is below the best, none after it can win.
            if c.score < search.best.score() {
                return Ok(());
            }
            if !search
                .best
                .may_lose_to(c.score, self.standing(&c, 1 << level))
            {
                continue;
            }
            search.stop.check()?;
            if level == 0 {
                search.best.offer(c, self.standing(&c, 1));
                continue;
            }
            let half = 1i32 << (level - 1);
            let mut children = Vec::with_capacity(4);
            for (ox, oy) in [(0, 0), (half, 0), (0, half), (half, half)] {
                let (dx, dy) = (c.dx + ox, c.dy + oy);
                if dx <= self.window_cells && dy <= self.window_cells {
                    let score = pyramid.score(level - 1, &self.cells[c.angle], dx, dy);
                    children.push(Candidate {
                        angle: c.angle,
                        dx,
                        dy,
                        score,
                    });
                }
            }
            search.scored += children.len();
            self.descend(pyramid, level - 1, children, search)?;
        }
        Ok(())
    }

    /// Olson's covariance from the score distribution, over the full-resolution candidates
    /// within `radius` steps of `best` in each of x, y and angle: weights exp(score - best),
    /// moments in metres and radians around the weighted mean, plus the variance of a uniform
    /// step (step^2 / 12) on the diagonal, so a peak narrower than one step is not certainty.
    pub fn covariance(
        &self,
        pyramid: &Pyramid,
        field: &LikelihoodField,
        best: &Candidate,
        radius: i32,
    ) -> [[f64; 3]; 3] {
        let res = field.spec().resolution;
        let (mut total, mut mean, mut second) = (0.0, [0.0; 3], [[0.0; 3]; 3]);
        let last = self.angles.len() as i64 - 1;
        for da in -radius..=radius {
            let a = (best.angle as i64 + i64::from(da)).clamp(0, last) as usize;
            for dy in -radius..=radius {
                for dx in -radius..=radius {
                    let s = pyramid.score(0, &self.cells[a], best.dx + dx, best.dy + dy);
                    let w = (s - best.score).exp();
                    let v = [
                        f64::from(best.dx + dx) * res,
                        f64::from(best.dy + dy) * res,
                        self.angles[a],
                    ];
                    total += w;
                    for r in 0..3 {
                        mean[r] += w * v[r];
                        for c in 0..3 {
                            second[r][c] += w * v[r] * v[c];
                        }
                    }
                }
            }
        }
        let angle_step = if self.angles.len() > 1 {
            self.angles[1] - self.angles[0]
        } else {
            0.0
        };
        let steps = [res, res, angle_step];
        let mut cov = [[0.0; 3]; 3];
        for r in 0..3 {
            for c in 0..3 {
                cov[r][c] = second[r][c] / total - mean[r] * mean[c] / (total * total);
            }
            cov[r][r] += steps[r] * steps[r] / 12.0;
        }
        cov
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::{Grid, GridSpec};
    use crate::matching::gauss_newton::refine;
    use crate::models::likelihood_field::{FieldParams, OffMapPoint, UnknownSpace};
    use crate::raycast::exact::Exact;
    use crate::raycast::{Obstacles, OffMap, RayCast, Unknown};

    /// 8 m x 6 m at 0.05 m: outer walls, a pillar and an L-shaped wall (no symmetry).
    fn world() -> Grid {
        let spec = GridSpec::new(160, 120, 0.05, 0.0, 0.0).unwrap();
        let codes: Vec<u8> = (0..spec.len())
            .map(|k| {
                let (i, j) = (k % 160, k / 160);
                let wall = i < 2 || j < 2 || i >= 158 || j >= 118;
                let pillar = (100..108).contains(&i) && (30..38).contains(&j);
                let ell = ((40..44).contains(&i) && (60..110).contains(&j))
                    || ((40..90).contains(&i) && (60..64).contains(&j));
                u8::from(wall || pillar || ell)
            })
            .collect();
        Grid::from_codes(spec, &codes).unwrap()
    }

    fn scan_at(grid: &Grid, pose: Pose2) -> (Vec<f64>, Vec<f64>) {
        let obs = Obstacles::new(grid, 20.0, Unknown::Occupied, OffMap::MaxRange).unwrap();
        let exact = Exact::new(obs);
        let angles: Vec<f64> = (0..360)
            .map(|k| -std::f64::consts::PI + k as f64 * 0.01745)
            .collect();
        let ranges = angles
            .iter()
            .map(|a| exact.cast(pose.x, pose.y, pose.theta + a))
            .collect();
        (angles, ranges)
    }

    fn field(grid: &Grid) -> LikelihoodField {
        let params = FieldParams {
            z_hit: 0.9,
            z_rand: 0.1,
            sigma_hit: 0.05,
            sigma_hit_slope: 0.0,
            max_range: 20.0,
            max_distance: 1.0,
        };
        LikelihoodField::new(grid, params, UnknownSpace::Free, OffMapPoint::Far).unwrap()
    }

    #[test]
    fn each_level_holds_the_largest_value_of_its_block() {
        let f = field(&world());
        let (table, cols, rows) = f.table();
        let pyramid = Pyramid::new(&f, 6);
        for (h, level) in pyramid.levels.iter().enumerate() {
            let side = 1usize << h;
            for j in 0..rows {
                for i in 0..cols {
                    // Brute force: the block of 2^h x 2^h cells from (i, j), clipped at the edge.
                    let mut want = f32::NEG_INFINITY;
                    for b in j..(j + side).min(rows) {
                        for a in i..(i + side).min(cols) {
                            want = want.max(table[b * cols + a]);
                        }
                    }
                    assert_eq!(level[j * cols + i], want, "level {h}, cell ({i}, {j})");
                }
            }
        }
    }

    #[test]
    fn scores_by_flat_index_equal_the_clamped_sum() {
        let grid = world();
        let f = field(&grid);
        let (angles, ranges) = scan_at(&grid, Pose2::new(3.02, 2.51, 0.3));
        let points = f.scan_points(&angles, &ranges).unwrap();
        let pyramid = Pyramid::new(&f, 4);
        let window = Window {
            linear: 0.4,
            angular: 0.1,
            angular_step: 0.05,
        };
        // Guesses in the room and at its edge, where some points fall off the table.
        for guess in [Pose2::new(3.2, 2.3, 0.38), Pose2::new(0.1, 0.2, 0.3)] {
            let scan = Discretised::new(&f, &points, guess, &window).unwrap();
            for angle in &scan.cells {
                assert!(!angle.inside.is_empty());
                for (dx, dy) in [(0, 0), (-12, 5), (12, -12), (3, 7), (-20, 0), (30, 30)] {
                    for level in 0..pyramid.depth() {
                        let got = pyramid.score(level, angle, dx, dy);
                        let grid = &pyramid.levels[level];
                        let want = pyramid.clamped(grid, angle.cells(pyramid.cols), dx, dy);
                        assert!((got - want).abs() <= 1e-9 * want.abs(), "{got} vs {want}");
                    }
                }
            }
        }
    }

    #[test]
    fn branch_and_bound_equals_exhaustive_search() {
        let grid = world();
        let f = field(&grid);
        let truth = Pose2::new(3.02, 2.51, 0.3);
        let (angles, ranges) = scan_at(&grid, truth);
        let points = f.scan_points(&angles, &ranges).unwrap();
        let window = Window {
            linear: 0.4,
            angular: 0.2,
            angular_step: 0.01,
        };
        for (depth, threads) in [(1, 1), (3, 1), (5, 1), (3, 2), (5, 2), (5, 3)] {
            let pyramid = Pyramid::new(&f, depth);
            for guess in [Pose2::new(3.2, 2.3, 0.38), Pose2::new(2.9, 2.7, 0.15)] {
                let scan = Discretised::new(&f, &points, guess, &window).unwrap();
                let reference = scan.exhaustive(&pyramid).unwrap();
                let (found, scored) = in_pool(threads, || scan.branch_and_bound(&pyramid));
                let key = |c: Candidate| (c.angle, c.dx, c.dy);
                assert_eq!(key(found), key(reference), "{threads} threads");
                assert_eq!(found.score, reference.score);
                let all = scan.angle_count() * 17 * 17;
                if depth == 5 {
                    assert!(scored < all / 4, "{scored} of {all} scored");
                }
            }
        }
    }

    fn in_pool<T: Send>(threads: usize, run: impl FnOnce() -> Result<T> + Send) -> T {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads);
        pool.build().unwrap().install(run).unwrap()
    }

    #[test]
    fn the_shared_best_keeps_the_tie_that_stands_first_whichever_comes_first() {
        let at = |angle, dx, dy, score| Candidate {
            angle,
            dx,
            dy,
            score,
        };
        let best = Best::new();
        best.offer(at(3, -2, 1, -5.0), (1, 5, 3, 1, -2));
        best.offer(at(1, 4, 4, -6.0), (0, 0, 1, 4, 4)); // lower: ignored
        assert_eq!(best.leaf().0.angle, 3);
        // A tied branch standing first may still win, one standing after may not; higher may.
        assert!(best.may_lose_to(-5.0, (0, 9, 9, 9, 9)));
        assert!(best.may_lose_to(-5.0, (1, 4, 9, 9, 9)));
        assert!(!best.may_lose_to(-5.0, (1, 5, 3, 1, -2)));
        assert!(!best.may_lose_to(-5.0, (2, 0, 0, 0, 0)));
        assert!(!best.may_lose_to(-5.5, (0, 0, 0, 0, 0)));
        assert!(best.may_lose_to(-4.0, LAST));
        best.offer(at(4, 0, 0, -5.0), (1, 0, 4, 0, 0)); // tied, nearer the guess: wins
        best.offer(at(2, 0, 0, -5.0), (1, 0, 2, 0, 0)); // tied, as near, lower angle: wins
        best.offer(at(5, 1, 0, -5.0), (2, 1, 5, 0, 1)); // tied, farther: does not
        assert_eq!((best.leaf().0.angle, best.score()), (2, -5.0));
    }

    #[test]
    fn a_branch_stands_where_its_first_candidate_can() {
        let grid = world();
        let f = field(&grid);
        let (angles, ranges) = scan_at(&grid, Pose2::new(3.02, 2.51, 0.3));
        let points = f.scan_points(&angles, &ranges).unwrap();
        let window = Window {
            linear: 0.4,
            angular: 0.2,
            angular_step: 0.01,
        };
        let scan = Discretised::new(&f, &points, Pose2::new(3.2, 2.3, 0.38), &window).unwrap();
        let at = |angle, dx, dy| Candidate {
            angle,
            dx,
            dy,
            score: 0.0,
        };
        // 41 angles: the 20th is the guess's.
        assert_eq!(scan.standing(&at(20, 0, 0), 1), (0, 0, 20, 0, 0));
        assert_eq!(scan.standing(&at(17, -3, 2), 1), (3, 13, 17, 2, -3));
        // A branch of 4 x 4 from (-3, 2): x reaches 0, y is 2 at the nearest.
        assert_eq!(scan.standing(&at(22, -3, 2), 4), (2, 4, 22, 2, -3));
        // Brute force: no leaf of a branch stands before the branch.
        for (c, span) in [(at(3, -8, -8), 16), (at(30, 1, -5), 4), (at(20, -4, 3), 8)] {
            for dy in c.dy..c.dy + span {
                for dx in c.dx..c.dx + span {
                    let leaf = scan.standing(&at(c.angle, dx, dy), 1);
                    assert!(scan.standing(&c, span) <= leaf, "{dx}, {dy}");
                }
            }
        }
    }

    #[test]
    fn branch_and_bound_breaks_ties_as_the_exhaustive_search_on_any_pool() {
        // No occupied cell: every candidate scores the same, and the one at the guess (the
        // middle angle, no shift) must win however the threads meet the ties, without
        // descending every tied branch.
        let spec = GridSpec::new(80, 60, 0.05, 0.0, 0.0).unwrap();
        let empty = Grid::from_codes(spec, &vec![0u8; spec.len()]).unwrap();
        let (f, world) = (field(&empty), world());
        let (angles, ranges) = scan_at(&world, Pose2::new(3.02, 2.51, 0.3));
        let points = f.scan_points(&angles, &ranges).unwrap();
        let window = Window {
            linear: 0.4,
            angular: 0.2,
            angular_step: 0.01,
        };
        let pyramid = Pyramid::new(&f, 5);
        let scan = Discretised::new(&f, &points, Pose2::new(2.0, 1.5, 0.3), &window).unwrap();
        let reference = scan.exhaustive(&pyramid).unwrap();
        assert_eq!((reference.angle, reference.dx, reference.dy), (20, 0, 0));
        for threads in [1, 2, 4] {
            for _ in 0..20 {
                let (found, scored) = in_pool(threads, || scan.branch_and_bound(&pyramid));
                assert_eq!((found.angle, found.dx, found.dy), (20, 0, 0), "{threads}");
                assert_eq!(found.score, reference.score);
                let all = scan.angle_count() * 17 * 17;
                assert!(scored < all / 10, "{scored} of {all} scored");
            }
        }
    }

    #[test]
    fn matcher_recovers_a_known_offset() {
        let grid = world();
        let f = field(&grid);
        let truth = Pose2::new(3.02, 2.51, 0.3);
        let (angles, ranges) = scan_at(&grid, truth);
        let points = f.scan_points(&angles, &ranges).unwrap();
        let guess = Pose2::new(3.27, 2.33, 0.45);
        let window = Window {
            linear: 0.5,
            angular: 0.35,
            angular_step: 0.005,
        };
        let pyramid = Pyramid::new(&f, 6);
        let scan = Discretised::new(&f, &points, guess, &window).unwrap();
        let (best, _) = scan.branch_and_bound(&pyramid).unwrap();
        let coarse = scan.pose(&f, guess, &best);
        assert!((coarse.x - truth.x).abs() <= 0.05 && (coarse.y - truth.y).abs() <= 0.05);
        assert!((coarse.theta - truth.theta).abs() <= 0.01);
        // Ray-cast end points lie on the faces of occupied cells, half a cell from the centres
        // the field measures from: the refined pose is good to a fraction of a cell, not exact.
        let fine = refine(&f, &points, coarse, Pose2::new(0.0, 0.0, 0.0), 30);
        let err = ((fine.pose.x - truth.x).powi(2) + (fine.pose.y - truth.y).powi(2)).sqrt();
        assert!(err < 0.01, "{:?}", fine.pose);
        assert!(
            (fine.pose.theta - truth.theta).abs() < 0.006,
            "{:?} from {:?}",
            fine.pose,
            coarse
        );
        let cov = scan.covariance(&pyramid, &f, &best, 3);
        assert!(cov[0][0] > 0.0 && cov[1][1] > 0.0 && cov[2][2] > 0.0);
        assert!(fine.covariance[0][0] > 0.0 && fine.covariance[0][0] < 1e-3);
    }
}
