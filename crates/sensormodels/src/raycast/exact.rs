//! The reference ray caster: exact grid traversal (Amanatides & Woo 1987). The range is the
//! distance along the ray to the boundary of the first blocked cell it enters. Which boundary
//! the ray crosses next is decided on the crossings' distances in fixed point (2^-36 cells,
//! exact sums: see `Crossings`), so only a ray passing a corner closer than the rounding of its
//! first crossing and step (2^-37 cells each, the step's summed: under 1e-8 cells after 1,000
//! crossings) can be sent through the other cell beside it than exact arithmetic would; the
//! range is the crossing's distance in floating point.
//!
//! [`Exact`] walks two levels: blocks of [`BLOCK`] x [`BLOCK`] cells by the same traversal, and
//! the cells of a block only where the block holds a blocked cell (a hierarchical grid, as
//! voxel ray tracers skip empty space). A ray crosses an empty block in one step instead of up
//! to 2 [`BLOCK`] cell steps, and every cell it can hit is still walked cell by cell: the first
//! blocked cell of a block is the first of the ray's, because the blocks before it are empty.

use super::{GridRay, Obstacles, RayCast, Start};

/// Fractional bits of a crossing's distance (cells) in fixed point.
const FRACTION: i32 = 36;
/// Distances from this (cells) on are beyond any walk: a crossing there is never taken.
const FAR: f64 = (1u64 << 24) as f64;

/// A distance (cells, >= 0) in fixed point, [`FAR`] and beyond (and NaN) at `FAR`'s.
#[inline(always)]
fn fixed(t: f64) -> i64 {
    let t = if t < FAR { t } else { FAR };
    // Rounded half up by truncation (t >= 0): f64::round is a library call on this target.
    (t * (1u64 << FRACTION) as f64 + 0.5) as i64
}

/// One axis of a ray's boundary crossings: the k-th (k = 0, 1, ...) at `first + k * delta`.
/// The walk decides which axis it crosses next on these sums in fixed point, where they are
/// exact: a crossing has one value however the walk reached it (step by step, or straight to
/// it across an empty block), so every level of the walk breaks a tie (a corner) alike. The
/// distance a walk reports is the same crossing in floating point.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Crossings {
    step: i64,
    first: i64,
    delta: i64,
    first_f: f64,
    delta_f: f64,
}

impl Crossings {
    /// The crossings of a ray at `pos` in cell `cell` moving by `dir` along the axis; none
    /// (every one at [`FAR`]) where it does not move along it.
    pub(crate) fn new(pos: f64, cell: i64, dir: f64) -> Self {
        let (step, first_f, delta_f) = if dir > 0.0 {
            (1, (cell as f64 + 1.0 - pos) / dir, 1.0 / dir)
        } else if dir < 0.0 {
            (-1, (pos - cell as f64) / -dir, -1.0 / dir)
        } else {
            (0, f64::INFINITY, 0.0)
        };
        let first = fixed(first_f.max(0.0));
        let delta = if step == 0 { 0 } else { fixed(delta_f) };
        Crossings {
            step,
            first,
            delta,
            first_f,
            delta_f,
        }
    }

    /// The k-th crossing in fixed point (saturating: a crossing past [`FAR`] stays there).
    #[inline(always)]
    fn at(&self, k: i64) -> i64 {
        self.first.saturating_add(k.saturating_mul(self.delta))
    }

    /// The k-th crossing's distance (cells).
    pub(crate) fn distance(&self, k: i64) -> f64 {
        self.first_f + k as f64 * self.delta_f
    }

    /// The cell index's step.
    pub(crate) fn step(&self) -> i64 {
        self.step
    }

    /// The crossing at which the ray leaves the cells `lo..=hi` from cell `cell` after `done`
    /// crossings (i64::MAX where it never does).
    fn leaving(&self, done: i64, cell: i64, lo: i64, hi: i64) -> i64 {
        match self.step {
            1 => done + hi - cell,
            -1 => done + cell - lo,
            _ => i64::MAX,
        }
    }

