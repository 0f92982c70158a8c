//! A precomputed table of the beam model's log p(z | z*) ([PR] Table 6.1), for scoring many
//! poses: the lecture's "Expected distances can be pre-processed", applied to the density too.
//!
//! Discretisation (a deviation from [PR], bounded here): entries at z = i * delta (below
//! max_range, plus one row at its limit from below) and z* = j * delta (clamped to max_range),
//! plus one row for max readings; a density is interpolated bilinearly between the four entries
//! around (z, z*). For the hit part, a quadratic in z - z*, that is off by at most
//! delta^2 / (4 sigma_hit^2) nats (0.016 at the default delta = sigma_hit / 4); the short
//! cause's z <= z* edge and p_max's z_small edge are smeared over one step, and z* within a
//! step of 0 (where -log(1 - e^(-lambda z*)) is steep) is rougher.

use rayon::prelude::*;

use super::density::BeamParams;
use crate::error::{Error, Result};
use crate::interrupt::Interrupt;

/// log p(z | z*) on a (z, z*) grid, f32. Row 0 holds max readings; row 1 + i the reading
/// z = i * delta for i < n = ceil(max_range / delta), row 1 + n the limit z -> max_range from
/// below; column j is z* = min(j * delta, max_range).
#[derive(Debug, Clone)]
pub struct BeamTable {
    max_range: f64,
    delta: f64,
    inv_delta: f64,
    steps: usize,
    cols: usize,
    table: Vec<f32>,
}

/// Where a reading's densities sit: the start of the row below it and the weight of the row
/// above (0 for max readings, whose row 0 is followed by row 1).
#[derive(Debug, Clone, Copy)]
pub struct Key {
    start: usize,
    weight: f64,
    /// False for NaN and negative readings, which have no density.
    pub valid: bool,
}

impl BeamTable {
    /// The table of `params` at step `delta` (metres), refused above `memory_limit` bytes.
    pub fn new(params: &BeamParams, delta: f64, memory_limit: u64) -> Result<Self> {
        params.validate()?;
        if !(delta.is_finite() && delta > 0.0) {
            return Err(Error::invalid(
                "delta",
                format!("{delta}; expected a positive step in metres"),
            ));
        }
        let r = params.max_range;
        let steps = ((r / delta).ceil() as usize).max(1);
        let (rows, cols) = (steps + 2, steps + 2);
        let bytes = (rows * cols * 4) as u64;
        if bytes > memory_limit {
            return Err(Error::invalid(
                "delta",
                format!(
                    "{delta} m needs a {:.1} MB table ({rows} x {cols}), above the limit of {:.1} MB",
                    bytes as f64 / 1e6,
                    memory_limit as f64 / 1e6
                ),
            ));
        }
        let mut table = vec![0f32; rows * cols];
        let stop = Interrupt::current();
        table
            .par_chunks_mut(cols)
            .enumerate()
            .try_for_each(|(i, row)| {
                stop.check()?;
                let z = reading(i, delta, steps, r);
                for (j, v) in row.iter_mut().enumerate() {
                    *v = params.logpdf(z, (j as f64 * delta).min(r)) as f32;
                }
                Ok(())
            })?;
        Ok(BeamTable {
            max_range: r,
            delta,
            inv_delta: 1.0 / delta,
            steps,
            cols,
            table,
        })
    }

    /// The model's maximum range, metres.
    pub fn max_range(&self) -> f64 {
        self.max_range
    }

    /// The table's step in metres.
    pub fn delta(&self) -> f64 {
        self.delta
    }

    /// Steps of the table per metre.
    pub fn inv_delta(&self) -> f64 {
        self.inv_delta
    }

    /// Bytes held by the table.
    pub fn bytes(&self) -> usize {
        self.table.len() * 4
    }

    /// The key of reading `z`: +inf and readings at or above max_range are max readings, NaN
    /// and negative readings have no density.
    pub fn key(&self, z: f64) -> Key {
        if z.is_nan() || z < 0.0 || z >= self.max_range {
            return Key {
                start: 0,
                weight: 0.0,
                valid: !z.is_nan() && z >= 0.0,
            };
        }
        let i = ((z * self.inv_delta) as usize).min(self.steps - 1);
        let lo = reading(i + 1, self.delta, self.steps, self.max_range);
        let hi = reading(i + 2, self.delta, self.steps, self.max_range);
        Key {
            start: (i + 1) * self.cols,
            weight: ((z - lo) / (hi - lo)).clamp(0.0, 1.0),
            valid: true,
        }
    }

