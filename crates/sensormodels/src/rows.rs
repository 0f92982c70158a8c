//! Element-wise loops over whole rows, compiled also for the wide vectors the processor may
//! have and chosen at run time: the crate is built for x86-64-v2 (16-byte vectors), and these
//! loops, the whole cost of a scan-to-scan match's local field and stack, run 2-4x as fast on
//! 32- or 64-byte vectors. Elsewhere (or without them) the same loops as they are.

/// `dst[k] = min(dst[k], src[k] + add)`, the sum saturating at u16::MAX.
pub fn min_add(dst: &mut [u16], src: &[u16], add: u16) {
    #[cfg(target_arch = "x86_64")]
    {
        if is_x86_feature_detected!("avx512bw") {
            // SAFETY: the CPU has the features the function enables (checked above).
            return unsafe { min_add_avx512(dst, src, add) };
        }
        if is_x86_feature_detected!("avx2") {
            // SAFETY: as above.
            return unsafe { min_add_avx2(dst, src, add) };
        }
    }
    min_add_plain(dst, src, add);
}

/// `dst[k] = max(a[k], b[k])`.
pub fn max_of(dst: &mut [f32], a: &[f32], b: &[f32]) {
    #[cfg(target_arch = "x86_64")]
    {
        if is_x86_feature_detected!("avx512f") {
            // SAFETY: the CPU has the features the function enables (checked above).
            return unsafe { max_of_avx512(dst, a, b) };
        }
        if is_x86_feature_detected!("avx2") {
            // SAFETY: as above.
            return unsafe { max_of_avx2(dst, a, b) };
        }
    }
    max_of_plain(dst, a, b);
}

#[inline(always)]
fn min_add_plain(dst: &mut [u16], src: &[u16], add: u16) {
    for (o, &c) in dst.iter_mut().zip(src) {
        *o = (*o).min(c.saturating_add(add));
    }
}

#[inline(always)]
fn max_of_plain(dst: &mut [f32], a: &[f32], b: &[f32]) {
    for ((o, &x), &y) in dst.iter_mut().zip(a).zip(b) {
        *o = x.max(y);
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512bw")]
unsafe fn min_add_avx512(dst: &mut [u16], src: &[u16], add: u16) {
    min_add_plain(dst, src, add);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn min_add_avx2(dst: &mut [u16], src: &[u16], add: u16) {
    min_add_plain(dst, src, add);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
unsafe fn max_of_avx512(dst: &mut [f32], a: &[f32], b: &[f32]) {
    max_of_plain(dst, a, b);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
unsafe fn max_of_avx2(dst: &mut [f32], a: &[f32], b: &[f32]) {
    max_of_plain(dst, a, b);
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wide_loops_equal_the_plain_ones() {
        let mut rng = crate::testing::Uniform::new(3);
        for n in [0, 1, 15, 33, 700, 1001] {
            let src: Vec<u16> = (0..n)
                .map(|_| (rng.next() * 70000.0).min(65535.0) as u16)
                .collect();
            let start: Vec<u16> = (0..n).map(|_| (rng.next() * 65535.0) as u16).collect();
            for add in [0, 7, 676, u16::MAX] {
                let (mut got, mut want) = (start.clone(), start.clone());
                min_add(&mut got, &src, add);
                for (w, &c) in want.iter_mut().zip(&src) {
                    *w = (*w).min(c.saturating_add(add));
                }
                assert_eq!(got, want);
            }
            let a: Vec<f32> = (0..n).map(|_| rng.next() as f32 - 0.5).collect();
            let b: Vec<f32> = (0..n).map(|_| rng.next() as f32 - 0.5).collect();
            let mut got = vec![0.0; n];
            max_of(&mut got, &a, &b);
            let want: Vec<f32> = a.iter().zip(&b).map(|(x, y)| x.max(*y)).collect();
            assert_eq!(got, want);
        }
    }
}