    /// The number of crossings before `t` (`inclusive`: at or before it), at least `lo`: the
    /// quotient in floating point, made exact on the fixed-point sums.
    fn before(&self, t: i64, inclusive: bool, lo: i64) -> i64 {
        let counts = |k: i64| {
            let c = self.at(k);
            c < t || (inclusive && c == t)
        };
        if self.step == 0 || !counts(lo) {
            return lo;
        }
        let mut k = (((t - self.first) as f64 / self.delta as f64) as i64).max(lo);
        while k > lo && !counts(k) {
            k -= 1;
        }
        while counts(k + 1) {
            k += 1;
        }
        k + 1
    }
}

/// The next crossing of a walk that has taken `kx` and `ky`: true for x (x first at a tie).
#[inline(always)]
pub(crate) fn x_next(x: &Crossings, y: &Crossings, kx: i64, ky: i64) -> bool {
    x.at(kx) <= y.at(ky)
}

/// The distance (cells) at which a walk that has taken `kx` and `ky` crossings entered its
/// cell: the later of its last crossings (0 before any).
pub(crate) fn entered(x: &Crossings, y: &Crossings, kx: i64, ky: i64) -> f64 {
    match (kx, ky) {
        (0, 0) => 0.0,
        (0, _) => y.distance(ky - 1),
        (_, 0) => x.distance(kx - 1),
        _ if x.at(kx - 1) > y.at(ky - 1) => x.distance(kx - 1),
        _ => y.distance(ky - 1),
    }
}

/// Where a walk is: its cell (and flat index), the crossings taken on each axis, and the next
/// one on each (summed as it goes: in fixed point the sum is the closed form's, exactly).
#[derive(Debug, Clone, Copy)]
struct Cursor {
    i: i64,
    j: i64,
    index: i64,
    kx: i64,
    ky: i64,
    tx: i64,
    ty: i64,
}

impl Cursor {
    /// At cell (i, j) having taken `kx` and `ky` crossings.
    fn at(x: &Crossings, y: &Crossings, (i, j): (i64, i64), (kx, ky): (i64, i64), w: i64) -> Self {
        Cursor {
            i,
            j,
            index: j * w + i,
            kx,
            ky,
            tx: x.at(kx),
            ty: y.at(ky),
        }
    }
}

/// How a stretch of a walk ended.
enum Walked {
    /// The ray enters a blocked cell at this distance.
    Hit(f64),
    /// It leaves the map or passes `end` first.
    Miss,
    /// Its next crossing is the stretch's last (it leaves the block there).
    Left,
}

/// The cell walk of [`walk`] from `c` until a hit, a miss, or the next crossing is x crossing
/// `x_stop` or y crossing `y_stop` (not taken).
#[inline(always)]
fn cells(
    obs: &Obstacles,
    (x, y): (&Crossings, &Crossings),
    c: &mut Cursor,
    end: i64,
    (x_stop, y_stop): (i64, i64),
) -> Walked {
    let blocked = obs.blocked();
    loop {
        if blocked[c.index as usize] {
            return Walked::Hit(entered(x, y, c.kx, c.ky));
        }
        let stop = if c.tx <= c.ty {
            c.kx == x_stop
        } else {
            c.ky == y_stop
        };
        if stop {
            return Walked::Left;
        }
        if !cross(obs, x, y, c, end) {
            return Walked::Miss;
        }
    }
}

/// Takes `c`'s next crossing (x first at a tie): false where it leaves the map or passes
/// `end` (fixed point, as [`fixed`]).
#[inline(always)]
fn cross(obs: &Obstacles, x: &Crossings, y: &Crossings, c: &mut Cursor, end: i64) -> bool {
    let (w, h) = (obs.spec().width as i64, obs.spec().height as i64);
    // A branch-free (mask arithmetic) step was measured slower: it puts the compare and the
    // sums on one dependency chain, where the predicted branch speculates.
    let t = if c.tx <= c.ty {
        let t = c.tx;
        c.i += x.step;
        c.kx += 1;
        c.tx = c.tx.saturating_add(x.delta);
        c.index += x.step;
        if c.i < 0 || c.i >= w {
            return false;
        }
        t
    } else {
        let t = c.ty;
        c.j += y.step;
        c.ky += 1;
        c.ty = c.ty.saturating_add(y.delta);
        c.index += y.step * w;
        if c.j < 0 || c.j >= h {
            return false;
        }
        t
    };
    t <= end
}

