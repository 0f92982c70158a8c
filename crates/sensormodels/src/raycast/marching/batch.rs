//! Ray marching of [`super::Marching`] for batches of rays (a scan's beams, a chunk of
//! rays): the hot path of the beam model's fused scoring with an exact caster.
//!
//! Each step of a ray is either a jump or one cell of the exact (Amanatides-Woo) walk. A free
//! cell holds its safe radius r, whole cells: no blocked cell is within r of any point of it
//! (the distance transform less sqrt(2)). In a cell with r > 0 the ray jumps r cells on and the
//! walk restarts where it lands; in a cell with r = 0 (next to an obstacle) it walks one cell,
//! testing the cell it enters as `walk` does. On basement_hallways a ray of 80 cells takes about
//! 7 jumps and 5 walk steps instead of 80 steps.
//!
//! Why this shape: a step is a chain of dependent operations ending in a load, so one ray at a
//! time leaves the CPU waiting. Here the two kinds of step are both computed and one kept by a
//! mask (no branch but "this ray ended", taken once a ray), and many rays step in turn: `LANES`
//! scalar lanes, or, where the CPU has AVX-512, two groups of eight rays in vector registers with
//! gathered loads (chosen at run time; 2.5x the single-ray march on the 2-core Xeon). A lane whose
//! ray ends takes the next ray of the batch.
//!
//! The grid is read as one byte a cell, with a one-cell `OFF_MAP` border, so no step needs a
//! bounds check: a ray leaving the map steps onto the border first. The ranges equal the exact
//! walk's up to the rounding of the restarts (tested against `Exact` on random grids).

use crate::raycast::{GridRay, Obstacles, Start};

/// Byte of a blocked cell.
const BLOCKED: u8 = 255;
/// Byte of a border cell.
const OFF_MAP: u8 = 254;
/// Largest safe radius stored.
const MAX_RADIUS: f32 = 253.0;

/// Rays stepped in turn by the scalar lanes.
const LANES: usize = 4;

/// The grid as the lanes read it: a byte a cell, with a one-cell border; row-major, `stride` =
/// width + 2.
#[derive(Debug, Clone)]
pub struct Bordered {
    cells: Vec<u8>,
    stride: usize,
    width: i64,
    height: i64,
}

impl Bordered {
    /// The bordered copy of `obs`'s mask, free cell k with safe radius `radius(k)` (cells,
    /// rounded down, at most 253).
    pub fn with_radii(obs: &Obstacles, radius: impl Fn(usize) -> f32) -> Self {
        let spec = obs.spec();
        let stride = spec.width + 2;
        // Eight bytes more: the AVX-512 walk reads eight bytes at a cell (and keeps the first),
        // and parks a lane without a ray on the first of them, a free cell.
        let mut cells = vec![OFF_MAP; stride * (spec.height + 2) + 8];
        let park = cells.len() - 8;
        cells[park] = 0;
        for (k, &b) in obs.blocked().iter().enumerate() {
            let (i, j) = (k % spec.width, k / spec.width);
            cells[(j + 1) * stride + i + 1] = if b {
                BLOCKED
            } else {
                radius(k).clamp(0.0, MAX_RADIUS) as u8
            };
        }
        Bordered {
            cells,
            stride,
            width: spec.width as i64,
            height: spec.height as i64,
        }
    }

    /// The lane that stands still on the parking byte and never ends: a lane without a ray.
    fn parked(&self) -> Lane {
        Lane {
            index: (self.cells.len() - 8) as isize,
            t_max_x: f64::INFINITY,
            t_max_y: f64::INFINITY,
            end: f64::INFINITY,
            ray: usize::MAX,
            ..Lane::default()
        }
    }

    /// Bytes held.
    pub fn bytes(&self) -> usize {
        self.cells.len()
    }
}

