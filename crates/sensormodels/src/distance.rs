//! Exact Euclidean distance transform (Felzenszwalb & Huttenlocher 2012, "Distance Transforms of
//! Sampled Functions"): for every cell, the distance between its centre and the centre of the
//! nearest blocked cell, in cells. Linear time: a 1-D lower-envelope pass along every row, then
//! along every column (on a transposed copy, so that both passes read memory contiguously), each
//! pass parallel over lines.

use rayon::prelude::*;

use crate::rows::min_add;

/// Stands for "no obstacle on this line yet"; finite so that the envelope arithmetic stays exact
/// (infinity minus infinity would be NaN).
const FAR: f32 = 1e20;

/// Squared 1-D distance transform of `f` into `d` (the lower envelope of parabolas rooted at
/// each sample). `v` and `z` are scratch buffers of length `n` and `n + 1`.
fn squared_1d(f: &[f32], d: &mut [f32], v: &mut [usize], z: &mut [f32]) {
    let n = f.len();
    let mut k = 0usize;
    v[0] = 0;
    z[0] = f32::NEG_INFINITY;
    z[1] = f32::INFINITY;
    for q in 1..n {
        let fq = f[q] + (q * q) as f32;
        let meet = |p: usize| (fq - (f[p] + (p * p) as f32)) / (2 * q - 2 * p) as f32;
        let mut s = meet(v[k]);
        // z[0] is -inf, so k never drops below 0.
        while s <= z[k] {
            k -= 1;
            s = meet(v[k]);
        }
        k += 1;
        v[k] = q;
        z[k] = s;
        z[k + 1] = f32::INFINITY;
    }
    k = 0;
    for (q, out) in d.iter_mut().enumerate() {
        while z[k + 1] < q as f32 {
            k += 1;
        }
        let dq = q as f32 - v[k] as f32;
        *out = dq * dq + f[v[k]];
    }
}

/// Runs [`squared_1d`] on every line of length `len` of `data` in place, in parallel.
fn pass(data: &mut [f32], len: usize) {
    data.par_chunks_mut(len).for_each_init(
        || (vec![0.0f32; len], vec![0usize; len], vec![0.0f32; len + 1]),
        |(out, v, z), line| {
            squared_1d(line, out, v, z);
            line.copy_from_slice(out);
        },
    );
}

/// Transposes a `rows x cols` row-major array into `out` (`cols x rows`), in cache-sized tiles.
fn transpose(src: &[f32], rows: usize, cols: usize, out: &mut [f32]) {
    const TILE: usize = 32;
    out.par_chunks_mut(rows * TILE)
        .enumerate()
        .for_each(|(block, chunk)| {
            let c0 = block * TILE;
            for r0 in (0..rows).step_by(TILE) {
                for c in c0..(c0 + TILE).min(cols) {
                    for r in r0..(r0 + TILE).min(rows) {
                        chunk[(c - c0) * rows + r] = src[r * cols + c];
                    }
                }
            }
        });
}

/// Distance in cells from each cell's centre to the nearest `blocked` cell's centre, row-major
/// `height x width`; `f32::INFINITY` where nothing is blocked. Cells off the grid are not
/// obstacles.
pub fn distance_transform(blocked: &[bool], width: usize, height: usize) -> Vec<f32> {
    assert_eq!(
        blocked.len(),
        width * height,
        "blocked mask does not match the grid size"
    );
    let mut rows: Vec<f32> = blocked
        .par_iter()
        .map(|&b| if b { 0.0 } else { FAR })
        .collect();
    pass(&mut rows, width);
    let mut cols = vec![0.0f32; width * height];
    transpose(&rows, height, width, &mut cols);
    pass(&mut cols, height);
    transpose(&cols, width, height, &mut rows);
    rows.par_iter_mut().for_each(|d| {
        *d = if *d >= FAR * 0.5 {
            f32::INFINITY
        } else {
            d.sqrt()
        }
    });
    rows
}

/// Stands for "no obstacle within reach" in [`capped_squares`].
pub const BEYOND: u16 = u16::MAX;

/// Largest reach of [`capped_squares`]: two of its squares must add up within a u16.
pub const MOST_REACH: usize = 180;

/// Down the columns of a `width` x `height` grid whose `cost` is 0 at blocked cells: each
/// cell's distance in rows to the nearest blocked cell above and below it (a sweep each way,
/// one add and minimum a cell), squared within `reach`, else [`BEYOND`]. The minimum over the
/// 2 reach + 1 rows around each was three quarters of the transform. The two sweeps are
/// independent: one a thread where there are two.
fn column_squares(cost: Vec<u16>, width: usize, height: usize, reach: usize) -> Vec<u16> {
    let mut up = cost.clone();
    let (down, up) = rayon::join(
        move || {
            let mut down = cost;
            for j in 1..height {
                let (before, here) = down.split_at_mut(j * width);
                min_add(&mut here[..width], &before[(j - 1) * width..], 1);
            }
            down
        },
        move || {
            for j in (0..height.saturating_sub(1)).rev() {
                let (here, after) = up.split_at_mut((j + 1) * width);
                min_add(&mut here[j * width..], &after[..width], 1);
            }
            up
        },
    );
    down.iter()
        .zip(&up)
        .map(|(&a, &b)| {
            let rows = a.min(b);
            if usize::from(rows) <= reach {
                rows * rows
            } else {
                BEYOND
            }
        })
        .collect()
}

