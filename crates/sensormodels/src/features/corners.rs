//! Corners: where two lines adjacent in the scan meet at an angle in `corner_angle`, their near
//! ends within `corner_gap` of the intersection (so that a corner hidden behind a gap or an
//! occlusion is not invented).

use super::params::FeatureParams;
use super::split_and_merge::Line;

/// A corner: the intersection point, the angle between the two lines (rad, in [0, pi/2] folded:
/// pi/2 for a right angle) and the indices of the lines.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Corner {
    pub x: f64,
    pub y: f64,
    pub angle: f64,
    pub lines: (usize, usize),
}

/// The corners between consecutive lines.
pub fn corners(lines: &[Line], p: &FeatureParams) -> Vec<Corner> {
    let mut out = Vec::new();
    for i in 1..lines.len() {
        let (a, b) = (&lines[i - 1], &lines[i]);
        // The angle between the lines' directions, folded into [0, pi/2].
        let mut angle = (a.alpha - b.alpha).rem_euclid(std::f64::consts::PI);
        if angle > std::f64::consts::FRAC_PI_2 {
            angle = std::f64::consts::PI - angle;
        }
        let (lo, hi) = p.corner_angle;
        let folded_lo = lo.min(std::f64::consts::PI - hi);
        if angle < folded_lo {
            continue;
        }
        let det = (b.alpha - a.alpha).sin();
        // x cos(a) + y sin(a) = rho_a, likewise b: Cramer's rule.
        let x = (a.rho * b.alpha.sin() - b.rho * a.alpha.sin()) / det;
        let y = (b.rho * a.alpha.cos() - a.rho * b.alpha.cos()) / det;
        let near = |e: [f64; 2]| (e[0] - x).hypot(e[1] - y) <= p.corner_gap;
        if near(a.end) && near(b.start) {
            out.push(Corner {
                x,
                y,
                angle,
                lines: (i - 1, i),
            });
        }
    }
    out
}