/// One ray in flight: the state of its walk (distances from where it enters the map, in
/// cells), what a restart needs, and where its answer goes.
#[derive(Debug, Clone, Copy, Default)]
struct Lane {
    /// Bordered index and byte of the cell the ray is in, and the distance it got there.
    index: isize,
    code: u8,
    t: f64,
    /// Distances of the next x and y cell boundaries, and between boundaries.
    t_max_x: f64,
    t_max_y: f64,
    t_delta_x: f64,
    t_delta_y: f64,
    /// Index steps of an x and a y move.
    step_x: isize,
    step_y: isize,
    end: f64,
    /// Where the ray enters the map, its direction, and 1 / direction (0 along an axis).
    sx: f64,
    sy: f64,
    dx: f64,
    dy: f64,
    inv_x: f64,
    inv_y: f64,
    /// 1 where the boundary ahead on an axis is the cell's upper one, else 0.
    ahead_x: f64,
    ahead_y: f64,
    /// +inf along an axis the ray does not move on, else 0.
    never_x: f64,
    never_y: f64,
    ray: usize,
}

/// How a lane's walk ended.
enum End {
    /// Enters a blocked cell at this distance from where it entered the map.
    Hit(f64),
    /// Leaves the map or passes `end` first.
    Miss,
    /// Enters the map beyond the longest range.
    Beyond,
}

/// `a` where `mask` is all ones, `b` where it is zero.
#[inline(always)]
fn select(mask: u64, a: f64, b: f64) -> f64 {
    f64::from_bits((a.to_bits() & mask) | (b.to_bits() & !mask))
}

/// All ones if `c`, else zero.
#[inline(always)]
fn mask(c: bool) -> u64 {
    (c as u64).wrapping_neg()
}

impl Bordered {
    /// Row-major index of map cell (i, j) in the bordered copy.
    #[inline(always)]
    fn index(&self, i: i64, j: i64) -> isize {
        ((j + 1) * self.stride as i64 + i + 1) as isize
    }

    /// The cell holding the point at distance `t` along the lane's ray, which must be on the
    /// map up to rounding: its index and the distances of its boundaries ahead.
    #[inline(always)]
    fn cell_at(&self, lane: &Lane, t: f64) -> (isize, f64, f64) {
        let (px, py) = (lane.sx + t * lane.dx, lane.sy + t * lane.dy);
        // Truncation is floor for the non-negative positions; a rounding below 0 clamps to 0.
        let i = unsafe { px.to_int_unchecked::<i64>() }.clamp(0, self.width - 1);
        let j = unsafe { py.to_int_unchecked::<i64>() }.clamp(0, self.height - 1);
        let t_max_x = (i as f64 + lane.ahead_x - lane.sx) * lane.inv_x + lane.never_x;
        let t_max_y = (j as f64 + lane.ahead_y - lane.sy) * lane.inv_y + lane.never_y;
        (self.index(i, j), t_max_x, t_max_y)
    }

    /// The lane walking `ray` (settled by [`Obstacles::start`]) from where it enters the map,
    /// or its end if it ends in its first cell or before.
    fn lane(&self, ray: &GridRay, slot: usize) -> Result<Lane, End> {
        if ray.t_in >= ray.max_t {
            return Err(End::Beyond);
        }
        let inv = |d: f64| if d == 0.0 { 0.0 } else { 1.0 / d };
        let never = |d: f64| if d == 0.0 { f64::INFINITY } else { 0.0 };
        let axis = |d: f64| (d > 0.0) as isize - (d < 0.0) as isize;
        let mut lane = Lane {
            sx: ray.gx + ray.t_in * ray.dx,
            sy: ray.gy + ray.t_in * ray.dy,
            dx: ray.dx,
            dy: ray.dy,
            inv_x: inv(ray.dx),
            inv_y: inv(ray.dy),
            t_delta_x: inv(ray.dx).abs() + never(ray.dx),
            t_delta_y: inv(ray.dy).abs() + never(ray.dy),
            ahead_x: if ray.dx > 0.0 { 1.0 } else { 0.0 },
            ahead_y: if ray.dy > 0.0 { 1.0 } else { 0.0 },
            never_x: never(ray.dx),
            never_y: never(ray.dy),
            step_x: axis(ray.dx),
            step_y: axis(ray.dy) * self.stride as isize,
            end: ray.t_out.min(ray.max_t) - ray.t_in,
            ray: slot,
            ..Lane::default()
        };
        (lane.index, lane.t_max_x, lane.t_max_y) = self.cell_at(&lane, 0.0);
        lane.code = self.cells[lane.index as usize];
        if lane.code == BLOCKED {
            return Err(End::Hit(0.0));
        }
        Ok(lane)
    }