/// Squared distance in cells from each cell's centre to the nearest `blocked` cell's centre
/// where it is at most `reach`^2, else [`BEYOND`]; row-major `height x width`, `reach` at most
/// [`MOST_REACH`]. For a likelihood field that reads distances up to a cap only (scan-to-scan
/// matching's local grids): separable, first down the columns (each cell's nearest blocked
/// cell in its column, by a sweep each way), then along the rows (the minimum over columns
/// k within `reach` of k^2 plus that column's squared vertical distance), each a run of
/// saturating u16 adds and minima over whole rows ([`min_add`], on the widest vectors the
/// processor has). Exact up to the reach. On a 700 x 738 grid at a reach of 12 cells, one
/// thread, with the columns' pass as minima over the 25 rows around each: 2-3 ms against the
/// exact transform's 15-17 ms, whose envelope passes do not vectorise.
pub fn capped_squares(blocked: &[bool], width: usize, height: usize, reach: usize) -> Vec<u16> {
    assert_eq!(
        blocked.len(),
        width * height,
        "blocked mask does not match the grid size"
    );
    assert!(reach <= MOST_REACH, "reach {reach} above {MOST_REACH}");
    let cost: Vec<u16> = blocked
        .iter()
        .map(|&b| if b { 0 } else { BEYOND })
        .collect();
    let r = reach as isize;
    let column = column_squares(cost, width, height, reach);
    // Along the rows: the nearest over the columns within reach.
    let cap = (reach * reach) as u16;
    let mut out = vec![BEYOND; width * height];
    out.par_chunks_mut(width)
        .zip(column.par_chunks(width))
        .for_each(|(out, col)| {
            for k in -r..=r {
                let shift = k.unsigned_abs().min(width);
                let (dst, src) = if k >= 0 {
                    (&mut out[..width - shift], &col[shift..])
                } else {
                    (&mut out[shift..], &col[..width - shift])
                };
                min_add(dst, src, (k * k) as u16);
            }
            for o in out.iter_mut() {
                if *o > cap {
                    *o = BEYOND;
                }
            }
        });
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn capped_squares_equal_the_exact_transform_within_reach() {
        let mut rng = crate::testing::Uniform::new(11);
        for (w, h, reach, share) in [
            (37, 23, 5, 0.02),
            (64, 50, 12, 0.005),
            (9, 41, 26, 0.05),
            (30, 30, 3, 0.0),
        ] {
            let blocked: Vec<bool> = (0..w * h).map(|_| rng.next() < share).collect();
            let exact = distance_transform(&blocked, w, h);
            let capped = capped_squares(&blocked, w, h, reach);
            for (k, (&d, &s)) in exact.iter().zip(&capped).enumerate() {
                let sq = (d * d).round();
                let want = if sq <= (reach * reach) as f32 {
                    sq as u16
                } else {
                    BEYOND
                };
                assert_eq!(s, want, "cell {k} of {w} x {h}, reach {reach}: exact {d}");
            }
        }
    }

    fn brute_force(blocked: &[bool], width: usize, height: usize) -> Vec<f32> {
        let obstacles: Vec<(usize, usize)> = (0..width * height)
            .filter(|&k| blocked[k])
            .map(|k| (k % width, k / width))
            .collect();
        (0..width * height)
            .map(|k| {
                let (i, j) = (k % width, k / width);
                obstacles
                    .iter()
                    .map(|&(a, b)| {
                        ((a as f32 - i as f32).powi(2) + (b as f32 - j as f32).powi(2)).sqrt()
                    })
                    .fold(f32::INFINITY, f32::min)
            })
            .collect()
    }

    #[test]
    fn matches_brute_force_on_pseudo_random_grids() {
        let mut state = 12345u64;
        for (width, height) in [(1, 1), (7, 3), (3, 9), (16, 16), (33, 20)] {
            for density in [0.0, 0.02, 0.2, 0.9] {
                let blocked: Vec<bool> = (0..width * height)
                    .map(|_| {
                        state = state
                            .wrapping_mul(6364136223846793005)
                            .wrapping_add(1442695040888963407);
                        ((state >> 33) as f64 / (1u64 << 31) as f64) < density
                    })
                    .collect();
                let got = distance_transform(&blocked, width, height);
                let want = brute_force(&blocked, width, height);
                for (g, w) in got.iter().zip(&want) {
                    assert!(
                        g == w || (g - w).abs() < 1e-4,
                        "{g} vs {w} ({width}x{height}, {density})"
                    );
                }
            }
        }
    }

    #[test]
    fn single_obstacle_gives_euclidean_distances() {
        let mut blocked = vec![false; 5 * 4];
        blocked[5 + 1] = true; // cell (1, 1)
        let d = distance_transform(&blocked, 5, 4);
        assert_eq!(d[5 + 1], 0.0);
        assert!((d[3 * 5 + 4] - (9.0f32 + 4.0).sqrt()).abs() < 1e-6); // cell (4, 3)
    }
}