    /// log p(z | z*) of the reading of `key`, interpolated; -inf for an invalid reading, NaN
    /// for a NaN z* (a NaN pose).
    pub fn lookup(&self, key: Key, z_exp: f64) -> f64 {
        if !key.valid || z_exp.is_nan() {
            return if z_exp.is_nan() {
                f64::NAN
            } else {
                f64::NEG_INFINITY
            };
        }
        let t = (z_exp * self.inv_delta).clamp(0.0, (self.cols - 2) as f64);
        let j = t as usize; // t >= 0: truncation is the floor
        let f = t - j as f64;
        let along = |start: usize| {
            let (a, b) = (self.table[start + j], self.table[start + j + 1]);
            f64::from(a) + f * (f64::from(b) - f64::from(a))
        };
        let (below, above) = (along(key.start), along(key.start + self.cols));
        below + key.weight * (above - below)
    }
}

/// The reading of table row `i`: the max reading, then the grid below max_range and its limit.
fn reading(i: usize, delta: f64, steps: usize, max_range: f64) -> f64 {
    match i {
        0 => max_range,
        _ if i - 1 < steps => (i - 1) as f64 * delta,
        _ => max_range * (1.0 - 1e-12),
    }
}

/// One scan's readings, each with its own row of the table, interpolated between the two rows
/// around its reading: scoring a beam then reads two entries instead of four.
#[derive(Debug, Clone)]
pub struct ScanRows {
    starts: Vec<i32>,
    rows: Vec<f32>,
}

/// [`ScanRows`] with each beam's bearing in heading bins, for [`BeamTable::score_lut_row`].
#[derive(Debug, Clone)]
pub struct ScanKeys {
    offsets: Vec<f32>,
    rows: ScanRows,
}

/// The fused loop's constants for one lookup table.
#[derive(Debug, Clone, Copy)]
pub struct LutShape {
    /// Heading bins of the table.
    pub bins: usize,
    /// Columns of this density table per u16 step of the lookup table.
    pub column_scale: f32,
}

impl BeamTable {
    /// The rows of a scan's readings, or None for an invalid reading or a table too large for
    /// 32-bit indices.
    pub fn scan_rows(&self, ranges: &[f64]) -> Option<ScanRows> {
        let keys: Vec<Key> = ranges.iter().map(|&z| self.key(z)).collect();
        let cols = self.cols;
        if keys.len() * cols >= i32::MAX as usize || keys.iter().any(|k| !k.valid) {
            return None;
        }
        let mut rows = vec![0f32; keys.len() * cols];
        for (row, key) in rows.chunks_mut(cols).zip(&keys) {
            let below = &self.table[key.start..key.start + cols];
            let above = &self.table[key.start + cols..key.start + 2 * cols];
            let w = key.weight as f32;
            for ((v, &b), &a) in row.iter_mut().zip(below).zip(above) {
                *v = b + w * (a - b); // not mul_add: without FMA in the baseline it is a libm call
            }
        }
        Some(ScanRows {
            starts: (0..keys.len()).map(|k| (k * cols) as i32).collect(),
            rows,
        })
    }