    /// One branch-free step of `lane`: a jump of the current cell's safe radius if it has one,
    /// else one cell of the exact walk; Some(end) when the walk is over. The walk's step tests
    /// as `walk` does: past `end` first, then off the map, then blocked. A jump lands on a free
    /// cell (nothing blocked lies within the radius) unless it reaches `end`.
    #[inline(always)]
    fn step(&self, lane: &mut Lane) -> Option<End> {
        // The exact walk's next cell.
        let x_first = mask(lane.t_max_x <= lane.t_max_y);
        let t_walk = lane.t_max_x.min(lane.t_max_y);
        let index_walk =
            lane.index + lane.step_y + ((lane.step_x - lane.step_y) & x_first as isize);
        let code_walk = unsafe { *self.cells.get_unchecked(index_walk as usize) };
        // The jump's landing cell.
        let t_jump = lane.t + f64::from(lane.code);
        let (index_jump, t_max_x_jump, t_max_y_jump) = self.cell_at(lane, t_jump.min(lane.end));
        let code_jump = unsafe { *self.cells.get_unchecked(index_jump as usize) };
        let jumping = lane.code > 0;
        let walk_ends = code_walk >= OFF_MAP || t_walk > lane.end;
        if (jumping && t_jump >= lane.end) || (!jumping && walk_ends) {
            return Some(if jumping || t_walk > lane.end || code_walk == OFF_MAP {
                End::Miss
            } else {
                End::Hit(t_walk)
            });
        }
        let jump = mask(jumping);
        lane.t = select(jump, t_jump, t_walk);
        lane.t_max_x = select(
            jump,
            t_max_x_jump,
            lane.t_max_x + select(x_first, lane.t_delta_x, 0.0),
        );
        lane.t_max_y = select(
            jump,
            t_max_y_jump,
            lane.t_max_y + select(x_first, 0.0, lane.t_delta_y),
        );
        lane.index = (index_jump & jump as isize) | (index_walk & !jump as isize);
        lane.code = if jumping { code_jump } else { code_walk };
        None
    }

    /// Walks every ray `(k, ray)` of `rays` (settled by [`Obstacles::start`]) and writes its
    /// range, as [`super::exact::Exact::cast_grid`] gives it in cells, times `scale` to `out[k]`.
    pub fn walk_all(
        &self,
        obs: &Obstacles,
        rays: &[(usize, GridRay)],
        scale: f64,
        out: &mut [f64],
    ) {
        let mut queue = Queue {
            obs,
            rays,
            scale,
            next: 0,
        };
        #[cfg(target_arch = "x86_64")]
        if rays.len() >= 2 * GROUPS * WIDE && wide_available() {
            // SAFETY: the CPU has the features the function enables (checked above).
            let live = unsafe { self.walk_wide(&mut queue, out) };
            return self.walk_scalar(&mut queue, live, out);
        }
        self.walk_scalar(&mut queue, Vec::new(), out);
    }

    /// Walks the rays of `queue`, `LANES` at a time, after the lanes `live` already in flight.
    fn walk_scalar(&self, queue: &mut Queue, live: Vec<Lane>, out: &mut [f64]) {
        let mut lanes = [Lane::default(); LANES];
        let mut n = 0;
        for lane in live {
            if n == LANES {
                self.finish(queue, lane, out);
            } else {
                lanes[n] = lane;
                n += 1;
            }
        }
        while n < LANES {
            match queue.take(self, out) {
                Some(lane) => lanes[n] = lane,
                None => break,
            }
            n += 1;
        }
        if n == LANES {
            'full: loop {
                for l in 0..LANES {
                    if let Some(end) = self.step(&mut lanes[l]) {
                        queue.answer(lanes[l].ray, end, out);
                        match queue.take(self, out) {
                            Some(lane) => lanes[l] = lane,
                            None => {
                                lanes.swap(l, LANES - 1);
                                n = LANES - 1;
                                break 'full;
                            }
                        }
                    }
                }
            }
        }
        for lane in &lanes[..n] {
            self.finish(queue, *lane, out);
        }
    }

    /// Walks one lane to its end, alone.
    fn finish(&self, queue: &Queue, mut lane: Lane, out: &mut [f64]) {
        let end = loop {
            if let Some(end) = self.step(&mut lane) {
                break end;
            }
        };
        queue.answer(lane.ray, end, out);
    }
}

