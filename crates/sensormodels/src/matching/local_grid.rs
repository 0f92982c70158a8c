//! The local grid of scan-to-scan matching: a reference scan's end points with the lines that
//! join consecutive ones sampled, and the grid whose occupied cells are theirs. A wall seen at
//! a distance is sampled every range x angle increment; without the joins its field would have
//! a pit at every sample and a ridge between them, pulling end points along the wall instead
//! of onto it. The same arithmetic, in the same order, as `sensormodels.matching`'s
//! `joined_points` and `points_grid` did in NumPy (the same cells, to the bit).

use crate::error::{Error, Result};
use crate::grid::GridSpec;

/// The joins of a reference scan's end points `points` (robot frame, metres, in beam order;
/// `beams` their beam indices, `ranges` their readings): each k whose end point and the one
/// before it are consecutive beams' and closer than `join` plus three beam spacings at the
/// first's range. The one rule of every joined scan: this grid's lines and the polylines of
/// `sensormodels.icp`.
pub fn joins(
    points: &[(f64, f64)],
    beams: &[i64],
    ranges: &[f64],
    angle_increment: f64,
    join: f64,
) -> Vec<usize> {
    let spacing = 3.0 * angle_increment.abs();
    (1..points.len())
        .filter(|&k| {
            let ((ax, ay), (bx, by)) = (points[k - 1], points[k]);
            let gap = (bx - ax).hypot(by - ay);
            gap <= join + spacing * ranges[k - 1] && beams[k] - beams[k - 1] == 1
        })
        .collect()
}

/// The end points `points` (as [`joins`] takes them) and, every `step` or closer, the points of
/// each line of [`joins`] (both ends included): the end points first, then the joins.
pub fn joined_points(
    points: &[(f64, f64)],
    beams: &[i64],
    ranges: &[f64],
    angle_increment: f64,
    join: f64,
    step: f64,
) -> Vec<(f64, f64)> {
    let mut out = points.to_vec();
    for k in joins(points, beams, ranges, angle_increment, join) {
        let ((ax, ay), (bx, by)) = (points[k - 1], points[k]);
        let gap = (bx - ax).hypot(by - ay);
        let n = (gap / step).ceil() as usize + 1;
        let last = (n - 1).max(1) as f64;
        for s in 0..n {
            let t = s as f64 / last;
            out.push((ax + t * (bx - ax), ay + t * (by - ay)));
        }
    }
    out
}

/// The grid `margin` metres around `points` at `resolution`, and which of its cells hold one
/// (row-major).
pub fn occupied_cells(
    points: &[(f64, f64)],
    resolution: f64,
    margin: f64,
) -> Result<(GridSpec, Vec<bool>)> {
    if points.is_empty() {
        return Err(Error::invalid(
            "scan",
            "no valid end points to build a reference grid from",
        ));
    }
    if let Some(k) = points
        .iter()
        .position(|p| !(p.0.is_finite() && p.1.is_finite()))
    {
        return Err(Error::invalid("points", format!("row {k} is not finite")));
    }
    let fold = |f: fn(f64, f64) -> f64, start: f64| {
        let x = points.iter().map(|p| p.0).fold(start, f);
        let y = points.iter().map(|p| p.1).fold(start, f);
        (x, y)
    };
    let (lo, hi) = (
        fold(f64::min, f64::INFINITY),
        fold(f64::max, f64::NEG_INFINITY),
    );
    let low = (lo.0 - margin, lo.1 - margin);
    let width = ((hi.0 + margin - low.0) / resolution).ceil() as usize;
    let height = ((hi.1 + margin - low.1) / resolution).ceil() as usize;
    let spec = GridSpec::new(width, height, resolution, low.0, low.1)?;
    let mut blocked = vec![false; spec.len()];
    for &(x, y) in points {
        let i = ((x - low.0) / resolution).floor() as usize;
        let j = ((y - low.1) / resolution).floor() as usize;
        if i >= width || j >= height {
            return Err(Error::invalid("margin", format!("{margin}; expected > 0")));
        }
        blocked[j * width + i] = true;
    }
    Ok((spec, blocked))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn joins_of_consecutive_close_beams() {
        // 0.01 rad a beam, readings 1 m: the reach is join 0.1 plus 0.03 m. End points 0.12 m
        // apart (joined), 0.20 m (too far), beams 3 and 5 (not consecutive), then a gap of
        // the reach at a reading of 2 m (0.1 + 0.06: joined, the rule is <=).
        let points = [
            (1.0, 0.0),
            (1.0, 0.12),
            (1.0, 0.32),
            (1.0, 0.33),
            (2.0, 0.0),
            (2.0, 0.16),
        ];
        let beams = [0, 1, 2, 3, 5, 6];
        let ranges = [1.0, 1.0, 1.0, 1.0, 2.0, 2.0];
        let got = joins(&points, &beams, &ranges, -0.01, 0.1);
        assert_eq!(got, vec![1, 3, 5]);
        // Every joined segment's ends are among the joined points, sampled between them.
        let sampled = joined_points(&points, &beams, &ranges, 0.01, 0.1, 0.05);
        assert_eq!(sampled.len(), 6 + (3 + 1) + (1 + 1) + (4 + 1));
    }

    #[test]
    fn cells_of_points_with_a_margin() {
        // Points at (0.05, 0.05) and (0.31, 0.12), 0.1 m cells, a 0.2 m margin: the grid from
        // (-0.15, -0.15), 7 x 5 cells (ceil(0.66 / 0.1), ceil(0.47 / 0.1)).
        let (spec, blocked) = occupied_cells(&[(0.05, 0.05), (0.31, 0.12)], 0.1, 0.2).unwrap();
        assert_eq!((spec.width, spec.height), (7, 5));
        assert!((spec.origin_x + 0.15).abs() < 1e-12 && (spec.origin_y + 0.15).abs() < 1e-12);
        let set: Vec<usize> = (0..blocked.len()).filter(|&k| blocked[k]).collect();
        assert_eq!(set, vec![2 * 7 + 2, 2 * 7 + 4]);
        assert!(occupied_cells(&[], 0.1, 0.2).is_err());
        assert!(occupied_cells(&[(f64::NAN, 0.0)], 0.1, 0.2).is_err());
    }
}
