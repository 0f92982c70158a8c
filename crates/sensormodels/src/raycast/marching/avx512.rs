//! The AVX-512 back-end of the batched ray march: two groups of eight lanes in vector
//! registers, stepped in turn with gathered loads, chosen at run time where the processor has
//! AVX-512F and DQ (2.5x the single-ray march on the 2-core Xeon).

use super::lanes::{Bordered, End, Lane, Queue, OFF_MAP};

/// Rays a step of the AVX-512 walk moves (one f64 vector), and groups of them in flight: two
/// groups hide most of a group's gather latency; three were slower on the 2-core Xeon (the tail
/// of a 360-beam scan grows), one 20 % slower.
pub(super) const WIDE: usize = 8;
pub(super) const GROUPS: usize = 2;

/// Whether this CPU runs [`Bordered::walk_wide`].
#[cfg(target_arch = "x86_64")]
pub(super) fn wide_available() -> bool {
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
#[derive(Clone, Copy)]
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
    /// The group's lanes into registers. Inlined, and its rows a plain loop: out of line,
    /// with `array::from_fn` for the rows, it cost marching 0.83-0.89x after an unrelated
    /// change to the crate (cddt's, a76900c) moved the build's inlining.
    #[inline]
    #[target_feature(enable = "avx512f,avx512dq")]
    unsafe fn load(wide: &Wide) -> Regs {
        use std::arch::x86_64::*;
        let f = |row: usize| _mm512_load_pd(wide.f[row].as_ptr());
        let int = |row: usize| _mm512_load_si512(wide.i[row].as_ptr() as *const _);
        let mut rows = [_mm512_setzero_pd(); 13];
        for (k, row) in rows.iter_mut().enumerate() {
            *row = f(k + 3);
        }
        Regs {
            t: f(0),
            t_max_x: f(1),
            t_max_y: f(2),
            index: int(0),
            code: int(1),
            f: rows,
            step_x: int(2),
            step_y: int(3),
        }
    }

    #[inline]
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
    pub(super) unsafe fn walk_wide(&self, queue: &mut Queue, out: &mut [f64]) -> Vec<Lane> {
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
            // Plain loops over the groups, not `array::from_fn`: a closure given to a generic
            // function is inlined here or not as the build's codegen units fall, and a change
            // elsewhere in the crate once left the step's closure out of line (the registers
            // through memory every step: 0.83x).
            let mut regs = [Regs::load(&wide[0]); GROUPS];
            for g in 1..GROUPS {
                regs[g] = Regs::load(&wide[g]);
            }
            let stops = loop {
                let mut stops = [regs[0].step(&c); GROUPS];
                for g in 1..GROUPS {
                    stops[g] = regs[g].step(&c);
                }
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