/// The rays of one batch, handed out to lanes in order, and where their answers go.
struct Queue<'a> {
    obs: &'a Obstacles,
    rays: &'a [(usize, GridRay)],
    scale: f64,
    next: usize,
}

impl Queue<'_> {
    /// Writes the range of ray `slot` that ended with `end`.
    fn answer(&self, slot: usize, end: End, out: &mut [f64]) {
        let (k, ray) = &self.rays[slot];
        out[*k] = self.scale
            * match end {
                End::Hit(t) => (ray.t_in + t).min(ray.max_t),
                End::Miss => self.obs.miss(ray),
                End::Beyond => ray.max_t,
            };
    }

    /// The next ray that needs walking, answering those that end at once; None when they run
    /// out.
    fn take(&mut self, grid: &Bordered, out: &mut [f64]) -> Option<Lane> {
        while self.next < self.rays.len() {
            let slot = self.next;
            self.next += 1;
            match grid.lane(&self.rays[slot].1, slot) {
                Ok(lane) => return Some(lane),
                Err(end) => self.answer(slot, end, out),
            }
        }
        None
    }
}

/// Rays a step of the AVX-512 walk moves (one f64 vector), and groups of them in flight: two
/// groups hide most of a group's gather latency; three were slower on the 2-core Xeon (the tail
/// of a 360-beam scan grows), one 20 % slower.
const WIDE: usize = 8;
const GROUPS: usize = 2;

/// Whether this CPU runs [`Bordered::walk_wide`].
#[cfg(target_arch = "x86_64")]
fn wide_available() -> bool {
    is_x86_feature_detected!("avx512f") && is_x86_feature_detected!("avx512dq")
}

/// The lanes of the AVX-512 walk, one array per field (structure of arrays), so that a refill
/// writes one lane's scalars and the registers reload with one load a field.
#[derive(Default)]
#[repr(C, align(64))]
struct Wide {
    f: [[f64; WIDE]; 16],
    i: [[i64; WIDE]; 4],
    ray: [usize; WIDE],
}

impl Wide {
    fn put(&mut self, l: usize, lane: Lane) {
        let f = [
            lane.t,
            lane.t_max_x,
            lane.t_max_y,
            lane.t_delta_x,
            lane.t_delta_y,
            lane.end,
            lane.sx,
            lane.sy,
            lane.dx,
            lane.dy,
            lane.inv_x,
            lane.inv_y,
            lane.ahead_x,
            lane.ahead_y,
            lane.never_x,
            lane.never_y,
        ];
        for (row, v) in self.f.iter_mut().zip(f) {
            row[l] = v;
        }
        let i = [
            lane.index as i64,
            i64::from(lane.code),
            lane.step_x as i64,
            lane.step_y as i64,
        ];
        for (row, v) in self.i.iter_mut().zip(i) {
            row[l] = v;
        }
        self.ray[l] = lane.ray;
    }

    fn get(&self, l: usize) -> Lane {
        let f = |row: usize| self.f[row][l];
        Lane {
            index: self.i[0][l] as isize,
            code: self.i[1][l] as u8,
            t: f(0),
            t_max_x: f(1),
            t_max_y: f(2),
            t_delta_x: f(3),
            t_delta_y: f(4),
            step_x: self.i[2][l] as isize,
            step_y: self.i[3][l] as isize,
            end: f(5),
            sx: f(6),
            sy: f(7),
            dx: f(8),
            dy: f(9),
            inv_x: f(10),
            inv_y: f(11),
            ahead_x: f(12),
            ahead_y: f(13),
            never_x: f(14),
            never_y: f(15),
            ray: self.ray[l],
        }
    }
}

/// One group of eight lanes in AVX-512 registers: the changing state, then the constants.
#[cfg(target_arch = "x86_64")]
#[derive(Clone, Copy)]
struct Regs {
    t: std::arch::x86_64::__m512d,
    t_max_x: std::arch::x86_64::__m512d,
    t_max_y: std::arch::x86_64::__m512d,
    index: std::arch::x86_64::__m512i,
    code: std::arch::x86_64::__m512i,
    f: [std::arch::x86_64::__m512d; 13],
    step_x: std::arch::x86_64::__m512i,
    step_y: std::arch::x86_64::__m512i,
}

