//! The likelihood field's scoring kernels: the sum of the bordered log p table over a scan's
//! end points in one sensor frame, by AVX-512 (sixteen points a step, the last masked), AVX2 +
//! FMA (eight) or scalar code, chosen at run time (the wheel stays portable). Every index is
//! clamped into the table, whose one-cell border holds the off-map value.

/// The bordered log p table, row-major: `rows` rows of `cols` values.
pub struct Table<'a> {
    /// The values.
    pub values: &'a [f32],
    /// Values per row.
    pub cols: usize,
    /// Rows.
    pub rows: usize,
}

/// A scan's end points in the sensor frame, in cells, laid out for the scoring kernels.
#[derive(Debug, Clone, Default)]
pub struct ScanPoints {
    /// x of each end point.
    pub x: Vec<f32>,
    /// y of each end point.
    pub y: Vec<f32>,
    /// For a range-law field: each point's row of log p and the weight of the next (see the
    /// field's range law); empty otherwise.
    pub rows: Vec<(u32, f32)>,
}

impl ScanPoints {
    /// The number of end points.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }
}

/// The scoring loop the processor can run, checked once per call (the wheel stays portable).
#[derive(Debug, Clone, Copy)]
pub enum Kernel {
    #[cfg(target_arch = "x86_64")]
    Avx512,
    #[cfg(target_arch = "x86_64")]
    Avx2,
    Scalar,
}

impl Kernel {
    /// The fastest kernel this processor runs.
    pub fn detect() -> Kernel {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx512f") {
                return Kernel::Avx512;
            }
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                return Kernel::Avx2;
            }
        }
        Kernel::Scalar
    }
}

impl Kernel {
    /// Sum of the table's values at the cells of `points` in `frame`.
    pub fn sum(self, table: &Table, points: &ScanPoints, frame: [f32; 4]) -> f64 {
        match self {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: the kernel was chosen for features the processor has; every index is
            // clamped into the table.
            Kernel::Avx512 => unsafe { sum_avx512(table, points, frame) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: as above.
            Kernel::Avx2 => unsafe { sum_avx2(table, points, frame) },
            Kernel::Scalar => sum_scalar(table, points, frame, 0),
        }
    }
}

impl Table<'_> {
    /// Index of the cell holding (gx, gy) (bordered cell units), clamped into the table.
    #[inline]
    pub(super) fn index(&self, gx: f32, gy: f32) -> usize {
        let i = (gx.floor().max(0.0) as usize).min(self.cols - 1);
        let j = (gy.floor().max(0.0) as usize).min(self.rows - 1);
        j * self.cols + i
    }
}

/// The scalar kernel, from end point `first` on (the vector kernels' tail).
pub(super) fn sum_scalar(
    table: &Table,
    points: &ScanPoints,
    [px, py, c, s]: [f32; 4],
    first: usize,
) -> f64 {
    let mut total = 0.0f32;
    for k in first..points.x.len() {
        let (ex, ey) = (points.x[k], points.y[k]);
        total += table.values[table.index(px + c * ex - s * ey, py + s * ex + c * ey)];
    }
    f64::from(total)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
/// The AVX2 + FMA kernel, eight end points a step and a scalar tail.
///
/// # Safety
/// The processor must have AVX2 and FMA ([`Kernel::detect`]).
pub(super) unsafe fn sum_avx2(table: &Table, points: &ScanPoints, frame: [f32; 4]) -> f64 {
    use std::arch::x86_64::*;
    let [px, py, c, s] = frame;
    let (px, py, c, s) = (
        _mm256_set1_ps(px),
        _mm256_set1_ps(py),
        _mm256_set1_ps(c),
        _mm256_set1_ps(s),
    );
    let zero = _mm256_setzero_ps();
    let (last_i, last_j) = (
        _mm256_set1_ps((table.cols - 1) as f32),
        _mm256_set1_ps((table.rows - 1) as f32),
    );
    let cols = _mm256_set1_epi32(table.cols as i32);
    let mut acc = _mm256_setzero_ps();
    let n = points.x.len() / 8 * 8;
    for k in (0..n).step_by(8) {
        let ex = _mm256_loadu_ps(points.x.as_ptr().add(k));
        let ey = _mm256_loadu_ps(points.y.as_ptr().add(k));
        let gx = _mm256_fmadd_ps(c, ex, _mm256_fnmadd_ps(s, ey, px));
        let gy = _mm256_fmadd_ps(s, ex, _mm256_fmadd_ps(c, ey, py));
        let i = _mm256_min_ps(_mm256_max_ps(_mm256_floor_ps(gx), zero), last_i);
        let j = _mm256_min_ps(_mm256_max_ps(_mm256_floor_ps(gy), zero), last_j);
        let index = _mm256_add_epi32(
            _mm256_mullo_epi32(_mm256_cvttps_epi32(j), cols),
            _mm256_cvttps_epi32(i),
        );
        acc = _mm256_add_ps(acc, _mm256_i32gather_ps::<4>(table.values.as_ptr(), index));
    }
    let mut lanes = [0f32; 8];
    _mm256_storeu_ps(lanes.as_mut_ptr(), acc);
    lanes.iter().map(|&v| f64::from(v)).sum::<f64>() + sum_scalar(table, points, frame, n)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
/// The AVX-512 kernel, sixteen end points a step.
///
/// # Safety
/// The processor must have AVX-512F ([`Kernel::detect`]).
pub(super) unsafe fn sum_avx512(table: &Table, points: &ScanPoints, frame: [f32; 4]) -> f64 {
    use std::arch::x86_64::*;
    let [px, py, c, s] = frame;
    let (px, py, c, s) = (
        _mm512_set1_ps(px),
        _mm512_set1_ps(py),
        _mm512_set1_ps(c),
        _mm512_set1_ps(s),
    );
    let zero = _mm512_setzero_ps();
    let (last_i, last_j) = (
        _mm512_set1_ps((table.cols - 1) as f32),
        _mm512_set1_ps((table.rows - 1) as f32),
    );
    let cols = _mm512_set1_epi32(table.cols as i32);
    let mut acc = _mm512_setzero_ps();
    // Sixteen end points a step; the last step masked to the ones left (no scalar tail: a
    // scan of 60 beams would spend a fifth of its time there).
    let len = points.x.len();
    for k in (0..len).step_by(16) {
        let mask: __mmask16 = if len - k >= 16 {
            0xffff
        } else {
            (1u16 << (len - k)) - 1
        };
        let ex = _mm512_maskz_loadu_ps(mask, points.x.as_ptr().add(k));
        let ey = _mm512_maskz_loadu_ps(mask, points.y.as_ptr().add(k));
        let gx = _mm512_fmadd_ps(c, ex, _mm512_fnmadd_ps(s, ey, px));
        let gy = _mm512_fmadd_ps(s, ex, _mm512_fmadd_ps(c, ey, py));
        let floor = |v| _mm512_roundscale_ps::<{ _MM_FROUND_TO_NEG_INF | _MM_FROUND_NO_EXC }>(v);
        let i = _mm512_min_ps(_mm512_max_ps(floor(gx), zero), last_i);
        let j = _mm512_min_ps(_mm512_max_ps(floor(gy), zero), last_j);
        let index = _mm512_add_epi32(
            _mm512_mullo_epi32(_mm512_cvttps_epi32(j), cols),
            _mm512_cvttps_epi32(i),
        );
        let values = _mm512_mask_i32gather_ps::<4>(zero, mask, index, table.values.as_ptr());
        acc = _mm512_add_ps(acc, values);
    }
    f64::from(_mm512_reduce_add_ps(acc))
}