    /// Sum over a scan's beams of log p(z_k | z*_k) for cast ranges `z_exp` (metres); NaN if
    /// any z* is NaN (a NaN pose). Four beams at a time with AVX2 gathers where the processor
    /// has them (checked at run time), else one at a time: the same interpolation, summed in
    /// another order and with fused multiply-adds (a few ulps of the sum apart).
    pub fn score_ranges(&self, rows: &ScanRows, z_exp: &[f64]) -> f64 {
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                // SAFETY: the features are present; columns are clamped to the table's rows.
                return unsafe { self.score_ranges_avx2(rows, z_exp) };
            }
        }
        self.score_ranges_scalar(rows, z_exp, 0)
    }

    /// [`Self::score_ranges`] one beam at a time from beam `first` on.
    fn score_ranges_scalar(&self, rows: &ScanRows, z_exp: &[f64], first: usize) -> f64 {
        let max_column = (self.cols - 2) as f64;
        let mut total = 0.0;
        for (&start, &e) in rows.starts.iter().zip(z_exp).skip(first) {
            if e.is_nan() {
                return f64::NAN;
            }
            let t = (e * self.inv_delta).clamp(0.0, max_column);
            let j = t as usize;
            let f = t - j as f64;
            let i = start as usize + j;
            let (lo, hi) = (f64::from(rows.rows[i]), f64::from(rows.rows[i + 1]));
            total += lo + f * (hi - lo);
        }
        total
    }

    /// [`Self::score_ranges_scalar`] four beams at a time, the rest by it: each beam's two
    /// adjacent entries in one 64-bit gather (the scalar loop waited on them, 17 % of cddt's
    /// particle scenario).
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn score_ranges_avx2(&self, rows: &ScanRows, z_exp: &[f64]) -> f64 {
        use std::arch::x86_64::*;
        let n = z_exp.len().min(rows.starts.len()) / 4 * 4;
        let inv_delta = _mm256_set1_pd(self.inv_delta);
        let zero = _mm256_setzero_pd();
        let max_column = _mm256_set1_pd((self.cols - 2) as f64);
        // Lows (even f32) of the four pairs to the low half, highs (odd) to the high half.
        let split = _mm256_setr_epi32(0, 2, 4, 6, 1, 3, 5, 7);
        let (mut acc, mut nan) = (zero, zero);
        for k in (0..n).step_by(4) {
            let e = _mm256_loadu_pd(z_exp.as_ptr().add(k));
            nan = _mm256_or_pd(nan, _mm256_cmp_pd::<_CMP_UNORD_Q>(e, e));
            let t = _mm256_min_pd(_mm256_max_pd(_mm256_mul_pd(e, inv_delta), zero), max_column);
            let j = _mm256_cvttpd_epi32(t);
            let f = _mm256_sub_pd(t, _mm256_cvtepi32_pd(j));
            let starts = _mm_loadu_si128(rows.starts.as_ptr().add(k) as *const __m128i);
            let i = _mm_add_epi32(starts, j);
            let pairs = _mm256_i32gather_epi64::<4>(rows.rows.as_ptr() as *const i64, i);
            let sorted = _mm256_permutevar8x32_ps(_mm256_castsi256_ps(pairs), split);
            let lo = _mm256_cvtps_pd(_mm256_castps256_ps128(sorted));
            let hi = _mm256_cvtps_pd(_mm256_extractf128_ps::<1>(sorted));
            acc = _mm256_add_pd(acc, _mm256_fmadd_pd(f, _mm256_sub_pd(hi, lo), lo));
        }
        if _mm256_movemask_pd(nan) != 0 {
            return f64::NAN;
        }
        let mut lanes = [0.0f64; 4];
        _mm256_storeu_pd(lanes.as_mut_ptr(), acc);
        lanes.iter().sum::<f64>() + self.score_ranges_scalar(rows, z_exp, n)
    }

    /// The keys of a scan's readings at bearings `angles`, or None when the fused loop cannot
    /// take it (see [`Self::scan_rows`], and a bearing beyond one turn).
    pub fn scan_keys(
        &self,
        angles: &[f64],
        ranges: &[f64],
        bins_per_radian: f64,
    ) -> Option<ScanKeys> {
        if angles.iter().any(|a| a.abs() > std::f64::consts::TAU) {
            return None;
        }
        Some(ScanKeys {
            offsets: angles
                .iter()
                .map(|a| (a * bins_per_radian) as f32)
                .collect(),
            rows: self.scan_rows(ranges)?,
        })
    }

    /// Sum over a scan's beams of log p(z_k | z*_k), z*_k read from the lookup table's row
    /// starting at `row` of `entries`, for sensor heading `heading` (in heading bins). In f32
    /// (sums of a few hundred beams are good to about 1e-4 nats), eight beams at a time with
    /// AVX2 gathers where the processor has them (checked at run time: the wheel stays
    /// portable), else the same arithmetic one beam at a time.
    pub fn score_lut_row(
        &self,
        keys: &ScanKeys,
        entries: &[u16],
        row: usize,
        shape: LutShape,
        heading: f64,
    ) -> f64 {
        assert!(
            row + shape.bins < entries.len(),
            "row {row} outside the table"
        );
        let b = shape.bins as f64;
        let h = (heading - b * (heading / b).floor()) as f32;
        #[cfg(target_arch = "x86_64")]
        {
            if std::arch::is_x86_feature_detected!("avx2")
                && std::arch::is_x86_feature_detected!("fma")
            {
                // SAFETY: the features are present; bins are clamped to the row (which the
                // lookup table pads by one u16), columns to the density table's rows.
                return unsafe { self.score_avx2(keys, &entries[row..], shape, h) };
            }
        }
        self.score_scalar(keys, &entries[row..], shape, h, 0)
    }

    /// Beams from `first` on, one at a time; `row` starts at the pose's row.
    fn score_scalar(
        &self,
        keys: &ScanKeys,
        row: &[u16],
        shape: LutShape,
        h: f32,
        first: usize,
    ) -> f64 {
        let bins = shape.bins as f32;
        let max_column = (self.cols - 2) as f32;
        let mut total = 0.0f64;
        for k in first..keys.offsets.len() {
            let mut b = (h + keys.offsets[k] + 0.5).floor();
            b += if b < 0.0 { bins } else { 0.0 };
            b -= if b >= bins { bins } else { 0.0 };
            let bin = (b as usize).min(shape.bins - 1);
            let t = (f32::from(row[bin]) * shape.column_scale).clamp(0.0, max_column);
            let j = t as usize;
            let f = t - j as f32;
            let i = keys.rows.starts[k] as usize + j;
            let (lo, hi) = (keys.rows.rows[i], keys.rows.rows[i + 1]);
            total += f64::from(lo + f * (hi - lo));
        }
        total
    }

    /// [`Self::score_scalar`] eight beams at a time, the rest by it. `row` must extend one u16
    /// past the row's last bin, for the 32-bit gathers.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2,fma")]
    unsafe fn score_avx2(&self, keys: &ScanKeys, row: &[u16], shape: LutShape, h: f32) -> f64 {
        use std::arch::x86_64::*;
        let n = keys.offsets.len() / 8 * 8;
        let bins = _mm256_set1_ps(shape.bins as f32);
        let last_bin = _mm256_set1_epi32(shape.bins as i32 - 1);
        let zero = _mm256_setzero_ps();
        let max_column = _mm256_set1_ps((self.cols - 2) as f32);
        let scale = _mm256_set1_ps(shape.column_scale);
        let low16 = _mm256_set1_epi32(0xffff);
        let heading = _mm256_set1_ps(h + 0.5);
        let mut acc = _mm256_setzero_ps();
        for k in (0..n).step_by(8) {
            let offsets = _mm256_loadu_ps(keys.offsets.as_ptr().add(k));
            let b = _mm256_floor_ps(_mm256_add_ps(heading, offsets));
            let b = _mm256_add_ps(b, _mm256_and_ps(_mm256_cmp_ps::<_CMP_LT_OQ>(b, zero), bins));
            let b = _mm256_sub_ps(b, _mm256_and_ps(_mm256_cmp_ps::<_CMP_GE_OQ>(b, bins), bins));
            let bin = _mm256_min_epi32(_mm256_cvttps_epi32(b), last_bin);
            let bin = _mm256_max_epi32(bin, _mm256_setzero_si256());
            // Entry `bin` is the low half of the 32 bits at byte 2 * bin.
            let raw = _mm256_i32gather_epi32::<2>(row.as_ptr() as *const i32, bin);
            let z = _mm256_cvtepi32_ps(_mm256_and_si256(raw, low16));
            let t = _mm256_min_ps(_mm256_max_ps(_mm256_mul_ps(z, scale), zero), max_column);
            let j = _mm256_cvttps_epi32(t);
            let f = _mm256_sub_ps(t, _mm256_cvtepi32_ps(j));
            let starts = _mm256_loadu_si256(keys.rows.starts.as_ptr().add(k) as *const __m256i);
            let i = _mm256_add_epi32(starts, j);
            acc = _mm256_add_ps(acc, along_avx2(keys.rows.rows.as_ptr(), i, f));
        }
        let mut lanes = [0.0f32; 8];
        _mm256_storeu_ps(lanes.as_mut_ptr(), acc);
        let vector: f64 = lanes.iter().map(|&v| f64::from(v)).sum();
        vector + self.score_scalar(keys, row, shape, h, n)
    }
}