/// What a group's step leaves for the lanes that stop: which stop, and the walk's values.
#[cfg(target_arch = "x86_64")]
struct Stops {
    stop: u8,
    jumping: u8,
    t_walk: std::arch::x86_64::__m512d,
    code_walk: std::arch::x86_64::__m512i,
}

/// The grid constants of a step.
#[cfg(target_arch = "x86_64")]
struct Consts {
    base: *const i64,
    last_i: std::arch::x86_64::__m512i,
    last_j: std::arch::x86_64::__m512i,
    stride: std::arch::x86_64::__m512d,
    corner: std::arch::x86_64::__m512d,
}

#[cfg(target_arch = "x86_64")]
impl Regs {
    #[target_feature(enable = "avx512f,avx512dq")]
    unsafe fn load(wide: &Wide) -> Regs {
        use std::arch::x86_64::*;
        let f = |row: usize| _mm512_load_pd(wide.f[row].as_ptr());
        let int = |row: usize| _mm512_load_si512(wide.i[row].as_ptr() as *const _);
        Regs {
            t: f(0),
            t_max_x: f(1),
            t_max_y: f(2),
            index: int(0),
            code: int(1),
            f: std::array::from_fn(|k| f(k + 3)),
            step_x: int(2),
            step_y: int(3),
        }
    }

    #[target_feature(enable = "avx512f,avx512dq")]
    unsafe fn store(&self, wide: &mut Wide) {
        use std::arch::x86_64::*;
        _mm512_store_pd(wide.f[0].as_mut_ptr(), self.t);
        _mm512_store_pd(wide.f[1].as_mut_ptr(), self.t_max_x);
        _mm512_store_pd(wide.f[2].as_mut_ptr(), self.t_max_y);
        _mm512_store_si512(wide.i[0].as_mut_ptr() as *mut _, self.index);
        _mm512_store_si512(wide.i[1].as_mut_ptr() as *mut _, self.code);
    }

    /// [`Bordered::step`] on eight lanes, the same arithmetic (up to fused multiply-adds).
    #[inline]
    #[target_feature(enable = "avx512f,avx512dq")]
    unsafe fn step(&mut self, c: &Consts) -> Stops {
        use std::arch::x86_64::*;
        let [t_delta_x, t_delta_y, end, sx, sy, dx, dy, inv_x, inv_y, ahead_x, ahead_y, never_x, never_y] =
            self.f;
        let byte = _mm512_set1_epi64(0xff);
        let zero = _mm512_setzero_si512();
        // The exact walk's next cell.
        let x_first = _mm512_cmp_pd_mask::<_CMP_LE_OQ>(self.t_max_x, self.t_max_y);
        let t_walk = _mm512_min_pd(self.t_max_x, self.t_max_y);
        let index_walk = _mm512_mask_blend_epi64(
            x_first,
            _mm512_add_epi64(self.index, self.step_y),
            _mm512_add_epi64(self.index, self.step_x),
        );
        let code_walk = _mm512_and_si512(_mm512_i64gather_epi64::<1>(index_walk, c.base), byte);
        // The jump's landing cell; its index in f64 (exact for these integers, and a shorter
        // chain than a 64-bit integer multiply).
        let t_jump = _mm512_add_pd(self.t, _mm512_cvtepi64_pd(self.code));
        let at = _mm512_min_pd(t_jump, end);
        let cell = |v: __m512d, last: __m512i| {
            _mm512_cvtepi64_pd(_mm512_min_epi64(
                _mm512_max_epi64(_mm512_cvttpd_epi64(v), zero),
                last,
            ))
        };
        let i = cell(_mm512_fmadd_pd(at, dx, sx), c.last_i);
        let j = cell(_mm512_fmadd_pd(at, dy, sy), c.last_j);
        let boundary = |cell: __m512d, ahead, s, inv, never| {
            _mm512_fmadd_pd(_mm512_sub_pd(_mm512_add_pd(cell, ahead), s), inv, never)
        };
        let t_max_x_jump = boundary(i, ahead_x, sx, inv_x, never_x);
        let t_max_y_jump = boundary(j, ahead_y, sy, inv_y, never_y);
        let index_jump =
            _mm512_cvttpd_epi64(_mm512_fmadd_pd(j, c.stride, _mm512_add_pd(i, c.corner)));
        let code_jump = _mm512_and_si512(_mm512_i64gather_epi64::<1>(index_jump, c.base), byte);
        // Which walks end, as the scalar step decides.
        let jumping = _mm512_cmpgt_epi64_mask(self.code, zero);
        let walk_ends = _mm512_cmpge_epi64_mask(code_walk, _mm512_set1_epi64(i64::from(OFF_MAP)))
            | _mm512_cmp_pd_mask::<_CMP_GT_OQ>(t_walk, end);
        let jump_ends = _mm512_cmp_pd_mask::<_CMP_GE_OQ>(t_jump, end);
        let stop = (jumping & jump_ends) | (!jumping & walk_ends);
        let t_max_x_walk = _mm512_mask_add_pd(self.t_max_x, x_first, self.t_max_x, t_delta_x);
        let t_max_y_walk = _mm512_mask_add_pd(self.t_max_y, !x_first, self.t_max_y, t_delta_y);
        self.t = _mm512_mask_blend_pd(jumping, t_walk, t_jump);
        self.t_max_x = _mm512_mask_blend_pd(jumping, t_max_x_walk, t_max_x_jump);
        self.t_max_y = _mm512_mask_blend_pd(jumping, t_max_y_walk, t_max_y_jump);
        self.index = _mm512_mask_blend_epi64(jumping, index_walk, index_jump);
        self.code = _mm512_mask_blend_epi64(jumping, code_walk, code_jump);
        Stops {
            stop,
            jumping,
            t_walk,
            code_walk,
        }
    }
}

