//! The lanes of the batched ray march (see [`super::batch`]): the bordered byte grid, one ray in
//! flight as scalar state, its step (a jump or one cell of the exact walk, both computed and one
//! kept by a mask), the queue that hands rays to lanes, and the scalar walk of `LANES` rays in
//! turn.

use crate::raycast::{GridRay, Obstacles};

/// Byte of a blocked cell.
pub(crate) const BLOCKED: u8 = 255;
/// Byte of a border cell.
pub(crate) const OFF_MAP: u8 = 254;
/// Largest safe radius stored.
const MAX_RADIUS: f32 = 253.0;

/// Rays stepped in turn by the scalar lanes.
const LANES: usize = 4;

/// The grid as the lanes read it: a byte a cell, with a one-cell border; row-major, `stride` =
/// width + 2.
#[derive(Debug, Clone)]
pub struct Bordered {
    pub(super) cells: Vec<u8>,
    pub(super) stride: usize,
    pub(super) width: i64,
    pub(super) height: i64,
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
    pub(super) fn parked(&self) -> Lane {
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

    /// The bytes: [`BLOCKED`], [`OFF_MAP`], or a free cell's safe radius in whole cells.
    pub(crate) fn codes(&self) -> &[u8] {
        &self.cells
    }

    /// The byte of map cell (i, j).
    #[inline(always)]
    pub(crate) fn code(&self, i: usize, j: usize) -> u8 {
        self.cells[(j + 1) * self.stride + i + 1]
    }

    /// Row-major index step of one row.
    pub(crate) fn stride(&self) -> usize {
        self.stride
    }
}

/// One ray in flight: the state of its walk (distances from where it enters the map, in
/// cells), what a restart needs, and where its answer goes.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Lane {
    /// Bordered index and byte of the cell the ray is in, and the distance it got there.
    pub(super) index: isize,
    pub(super) code: u8,
    pub(super) t: f64,
    /// Distances of the next x and y cell boundaries, and between boundaries.
    pub(super) t_max_x: f64,
    pub(super) t_max_y: f64,
    pub(super) t_delta_x: f64,
    pub(super) t_delta_y: f64,
    /// Index steps of an x and a y move.
    pub(super) step_x: isize,
    pub(super) step_y: isize,
    pub(super) end: f64,
    /// Where the ray enters the map, its direction, and 1 / direction (0 along an axis).
    pub(super) sx: f64,
    pub(super) sy: f64,
    pub(super) dx: f64,
    pub(super) dy: f64,
    pub(super) inv_x: f64,
    pub(super) inv_y: f64,
    /// 1 where the boundary ahead on an axis is the cell's upper one, else 0.
    pub(super) ahead_x: f64,
    pub(super) ahead_y: f64,
    /// +inf along an axis the ray does not move on, else 0.
    pub(super) never_x: f64,
    pub(super) never_y: f64,
    pub(super) ray: usize,
}

/// How a lane's walk ended.
pub(super) enum End {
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
    pub(crate) fn index(&self, i: i64, j: i64) -> isize {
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
    pub(super) fn lane(&self, ray: &GridRay, slot: usize) -> Result<Lane, End> {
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
    pub(super) fn step(&self, lane: &mut Lane) -> Option<End> {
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

    /// Walks the rays of `queue`, `LANES` at a time, after the lanes `live` already in flight.
    pub(super) fn walk_scalar(&self, queue: &mut Queue, live: Vec<Lane>, out: &mut [f64]) {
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
    pub(super) fn finish(&self, queue: &Queue, mut lane: Lane, out: &mut [f64]) {
        let end = loop {
            if let Some(end) = self.step(&mut lane) {
                break end;
            }
        };
        queue.answer(lane.ray, end, out);
    }
}

/// The rays of one batch, handed out to lanes in order, and where their answers go.
pub(super) struct Queue<'a> {
    pub(super) obs: &'a Obstacles,
    pub(super) rays: &'a [(usize, GridRay)],
    pub(super) scale: f64,
    pub(super) next: usize,
}

impl Queue<'_> {
    /// Writes the range of ray `slot` that ended with `end`.
    pub(super) fn answer(&self, slot: usize, end: End, out: &mut [f64]) {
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
    pub(super) fn take(&mut self, grid: &Bordered, out: &mut [f64]) -> Option<Lane> {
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