/// Entries i and i + 1 of each lane, interpolated at fraction f. The two entries are adjacent:
/// one 64-bit gather of four lanes reads both, and a gather costs by the element (two gathers
/// of eight f32 before: 1.18x the lut particle scenario, one process), then sorted back into
/// lanes 0-7.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn along_avx2(
    table: *const f32,
    i: std::arch::x86_64::__m256i,
    f: std::arch::x86_64::__m256,
) -> std::arch::x86_64::__m256 {
    use std::arch::x86_64::*;
    let pairs = table as *const i64;
    // (lo, hi) of lanes 0-3, then of lanes 4-7, each 64-bit element one lane's pair.
    let first = _mm256_castsi256_ps(_mm256_i32gather_epi64::<4>(
        pairs,
        _mm256_castsi256_si128(i),
    ));
    let second = _mm256_castsi256_ps(_mm256_i32gather_epi64::<4>(
        pairs,
        _mm256_extracti128_si256::<1>(i),
    ));
    // Per 128-bit half, even elements (the lows) and odd (the highs) of both: lanes 0 1 4 5 | 2 3 6 7.
    let lo = _mm256_shuffle_ps::<0b10_00_10_00>(first, second);
    let hi = _mm256_shuffle_ps::<0b11_01_11_01>(first, second);
    let order =
        |v: __m256| _mm256_castpd_ps(_mm256_permute4x64_pd::<0b11_01_10_00>(_mm256_castps_pd(v)));
    let (lo, hi) = (order(lo), order(hi));
    _mm256_fmadd_ps(f, _mm256_sub_ps(hi, lo), lo)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::beam::density::{test_params as params, MaxRange};

    #[test]
    fn table_is_within_its_documented_bound_of_the_exact_density() {
        for mode in [MaxRange::Uniform(0.5), MaxRange::PointMass] {
            let p = params(mode);
            let delta = p.sigma_hit / 4.0;
            let t = BeamTable::new(&p, delta, 1 << 30).unwrap();
            // The hit part's bound, and 0.005 for the short part's curvature in z* >= 0.4.
            let bound = delta * delta / (4.0 * p.sigma_hit * p.sigma_hit) + 0.005;
            let mut worst: f64 = 0.0;
            for a in 0..997 {
                let z = a as f64 * 0.01003;
                for z_exp in [0.4, 1.7, 3.3, 6.1, 9.4, 10.0] {
                    // Away from the short cause's jump at z* = z and the z_small edge.
                    if (z - z_exp).abs() < delta || (z - 9.5).abs() < delta {
                        continue;
                    }
                    let exact = p.logpdf(z, z_exp);
                    worst = worst.max((t.lookup(t.key(z), z_exp) - exact).abs());
                }
            }
            assert!(worst <= bound, "{worst} > {bound} ({mode:?})");
            for z_exp in [0.0, 5.0, 10.0] {
                let max = t.lookup(t.key(f64::INFINITY), z_exp);
                assert!((max - p.logpdf(f64::INFINITY, z_exp)).abs() < 1e-5);
            }
        }
    }

    /// The four-beam loop gives the one-beam loop's sum (each beam its own pair and fraction:
    /// random ranges over the whole table, beyond it and below 0, scans of 4 to 13 beams so the
    /// tail runs too), and NaN for a NaN range in the vector part or the tail.
    #[test]
    fn score_ranges_equals_the_loop_one_beam_at_a_time() {
        let p = params(MaxRange::Uniform(0.05));
        let t = BeamTable::new(&p, 0.05, 1 << 30).unwrap();
        let mut random = crate::testing::Uniform::new(5);
        for trial in 0..200 {
            let n = 4 + trial % 10;
            let ranges: Vec<f64> = (0..n).map(|_| -0.5 + 6.0 * random.next()).collect();
            let rows = t.scan_rows(&ranges.iter().map(|z| z.max(0.0)).collect::<Vec<_>>());
            let rows = rows.unwrap();
            let z_exp: Vec<f64> = (0..n).map(|_| -0.5 + 6.0 * random.next()).collect();
            let (got, want) = (
                t.score_ranges(&rows, &z_exp),
                t.score_ranges_scalar(&rows, &z_exp, 0),
            );
            assert!(
                (got - want).abs() < 1e-9 * (1.0 + want.abs()),
                "{got} vs {want}"
            );
            for nan_at in [0, n - 1] {
                let mut bad = z_exp.clone();
                bad[nan_at] = f64::NAN;
                assert!(
                    t.score_ranges(&rows, &bad).is_nan(),
                    "NaN at {nan_at} of {n}"
                );
            }
        }
    }

    #[test]
    fn fused_loop_equals_the_lookup_per_beam() {
        let p = params(MaxRange::Uniform(0.05));
        let t = BeamTable::new(&p, 0.05, 1 << 30).unwrap();
        let bins = 16;
        // One row of a lookup table in mm steps, then one u16 of padding.
        let entries: Vec<u16> = (0..bins).map(|b| (b * 600) as u16).chain([0]).collect();
        let angles: Vec<f64> = (0..13).map(|k| -3.0 + 0.5 * k as f64).collect();
        let ranges: Vec<f64> = (0..13).map(|k| 0.7 * k as f64).collect();
        let per_radian = bins as f64 / std::f64::consts::TAU;
        let keys = t.scan_keys(&angles, &ranges, per_radian).unwrap();
        let shape = LutShape {
            bins,
            column_scale: (0.001 * t.inv_delta()) as f32,
        };
        let heading = 0.3;
        let got = t.score_lut_row(&keys, &entries, 0, shape, heading * per_radian);
        let want: f64 = angles
            .iter()
            .zip(&ranges)
            .map(|(a, &z)| {
                let bin = ((heading + a) * per_radian).round().rem_euclid(bins as f64) as usize;
                t.lookup(t.key(z), f64::from(entries[bin]) * 0.001)
            })
            .sum();
        assert!((got - want).abs() < 1e-3, "{got} vs {want}");
    }

    /// Each lane's own pair of entries, at its own fraction: entries far apart and every
    /// fraction different, so a lane given another's pair or fraction shows.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn along_avx2_interpolates_each_lanes_own_pair() {
        use std::arch::x86_64::*;
        if !(is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma")) {
            return;
        }
        let table: Vec<f32> = (0..64)
            .map(|k| ((k * k) % 17) as f32 * 10.0 - k as f32)
            .collect();
        let index = [5i32, 0, 62, 17, 33, 8, 41, 20];
        let fraction = [0.0f32, 0.25, 0.5, 0.75, 1.0, 0.1, 0.9, 0.33];
        let mut got = [0.0f32; 8];
        // SAFETY: AVX2 and FMA checked above; every index + 1 is inside `table`.
        unsafe {
            let i = _mm256_loadu_si256(index.as_ptr() as *const __m256i);
            let f = _mm256_loadu_ps(fraction.as_ptr());
            _mm256_storeu_ps(got.as_mut_ptr(), along_avx2(table.as_ptr(), i, f));
        }
        for lane in 0..8 {
            let (lo, hi) = (table[index[lane] as usize], table[index[lane] as usize + 1]);
            assert_eq!(
                got[lane],
                fraction[lane].mul_add(hi - lo, lo),
                "lane {lane}"
            );
        }
    }

    #[test]
    fn invalid_readings_and_oversized_tables() {
        let p = params(MaxRange::PointMass);
        let t = BeamTable::new(&p, 0.05, 1 << 30).unwrap();
        assert_eq!(t.lookup(t.key(f64::NAN), 3.0), f64::NEG_INFINITY);
        assert_eq!(t.lookup(t.key(-1.0), 3.0), f64::NEG_INFINITY);
        assert!(t.scan_keys(&[0.0], &[f64::NAN], 1.0).is_none());
        assert!(BeamTable::new(&p, 1e-4, 1 << 20).is_err());
        assert!(BeamTable::new(&p, 0.0, 1 << 30).is_err());
    }
}