impl Bordered {
    /// The walk of [`Bordered::step`] for `GROUPS` groups of eight rays in AVX-512 registers,
    /// stepped in turn so that their chains of dependent gathers overlap. Walks rays of `queue`
    /// until it runs dry; returns the lanes still in flight then.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512dq")]
    unsafe fn walk_wide(&self, queue: &mut Queue, out: &mut [f64]) -> Vec<Lane> {
        use std::arch::x86_64::*;
        let mut wide: [Wide; GROUPS] = Default::default();
        let mut live = 0;
        for l in 0..GROUPS * WIDE {
            let lane = queue.take(self, out).unwrap_or_else(|| self.parked());
            live += usize::from(lane.ray != usize::MAX);
            wide[l / WIDE].put(l % WIDE, lane);
        }
        let c = Consts {
            base: self.cells.as_ptr() as *const i64,
            last_i: _mm512_set1_epi64(self.width - 1),
            last_j: _mm512_set1_epi64(self.height - 1),
            stride: _mm512_set1_pd(self.stride as f64),
            corner: _mm512_set1_pd(self.stride as f64 + 1.0),
        };
        // Once the queue runs dry the lanes park one by one; the last few finish alone.
        while live > WIDE / 2 {
            let mut regs: [Regs; GROUPS] = std::array::from_fn(|g| Regs::load(&wide[g]));
            let stops: [Stops; GROUPS] = loop {
                let stops = std::array::from_fn(|g| regs[g].step(&c));
                if stops.iter().any(|s| s.stop != 0) {
                    break stops;
                }
            };
            for (g, s) in stops.iter().enumerate() {
                regs[g].store(&mut wide[g]);
                live -= self.refill(queue, &mut wide[g], s, out);
            }
        }
        (0..GROUPS * WIDE)
            .filter(|&l| wide[l / WIDE].ray[l % WIDE] != usize::MAX)
            .map(|l| wide[l / WIDE].get(l % WIDE))
            .collect()
    }

    /// Answers the lanes of `wide` that `stops` says ended and gives them new rays, or parks
    /// them when the queue is dry; returns how many it parked.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx512f,avx512dq")]
    unsafe fn refill(
        &self,
        queue: &mut Queue,
        wide: &mut Wide,
        stops: &Stops,
        out: &mut [f64],
    ) -> usize {
        use std::arch::x86_64::*;
        let (mut t_walk, mut code_walk) = ([0.0; WIDE], [0i64; WIDE]);
        _mm512_storeu_pd(t_walk.as_mut_ptr(), stops.t_walk);
        _mm512_storeu_si512(code_walk.as_mut_ptr() as *mut _, stops.code_walk);
        let mut parked = 0;
        for l in (0..WIDE).filter(|l| stops.stop & (1 << l) != 0) {
            let missed = stops.jumping & (1 << l) != 0
                || t_walk[l] > wide.f[5][l]
                || code_walk[l] == i64::from(OFF_MAP);
            let end = if missed {
                End::Miss
            } else {
                End::Hit(t_walk[l])
            };
            queue.answer(wide.ray[l], end, out);
            let lane = queue.take(self, out).unwrap_or_else(|| self.parked());
            parked += usize::from(lane.ray == usize::MAX);
            wide.put(l, lane);
        }
        parked
    }
}

