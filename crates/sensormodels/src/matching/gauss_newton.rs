//! Gauss-Newton refinement of a scan's pose on the interpolated likelihood field: Hector SLAM's
//! method (Kohlbrecher et al. 2011) on this project's field. With M(p) = exp(f(p) - f_max) in
//! (0, 1], f the bilinear log p ([PR] Table 6.3), the pose minimises sum_i (1 - M(S_i(x)))^2
//! over the end points S_i(x); each step solves (J^T J) dx = J^T r, with a Levenberg damping
//! added when a step would not lower the residual. The covariance is (J^T J)^-1 times the
//! residual variance, the anchor below included (finite along a direction the scan does not
//! fix, which the anchor alone holds).
//!
//! Departure from Hector: the start (the correlative search's pose) anchors the pose with the
//! weight of one end point ([`Anchor`]). Along a direction the scan does not fix (a corridor
//! whose ends it does not see) J^T J is nearly singular and an unanchored step follows the
//! noise. Measured on laser odometry's mean relation error, the median over six starts of
//! each raw benchmark log: Intel 0.115 -> 0.100 m, FR079 0.055 -> 0.051; held out, ACES 0.313
//! -> 0.302, CSAIL 0.133 -> 0.127 (anchors of 0.4-1.7 points' weight gave Intel 0.090-0.094,
//! of 7-40 points' 0.114-0.125: the start is one point's worth, not a prior to tune).

use crate::geometry::Pose2;
use crate::models::likelihood_field::{LikelihoodField, ScanPoints};

/// The refined robot pose, its covariance and the iterations run.
#[derive(Debug, Clone, Copy)]
pub struct Refined {
    /// Robot pose.
    pub pose: Pose2,
    /// Covariance of (x, y, theta).
    pub covariance: [[f64; 3]; 3],
    /// Gauss-Newton steps taken.
    pub iterations: usize,
}

/// The pull of the start on the refined pose: the information one end point carries, where
/// the field's M = exp(f - f_max) is steepest (about e^-1 / sigma_hit^2 per m^2 at one sigma
/// from a wall), in translation, and in rotation the same at the scan's root-mean-square range.
struct Anchor {
    start: Pose2,
    translation: f64,
    rotation: f64,
}

impl Anchor {
    fn new(field: &LikelihoodField, points: &ScanPoints, start: Pose2) -> Self {
        let sigma = field.params().sigma_hit;
        let translation = (-1.0f64).exp() / (sigma * sigma);
        let res = field.spec().resolution;
        let squares = points.x.iter().zip(&points.y);
        let sum: f64 = squares.map(|(&x, &y)| f64::from(x * x + y * y)).sum();
        let mean_square = sum * res * res / points.len().max(1) as f64;
        Anchor {
            start,
            translation,
            rotation: translation * mean_square,
        }
    }

    /// `(sse, J^T J, J^T r)` of the scan at `pose` with the anchor's residual added.
    fn add(&self, pose: Pose2, (sse, h, g): Equations) -> Equations {
        let d = [
            self.start.x - pose.x,
            self.start.y - pose.y,
            self.start.theta - pose.theta,
        ];
        let w = [self.translation, self.translation, self.rotation];
        let (mut sse, mut h, mut g) = (sse, h, g);
        for k in 0..3 {
            sse += w[k] * d[k] * d[k];
            h[k][k] += w[k];
            g[k] += w[k] * d[k];
        }
        (sse, h, g)
    }
}

/// Residuals' sum of squares, J^T J and J^T r.
type Equations = (f64, [[f64; 3]; 3], [f64; 3]);

/// Residuals sum of squares, J^T J and J^T r at a robot pose.
fn normal_equations(
    field: &LikelihoodField,
    points: &ScanPoints,
    pose: Pose2,
    mount: Pose2,
) -> Equations {
    let f_max = field.peak();
    let (mut sse, mut h, mut g) = (0.0, [[0.0; 3]; 3], [0.0; 3]);
    field.for_each_point(points, pose, mount, |f, grad| {
        let m = (f - f_max).exp();
        let r = 1.0 - m;
        // dM/dpose = M * df/dpose; the residual's derivative is its negative.
        let j = grad.map(|d| m * d);
        sse += r * r;
        for a in 0..3 {
            g[a] += j[a] * r;
            for b in 0..3 {
                h[a][b] += j[a] * j[b];
            }
        }
    });
    (sse, h, g)
}

