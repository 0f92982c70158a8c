//! Line segments by split-and-merge (Pavlidis & Horowitz 1974; Nguyen et al. 2005 compare it
//! with the other extractors): the points are cut into clusters at range jumps, each cluster is
//! split recursively where a point lies farther than `split_distance` from the chord of its
//! ends, neighbouring pieces that one line fits are merged, and each segment is fitted by total
//! least squares in normal form x cos(alpha) + y sin(alpha) = rho, rho >= 0, with the covariance
//! of (rho, alpha) from the residuals (Arras & Siegwart 1997, for equal point noise).

use super::params::FeatureParams;

/// A point of the scan in the sensor frame and its beam's index.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Point {
    pub x: f64,
    pub y: f64,
    pub beam: usize,
}

/// A fitted segment: its normal form, the covariance of (rho, alpha) as (var rho, var alpha,
/// cov), its ends (the first and last points projected on the line), the beams it spans and
/// the RMS distance of its points from the line.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Line {
    pub rho: f64,
    pub alpha: f64,
    pub covariance: [f64; 3],
    pub start: [f64; 2],
    pub end: [f64; 2],
    pub beams: (usize, usize),
    pub points: usize,
    pub rms: f64,
}

impl Line {
    pub fn length(&self) -> f64 {
        (self.end[0] - self.start[0]).hypot(self.end[1] - self.start[1])
    }

    /// The signed distance of (x, y) from the line.
    pub fn distance(&self, x: f64, y: f64) -> f64 {
        x * self.alpha.cos() + y * self.alpha.sin() - self.rho
    }
}

/// The scan's points, in clusters broken where neighbours jump apart (or a beam is not a point).
pub fn points(ranges: &[f64], angles: &[f64], p: &FeatureParams) -> Vec<Vec<Point>> {
    let mut clusters: Vec<Vec<Point>> = Vec::new();
    let mut current: Vec<Point> = Vec::new();
    for (beam, (&r, &a)) in ranges.iter().zip(angles).enumerate() {
        if !(r.is_finite() && r >= p.min_range && r < p.max_range) {
            if !current.is_empty() {
                clusters.push(std::mem::take(&mut current));
            }
            continue;
        }
        let q = Point {
            x: r * a.cos(),
            y: r * a.sin(),
            beam,
        };
        if let Some(last) = current.last() {
            let limit = p.break_distance + p.break_ratio * r;
            if (q.x - last.x).hypot(q.y - last.y) > limit {
                clusters.push(std::mem::take(&mut current));
            }
        }
        current.push(q);
    }
    if !current.is_empty() {
        clusters.push(current);
    }
    clusters
}

/// The segments of every cluster, in scan order.
pub fn lines(clusters: &[Vec<Point>], p: &FeatureParams) -> Vec<Line> {
    let mut out = Vec::new();
    for c in clusters {
        let mut pieces = Vec::new();
        split(c, 0, c.len() - 1, p.split_distance, &mut pieces);
        settle(c, &mut pieces);
        for (lo, hi) in merge(c, pieces, p.split_distance) {
            if let Some(line) = fit(&c[lo..=hi]) {
                if hi + 1 - lo >= p.min_points && line.length() >= p.min_length {
                    out.push(line);
                }
            }
        }
    }
    out
}

/// The largest distance of points (lo, hi) from the chord of points lo and hi, and where.
fn farthest(c: &[Point], lo: usize, hi: usize) -> (f64, usize) {
    let (a, b) = (c[lo], c[hi]);
    let (dx, dy) = (b.x - a.x, b.y - a.y);
    let norm = dx.hypot(dy).max(1e-12);
    (lo + 1..hi)
        .map(|k| (((c[k].x - a.x) * dy - (c[k].y - a.y) * dx).abs() / norm, k))
        .fold((0.0, lo), |best, t| if t.0 > best.0 { t } else { best })
}

/// Recursive split of points lo..=hi into pieces whose points lie within `limit` of their chord;
/// the point split at ends the first piece, the next starts after it.
fn split(c: &[Point], lo: usize, hi: usize, limit: f64, out: &mut Vec<(usize, usize)>) {
    let (d, k) = farthest(c, lo, hi);
    if hi > lo + 1 && d > limit {
        split(c, lo, k, limit, out);
        split(c, k + 1, hi, limit, out);
    } else {
        out.push((lo, hi));
    }
}