impl Bordered {
    /// Casts the rays `(x, y, theta)` = `ray(k)`, k < n, into `out` (metres), as
    /// [`super::RayCast::cast`] would one by one: settled by [`Obstacles::start`], then walked.
    pub fn cast_batch(
        &self,
        obs: &Obstacles,
        n: usize,
        ray: impl Fn(usize) -> (f64, f64, f64),
        out: &mut [f64],
    ) {
        let mut walks = Vec::with_capacity(n);
        for (k, value) in out.iter_mut().enumerate().take(n) {
            let (x, y, theta) = ray(k);
            match obs.start(x, y, theta) {
                Start::Done(range) => *value = range,
                Start::Ray(r) => walks.push((k, r)),
            }
        }
        self.walk_all(obs, &walks, obs.spec().resolution, out);
    }

    /// [`super::RayCast::cast_many`] on the lanes.
    pub fn cast_many(&self, obs: &Obstacles, rays: &[f64], out: &mut [f64]) {
        let at = |k: usize| (rays[3 * k], rays[3 * k + 1], rays[3 * k + 2]);
        self.cast_batch(obs, out.len().min(rays.len() / 3), at, out);
    }

    /// [`super::RayCast::cast_scan`] on the lanes.
    pub fn cast_scan(
        &self,
        obs: &Obstacles,
        (x, y, theta): (f64, f64, f64),
        angles: &[f64],
        out: &mut [f64],
    ) {
        if !obs.blocked_scan(x, y, theta, angles, out) {
            self.cast_batch(obs, angles.len(), |k| (x, y, theta + angles[k]), out);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::distance::distance_transform;
    use crate::grid::{Grid, GridSpec};
    use crate::raycast::{OffMap, Unknown};

    /// The scalar lanes and the AVX-512 groups (where the CPU has them) give the same ranges on
    /// a cluttered grid, for a batch long enough to fill, refill and park the groups.
    #[test]
    fn scalar_and_wide_walks_agree() {
        let (w, h) = (70, 50);
        let mut state = 12345u64;
        let codes: Vec<u8> = (0..w * h)
            .map(|_| {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                u8::from((state >> 33).is_multiple_of(40))
            })
            .collect();
        let grid = Grid::from_codes(GridSpec::new(w, h, 0.05, 0.0, 0.0).unwrap(), &codes).unwrap();
        let obs = Obstacles::new(&grid, 3.0, Unknown::Free, OffMap::MaxRange).unwrap();
        let distance = distance_transform(obs.blocked(), w, h);
        let bordered = Bordered::with_radii(&obs, |k| distance[k] - 1.5);
        let rays: Vec<(usize, GridRay)> = (0..500)
            .filter_map(|k| {
                let (x, y, theta) = (
                    0.1 + 0.006 * k as f64,
                    1.2 + 0.001 * k as f64,
                    0.37 * k as f64,
                );
                match obs.start(x, y, theta) {
                    Start::Ray(ray) => Some((k, ray)),
                    Start::Done(_) => None,
                }
            })
            .collect();
        assert!(rays.len() > 4 * GROUPS * WIDE);
        let (mut all, mut scalar) = (vec![f64::NAN; 500], vec![f64::NAN; 500]);
        bordered.walk_all(&obs, &rays, 1.0, &mut all);
        let mut queue = Queue {
            obs: &obs,
            rays: &rays,
            scale: 1.0,
            next: 0,
        };
        bordered.walk_scalar(&mut queue, Vec::new(), &mut scalar);
        for (k, _) in &rays {
            assert!(
                (all[*k] - scalar[*k]).abs() < 1e-9,
                "ray {k}: {} vs {}",
                all[*k],
                scalar[*k]
            );
            assert!(all[*k].is_finite(), "ray {k} unanswered");
        }
    }
}