/// Solves the 3 x 3 system a x = b (Cramer's rule); None when singular.
fn solve(a: [[f64; 3]; 3], b: [f64; 3]) -> Option<[f64; 3]> {
    let det = |m: [[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det(a);
    if d.is_nan() || d.abs() <= 1e-300 {
        return None;
    }
    Some(std::array::from_fn(|k| {
        let mut m = a;
        for r in 0..3 {
            m[r][k] = b[r];
        }
        det(m) / d
    }))
}

/// The inverse of a 3 x 3 matrix, None when singular.
fn inverse(a: [[f64; 3]; 3]) -> Option<[[f64; 3]; 3]> {
    let cols: Vec<[f64; 3]> = (0..3)
        .map(|k| solve(a, std::array::from_fn(|r| f64::from(u8::from(r == k)))))
        .collect::<Option<_>>()?;
    Some(std::array::from_fn(|r| std::array::from_fn(|c| cols[c][r])))
}

/// Refines robot pose `start` (sensor mounted at `mount`) for at most `max_iterations` steps.
pub fn refine(
    field: &LikelihoodField,
    points: &ScanPoints,
    start: Pose2,
    mount: Pose2,
    max_iterations: usize,
) -> Refined {
    let mut pose = start;
    let anchor = Anchor::new(field, points, start);
    let at = |p: Pose2| anchor.add(p, normal_equations(field, points, p, mount));
    let (mut sse, mut h, mut g) = at(pose);
    let mut damping = 0.0;
    let mut iterations = 0;
    while iterations < max_iterations {
        iterations += 1;
        let mut a = h;
        for (k, row) in a.iter_mut().enumerate() {
            row[k] *= 1.0 + damping;
        }
        let Some(step) = solve(a, g) else { break };
        let next = Pose2::new(pose.x + step[0], pose.y + step[1], pose.theta + step[2]);
        let (sse2, h2, g2) = at(next);
        if sse2 <= sse {
            (pose, sse, h, g) = (next, sse2, h2, g2);
            damping *= 0.1;
            let small = step[0].abs().max(step[1].abs()) < 1e-6 && step[2].abs() < 1e-7;
            if small {
                break;
            }
        } else {
            // Levenberg: damp and try again from the same pose.
            damping = if damping == 0.0 { 1e-3 } else { damping * 10.0 };
            if damping > 1e6 {
                break;
            }
        }
    }
    let dof = (points.len() as f64 - 3.0).max(1.0);
    let covariance = inverse(h)
        .map(|inv| inv.map(|row| row.map(|v| v * sse / dof)))
        .unwrap_or([[f64::INFINITY; 3]; 3]);
    Refined {
        pose,
        covariance,
        iterations,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::GridSpec;
    use crate::models::likelihood_field::FieldParams;

    /// A corridor along x (walls at rows 10 and 30 of 0.05 m cells), sigma_hit 4 cm.
    fn corridor() -> LikelihoodField {
        let spec = GridSpec::new(200, 41, 0.05, 0.0, 0.0).unwrap();
        let blocked: Vec<bool> = (0..spec.len())
            .map(|k| k / 200 == 10 || k / 200 == 30)
            .collect();
        let params = FieldParams {
            z_hit: 0.95,
            z_rand: 0.05,
            sigma_hit: 0.04,
            sigma_hit_slope: 0.0,
            max_range: 20.0,
            max_distance: 1.0,
        };
        LikelihoodField::of_blocked(spec, &blocked, params).unwrap()
    }

    #[test]
    fn the_anchor_weighs_one_end_point() {
        let field = corridor();
        // Two points, 3 m and 4 m from the sensor (cells of 0.05 m): rms range^2 12.5 m^2.
        let points = field.scan_points(&[0.0, 1.0], &[3.0, 4.0]).unwrap();
        let anchor = Anchor::new(&field, &points, Pose2::new(1.0, 2.0, 0.5));
        let translation = (-1.0f64).exp() / (0.04 * 0.04);
        assert!((anchor.translation - translation).abs() < 1e-9 * translation);
        assert!((anchor.rotation - 12.5 * translation).abs() < 1e-4 * anchor.rotation);
        // Its residual at a pose off the start: the weighted squares, pulling back to it.
        let (sse, h, g) = anchor.add(Pose2::new(1.1, 2.0, 0.4), (0.0, [[0.0; 3]; 3], [0.0; 3]));
        let want = translation * 0.01 + anchor.rotation * 0.01;
        assert!((sse - want).abs() < 1e-9 * want);
        assert_eq!((h[0][0], h[2][2]), (translation, anchor.rotation));
        assert!(g[0] < 0.0 && g[1] == 0.0 && g[2] > 0.0);
    }

    #[test]
    fn a_scan_of_walls_along_x_leaves_x_where_the_search_put_it() {
        // End points on both walls, none on an end: x is free to the scan (J^T J singular:
        // unanchored, the refinement stopped at its start). From a start 3 cm off in y, the
        // anchored one finds y and keeps x at the start's.
        let field = corridor();
        let angles: Vec<f64> = (0..40).map(|k| 0.3 + 0.06 * k as f64).collect();
        let (x0, y0) = (5.0, 1.0);
        let ranges: Vec<f64> = angles
            .iter()
            .map(|a: &f64| {
                let wall = if a.sin() > 0.0 { 1.525 } else { 0.525 }; // the cells' centres
                (wall - y0) / a.sin()
            })
            .collect();
        let points = field.scan_points(&angles, &ranges).unwrap();
        let start = Pose2::new(x0 + 0.013, y0 + 0.03, 0.0);
        let fine = refine(&field, &points, start, Pose2::new(0.0, 0.0, 0.0), 30);
        assert!((fine.pose.y - y0).abs() < 0.005, "{:?}", fine.pose);
        assert!((fine.pose.x - start.x).abs() < 1e-3, "{:?}", fine.pose);
    }
}