/// The start of a walk from grid position (sx, sy) along (dx, dy): its crossings and cursor.
fn start(obs: &Obstacles, sx: f64, sy: f64, dx: f64, dy: f64) -> (Crossings, Crossings, Cursor) {
    let (w, h) = (obs.spec().width as i64, obs.spec().height as i64);
    let (i, j) = (
        (sx.floor() as i64).clamp(0, w - 1),
        (sy.floor() as i64).clamp(0, h - 1),
    );
    let (x, y) = (Crossings::new(sx, i, dx), Crossings::new(sy, j, dy));
    let c = Cursor::at(&x, &y, (i, j), (0, 0), w);
    (x, y, c)
}

/// The Amanatides-Woo walk from grid position (sx, sy), which must lie on the map (up to
/// rounding at its edge), along unit (dx, dy) for at most `end` cells: the distance at which the
/// ray enters its first blocked cell, or None. The same walk as
/// [`super::traversal::Traversal`] (x step first at a corner, the crossings in fixed point):
/// the walk of `marching`'s finish, and of [`Exact`] through the blocks it does not skip.
pub fn walk(obs: &Obstacles, sx: f64, sy: f64, dx: f64, dy: f64, end: f64) -> Option<f64> {
    let (x, y, mut c) = start(obs, sx, sy, dx, dy);
    match cells(obs, (&x, &y), &mut c, fixed(end), (i64::MAX, i64::MAX)) {
        Walked::Hit(t) => Some(t),
        _ => None,
    }
}

/// Side of a block, in cells. On basement_hallways_5cm (1e6 rays, one thread, the CPU time of
/// the C traversal over ours in the same run): 8 cells 2.25x with unknown free over the whole
/// map and 1.07x from free cells with unknown blocking; 16 cells 2.36x / 0.99x (the cell walk
/// alone: 0.95x / 0.75x, benchmarks/results/raycast.md of 2026-12-25).
pub const BLOCK: usize = 8;

/// Which blocks of [`BLOCK`] x [`BLOCK`] cells hold a blocked cell (row-major; the last row and
/// column of blocks may reach past the map).
#[derive(Debug, Clone)]
struct Blocks {
    any: Vec<bool>,
    width: i64,
}

impl Blocks {
    fn new(obs: &Obstacles) -> Self {
        let spec = obs.spec();
        let width = spec.width.div_ceil(BLOCK);
        let mut any = vec![false; width * spec.height.div_ceil(BLOCK)];
        for (k, &b) in obs.blocked().iter().enumerate() {
            if b {
                let (i, j) = (k % spec.width, k / spec.width);
                any[(j / BLOCK) * width + i / BLOCK] = true;
            }
        }
        Blocks {
            any,
            width: width as i64,
        }
    }

    /// Whether the block of cell (i, j) holds a blocked cell.
    #[inline(always)]
    fn holds(&self, i: i64, j: i64) -> bool {
        self.any(i / BLOCK as i64, j / BLOCK as i64)
    }

    /// Whether block (bi, bj) (on the map) holds a blocked cell.
    #[inline(always)]
    fn any(&self, bi: i64, bj: i64) -> bool {
        self.any[(bj * self.width + bi) as usize]
    }

    /// The first and last cell along one axis of block `k` on a map `n` cells across (the
    /// last block stops at the map's edge; a block off the map has its last before its first).
    #[inline(always)]
    fn cells(k: i64, n: i64) -> (i64, i64) {
        if k < 0 {
            return (0, -1);
        }
        let lo = k * BLOCK as i64;
        (lo, (lo + BLOCK as i64).min(n) - 1)
    }
}

/// Amanatides-Woo ray casting on an [`Obstacles`] view, skipping empty blocks.
#[derive(Debug, Clone)]
pub struct Exact {
    obstacles: Obstacles,
    blocks: Blocks,
}

impl Exact {
    /// The caster for `obstacles`.
    pub fn new(obstacles: Obstacles) -> Self {
        let blocks = Blocks::new(&obstacles);
        Exact { obstacles, blocks }
    }