/// The points at each boundary between pieces given to the piece whose line (fitted without
/// them) lies nearer: the split point lies near the corner and may belong to either wall.
fn settle(c: &[Point], pieces: &mut [(usize, usize)]) {
    for _ in 0..3 {
        let mut moved = false;
        for k in 1..pieces.len() {
            let ((alo, ahi), (blo, bhi)) = (pieces[k - 1], pieces[k]);
            if ahi < alo + 2 || bhi < blo + 2 {
                continue;
            }
            let (Some(a), Some(b)) = (fit(&c[alo..ahi]), fit(&c[blo + 1..=bhi])) else {
                continue;
            };
            let off = |l: &Line, q: &Point| l.distance(q.x, q.y).abs();
            if off(&b, &c[ahi]) < off(&a, &c[ahi]) {
                pieces[k - 1].1 -= 1;
                pieces[k].0 -= 1;
                moved = true;
            } else if off(&a, &c[blo]) < off(&b, &c[blo]) {
                pieces[k - 1].1 += 1;
                pieces[k].0 += 1;
                moved = true;
            }
        }
        if !moved {
            break;
        }
    }
}

/// Neighbouring pieces merged while one fitted line keeps every point within `limit`.
fn merge(c: &[Point], pieces: Vec<(usize, usize)>, limit: f64) -> Vec<(usize, usize)> {
    let mut out: Vec<(usize, usize)> = Vec::new();
    for (lo, hi) in pieces {
        if let Some(last) = out.last_mut() {
            let joined = &c[last.0..=hi];
            if fit(joined)
                .is_some_and(|l| joined.iter().all(|q| l.distance(q.x, q.y).abs() <= limit))
            {
                last.1 = hi;
                continue;
            }
        }
        out.push((lo, hi));
    }
    out
}

/// The total least-squares line of `pts` (two or more), or None for coincident points.
pub fn fit(pts: &[Point]) -> Option<Line> {
    let n = pts.len() as f64;
    if pts.len() < 2 {
        return None;
    }
    let (mx, my) = (
        pts.iter().map(|q| q.x).sum::<f64>() / n,
        pts.iter().map(|q| q.y).sum::<f64>() / n,
    );
    let (mut sxx, mut syy, mut sxy) = (0.0, 0.0, 0.0);
    for q in pts {
        let (u, v) = (q.x - mx, q.y - my);
        sxx += u * u;
        syy += v * v;
        sxy += u * v;
    }
    if sxx + syy <= 1e-18 {
        return None;
    }
    // The normal is the scatter matrix's minor eigenvector.
    let mut alpha = 0.5 * (-2.0 * sxy).atan2(syy - sxx);
    let mut rho = mx * alpha.cos() + my * alpha.sin();
    if rho < 0.0 {
        rho = -rho;
        alpha += std::f64::consts::PI;
    }
    let alpha = crate::geometry::wrap_angle(alpha);
    let (c, s) = (alpha.cos(), alpha.sin());
    let residual: f64 = pts.iter().map(|q| (q.x * c + q.y * s - rho).powi(2)).sum();
    let sigma2 = if pts.len() > 2 {
        residual / (n - 2.0)
    } else {
        0.0
    };
    let t_mean = -mx * s + my * c;
    let stt: f64 = pts
        .iter()
        .map(|q| (-q.x * s + q.y * c - t_mean).powi(2))
        .sum();
    let var_alpha = sigma2 / stt.max(1e-18);
    let project = |q: &Point| {
        let t = -q.x * s + q.y * c;
        [rho * c - t * s, rho * s + t * c]
    };
    Some(Line {
        rho,
        alpha,
        covariance: [
            sigma2 / n + t_mean * t_mean * var_alpha,
            var_alpha,
            t_mean * var_alpha,
        ],
        start: project(&pts[0]),
        end: project(&pts[pts.len() - 1]),
        beams: (pts[0].beam, pts[pts.len() - 1].beam),
        points: pts.len(),
        rms: (residual / n).sqrt(),
    })
}
