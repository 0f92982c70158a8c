//! The cone-shaped inverse sensor model of sonar, [PR] Table 9.2
//! (`inverse_range_sensor_model`), for occupancy grid mapping with known poses ([PR] Table 9.1).
//!
//! A cell whose centre lies at distance r and bearing phi from a transducer reading z, inside
//! the cone (|phi| <= beta / 2), is
//! - occupied (`l_occ`) if z < z_max and |r - z| < alpha / 2, the arc at the reading of
//!   thickness alpha;
//! - free (`l_free`) if r <= z, the sector before the arc;
//! - unchanged (l_0 = 0 here) beyond min(z_max, z + alpha / 2) or outside the cone.
//!
//! A no-echo reading (z >= z_max) frees the whole cone out to z_max, as Table 9.2 says.
//! Deviation from [PR]: each reading updates its own cone; Table 9.2 gives a cell to the beam
//! nearest in bearing, which is the same for a ring whose cones do not overlap.

use crate::error::{check_len, Error, Result};
use crate::geometry::wrap_angle;
use crate::grid::GridSpec;
use crate::interrupt::Interrupt;

/// The parameters of Table 9.2 for a cone.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ConeInverse {
    /// Log-odds added to an occupied cell.
    pub l_occ: f64,
    /// Log-odds added to a free cell (negative).
    pub l_free: f64,
    /// Obstacle thickness alpha, metres.
    pub alpha: f64,
    /// Opening angle beta, radians.
    pub beta: f64,
    /// The maximum reading z_max, metres.
    pub z_max: f64,
}

/// What the readings did: occupied arcs drawn, no-echo cones cleared, readings skipped.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ConeCounts {
    /// Readings that marked an arc occupied.
    pub hits: usize,
    /// No-echo readings, that only cleared their cone.
    pub cleared: usize,
    /// NaN or negative readings and non-finite poses, not used.
    pub skipped: usize,
}

impl ConeInverse {
    fn validate(&self) -> Result<()> {
        for (name, v) in [("alpha", self.alpha), ("z_max", self.z_max)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(Error::invalid(
                    name,
                    format!("{v}; expected a positive length"),
                ));
            }
        }
        super::cone::check_opening(self.beta)
    }
}

/// Adds Table 9.2's log-odds of every reading to `log_odds` (row-major, `spec`): readings
/// `ranges` (M,) from transducer poses `sensors` (M, 3) in the world.
pub fn accumulate_cones(
    log_odds: &mut [f32],
    spec: &GridSpec,
    sensors: &[f64],
    ranges: &[f64],
    model: &ConeInverse,
) -> Result<ConeCounts> {
    model.validate()?;
    check_len("log_odds", log_odds, spec.len())?;
    check_len("sensors", sensors, ranges.len() * 3)?;
    let mut counts = ConeCounts::default();
    let stop = Interrupt::current();
    for (s, &z) in sensors.chunks_exact(3).zip(ranges) {
        stop.check()?;
        if z.is_nan() || z < 0.0 || !s.iter().all(|v| v.is_finite()) {
            counts.skipped += 1;
            continue;
        }
        if z >= model.z_max {
            counts.cleared += 1;
        } else {
            counts.hits += 1;
        }
        update_cone(log_odds, spec, s, z.min(model.z_max), model);
    }
    Ok(counts)
}

/// The updates of one reading z from transducer pose `s`, cell by cell over its cone's box.
fn update_cone(log_odds: &mut [f32], spec: &GridSpec, s: &[f64], z: f64, m: &ConeInverse) {
    let reach = m.z_max.min(z + m.alpha / 2.0);
    let hit = z < m.z_max;
    let res = spec.resolution;
    let cell = |v: f64, origin: f64, n: usize| {
        ((v - origin) / res).floor().clamp(0.0, n as f64 - 1.0) as usize
    };
    let (i0, i1) = (
        cell(s[0] - reach, spec.origin_x, spec.width),
        cell(s[0] + reach, spec.origin_x, spec.width),
    );
    let (j0, j1) = (
        cell(s[1] - reach, spec.origin_y, spec.height),
        cell(s[1] + reach, spec.origin_y, spec.height),
    );
    for j in j0..=j1 {
        let cy = spec.origin_y + (j as f64 + 0.5) * res - s[1];
        for i in i0..=i1 {
            let cx = spec.origin_x + (i as f64 + 0.5) * res - s[0];
            let r = cx.hypot(cy);
            if r > reach || wrap_angle(cy.atan2(cx) - s[2]).abs() > m.beta / 2.0 {
                continue;
            }
            let l = if hit && (r - z).abs() < m.alpha / 2.0 {
                m.l_occ
            } else if r <= z {
                m.l_free
            } else {
                continue;
            };
            log_odds[spec.index(i, j)] += l as f32;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_reading_frees_its_sector_and_marks_its_arc() {
        let spec = GridSpec::new(100, 100, 0.05, 0.0, 0.0).unwrap();
        let mut l = vec![0.0f32; spec.len()];
        let model = ConeInverse {
            l_occ: 2.0,
            l_free: -1.0,
            alpha: 0.1,
            beta: 30f64.to_radians(),
            z_max: 4.0,
        };
        // From (0.025, 2.525) facing +x, reading 2 m.
        let counts = accumulate_cones(&mut l, &spec, &[0.025, 2.525, 0.0], &[2.0], &model).unwrap();
        assert_eq!(counts.hits, 1);
        let at = |x: f64, y: f64| l[spec.cell_of(x, y).map(|(i, j)| spec.index(i, j)).unwrap()];
        assert_eq!(at(1.025, 2.525), -1.0); // before the arc, on the axis
        assert_eq!(at(2.025, 2.525), 2.0); // on the arc
        assert_eq!(at(2.025 * 0.9659, 2.525 + 2.0 * 0.2588 * 0.9), 2.0); // on the arc, 13.5 deg off
        assert_eq!(at(1.025, 2.525 + 1.0 * 0.5), 0.0); // 26.6 deg off: outside the cone
        assert_eq!(at(2.525, 2.525), 0.0); // beyond the arc
                                           // A no-echo reading frees the whole cone.
        let mut l2 = vec![0.0f32; spec.len()];
        let c = accumulate_cones(
            &mut l2,
            &spec,
            &[0.025, 2.525, 0.0],
            &[f64::INFINITY],
            &model,
        )
        .unwrap();
        assert_eq!((c.hits, c.cleared), (0, 1));
        assert_eq!(
            l2[spec
                .cell_of(3.9, 2.525)
                .map(|(i, j)| spec.index(i, j))
                .unwrap()],
            -1.0
        );
        assert!(l2.iter().all(|&v| v <= 0.0));
    }
}
