//! Doors and hallway openings: a gap of a door's width (`door_width`) between two segments on
//! one line (normals within `door_alignment`, offsets within `door_offset`), through which every
//! beam of the gap reads beyond the line (or no return): an open door, not a dark patch of wall.

use super::params::FeatureParams;
use super::split_and_merge::Line;

/// A door: the middle of the gap, its width and the lines on either side.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Door {
    pub x: f64,
    pub y: f64,
    pub width: f64,
    pub lines: (usize, usize),
}

/// The doors between lines that follow one another in the scan (up to two apart: a post or
/// clutter in the opening may make a short segment of its own).
pub fn doors(lines: &[Line], ranges: &[f64], angles: &[f64], p: &FeatureParams) -> Vec<Door> {
    let mut out = Vec::new();
    for j in 1..lines.len() {
        for i in j.saturating_sub(3)..j {
            if let Some(d) = door(lines, i, j, ranges, angles, p) {
                out.push(d);
                break;
            }
        }
    }
    out
}

fn door(
    lines: &[Line],
    i: usize,
    j: usize,
    ranges: &[f64],
    angles: &[f64],
    p: &FeatureParams,
) -> Option<Door> {
    let (a, b) = (&lines[i], &lines[j]);
    let turn = crate::geometry::wrap_angle(a.alpha - b.alpha).abs();
    if turn > p.door_alignment || (a.rho - b.rho).abs() > p.door_offset {
        return None;
    }
    let width = (b.start[0] - a.end[0]).hypot(b.start[1] - a.end[1]);
    if width < p.door_width.0 || width > p.door_width.1 {
        return None;
    }
    // Every beam between the two segments passes the line by more than door_offset.
    let (first, last) = (a.beams.1 + 1, b.beams.0);
    if first >= last {
        return None;
    }
    let open = (first..last).all(|k| {
        let (c, s) = (angles[k].cos(), angles[k].sin());
        let along = c * a.alpha.cos() + s * a.alpha.sin();
        let through = if along > 1e-9 {
            a.rho / along
        } else {
            f64::INFINITY
        };
        let r = ranges[k];
        !r.is_finite() || r >= p.max_range || r > through + p.door_offset
    });
    open.then(|| Door {
        x: 0.5 * (a.end[0] + b.start[0]),
        y: 0.5 * (a.end[1] + b.start[1]),
        width,
        lines: (i, j),
    })
}