    /// [`walk`]'s range, block by block: through a block holding a blocked cell the cell walk
    /// itself; across empty ones the traversal of the blocks, whose crossings are every
    /// [`BLOCK`]-th of the cells' (summed in fixed point: exactly the cell walk's), and where it
    /// enters a block holding a blocked cell, the cell it enters with the other axis's
    /// crossings the cell walk would have taken by then (those before it; at a tie x first).
    fn skip_walk(&self, sx: f64, sy: f64, dx: f64, dy: f64, end: f64) -> Option<f64> {
        let obs = &self.obstacles;
        let (w, h) = (obs.spec().width as i64, obs.spec().height as i64);
        let end = fixed(end);
        let (x, y, mut c) = start(obs, sx, sy, dx, dy);
        let b = BLOCK as i64;
        loop {
            let ((xlo, xhi), (ylo, yhi)) = (Blocks::cells(c.i / b, w), Blocks::cells(c.j / b, h));
            let mut x_out = x.leaving(c.kx, c.i, xlo, xhi);
            let mut y_out = y.leaving(c.ky, c.j, ylo, yhi);
            if self.blocks.holds(c.i, c.j) {
                match cells(obs, (&x, &y), &mut c, end, (x_out, y_out)) {
                    Walked::Hit(t) => return Some(t),
                    Walked::Miss => return None,
                    Walked::Left => {}
                }
                if !cross(obs, &x, &y, &mut c, end) {
                    return None;
                }
                continue;
            }
            // Empty blocks: from crossing to crossing of the blocks' edges.
            let (mut bi, mut bj) = (c.i / b, c.j / b);
            let (mut tx, mut ty) = (x.at(x_out), y.at(y_out));
            let (kx, ky) = loop {
                if tx <= ty {
                    bi += x.step;
                    let (lo, hi) = Blocks::cells(bi, w);
                    if tx > end || hi < lo {
                        return None;
                    }
                    if self.blocks.any(bi, bj) {
                        break (x_out + 1, y.before(tx, false, c.ky));
                    }
                    x_out += hi - lo + 1;
                    tx = x.at(x_out);
                } else {
                    bj += y.step;
                    let (lo, hi) = Blocks::cells(bj, h);
                    if ty > end || hi < lo {
                        return None;
                    }
                    if self.blocks.any(bi, bj) {
                        break (x.before(ty, true, c.kx), y_out + 1);
                    }
                    y_out += hi - lo + 1;
                    ty = y.at(y_out);
                }
            };
            let cell = (c.i + x.step * (kx - c.kx), c.j + y.step * (ky - c.ky));
            c = Cursor::at(&x, &y, cell, (kx, ky), w);
        }
    }

    /// The grid view this caster reads.
    pub fn obstacles(&self) -> &Obstacles {
        &self.obstacles
    }

    /// Range in cells of a ray settled by [`Obstacles::start`].
    pub fn cast_grid(&self, ray: &GridRay) -> f64 {
        if ray.t_in >= ray.max_t {
            return ray.max_t;
        }
        let (sx, sy) = (ray.gx + ray.t_in * ray.dx, ray.gy + ray.t_in * ray.dy);
        let end = ray.t_out.min(ray.max_t) - ray.t_in;
        match self.skip_walk(sx, sy, ray.dx, ray.dy, end) {
            Some(t) => (ray.t_in + t).min(ray.max_t),
            None => self.obstacles.miss(ray),
        }
    }
}

impl RayCast for Exact {
    fn as_any(&self) -> &dyn std::any::Any {
        self
    }

    fn standard_start(&self) -> Option<&Obstacles> {
        Some(&self.obstacles)
    }

    fn bytes(&self) -> usize {
        self.obstacles.bytes() + self.blocks.any.len()
    }

    fn cast(&self, x: f64, y: f64, theta: f64) -> f64 {
        match self.obstacles.start(x, y, theta) {
            Start::Done(range) => range,
            Start::Ray(ray) => self.cast_grid(&ray) * self.obstacles.spec().resolution,
        }
    }
}
