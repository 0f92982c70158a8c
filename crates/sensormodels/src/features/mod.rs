//! Features of a range scan ([PR] 6.6, the lecture's "Features (sonar, laser, vision): extract
//! features such as doors, hallways from sensor data"): line segments by split-and-merge
//! ([`split_and_merge`]), corners where adjacent lines meet ([`corners`]) and doors, gaps of a
//! door's width between collinear segments that the beams see through ([`doors`]). Everything is
//! in the sensor's frame; as landmark measurements a corner or a door is a point (range,
//! bearing) and a line its normal form (rho, alpha).

pub mod corners;
pub mod doors;
pub mod params;
pub mod split_and_merge;

use crate::error::{Error, Result};

pub use corners::Corner;
pub use doors::Door;
pub use params::FeatureParams;
pub use split_and_merge::Line;

/// The features of one scan, and how many of its beams were points.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ScanFeatures {
    pub lines: Vec<Line>,
    pub corners: Vec<Corner>,
    pub doors: Vec<Door>,
    pub points: usize,
}

/// The features of the scan of `ranges` at bearings `angles` (in the sensor frame, increasing).
/// A scan with fewer than two points has none (not an error: `points` says so).
pub fn extract(ranges: &[f64], angles: &[f64], params: &FeatureParams) -> Result<ScanFeatures> {
    params.validate()?;
    if ranges.len() != angles.len() {
        return Err(Error::invalid(
            "angles",
            format!("{} angles for {} ranges", angles.len(), ranges.len()),
        ));
    }
    if angles.iter().any(|a| !a.is_finite()) || angles.windows(2).any(|w| w[1] <= w[0]) {
        return Err(Error::invalid(
            "angles",
            "expected finite, strictly increasing bearings",
        ));
    }
    let points = split_and_merge::points(ranges, angles, params);
    let lines = split_and_merge::lines(&points, params);
    let corners = corners::corners(&lines, params);
    let doors = doors::doors(&lines, ranges, angles, params);
    Ok(ScanFeatures {
        lines,
        corners,
        doors,
        points: points.iter().map(|c| c.len()).sum(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::{FRAC_PI_2, PI};

    /// The range along bearing `a` from the origin to the nearest of `walls` (segments).
    fn cast(a: f64, walls: &[[f64; 4]]) -> f64 {
        let (c, s) = (a.cos(), a.sin());
        let mut best = f64::INFINITY;
        for w in walls {
            let (ex, ey) = (w[2] - w[0], w[3] - w[1]);
            let det = c * (-ey) - s * (-ex);
            if det.abs() < 1e-12 {
                continue;
            }
            // t (c, s) = w0 + u e: solve for t, u.
            let t = (w[0] * (-ey) - w[1] * (-ex)) / det;
            let u = (c * w[1] - s * w[0]) / det;
            if t > 1e-9 && (-1e-12..=1.0 + 1e-12).contains(&u) {
                best = best.min(t);
            }
        }
        best
    }

    fn room(door: bool) -> (Vec<f64>, Vec<f64>) {
        let mut walls = vec![
            [-5.0, -1.5, 3.0, -1.5], // right
            [3.0, -1.5, 3.0, 2.0],   // front
            [-5.0, 2.0, -5.0, -1.5], // back
        ];
        if door {
            walls.push([3.0, 2.0, 1.4, 2.0]);
            walls.push([0.5, 2.0, -5.0, 2.0]);
            walls.push([3.0, 4.0, -5.0, 4.0]); // the corridor's far wall
        } else {
            walls.push([3.0, 2.0, -5.0, 2.0]);
        }
        let angles: Vec<f64> = (0..1081)
            .map(|k| -0.75 * PI + 1.5 * PI * k as f64 / 1080.0)
            .collect();
        let ranges = angles.iter().map(|&a| cast(a, &walls)).collect();
        (ranges, angles)
    }

    fn has_line(f: &ScanFeatures, rho: f64, alpha: f64) -> bool {
        f.lines.iter().any(|l| {
            (l.rho - rho).abs() < 1e-9 && crate::geometry::wrap_angle(l.alpha - alpha).abs() < 1e-9
        })
    }

    #[test]
    fn a_room_gives_its_walls_and_corners_exactly() {
        let (r, a) = room(false);
        let f = extract(&r, &a, &FeatureParams::default()).unwrap();
        assert_eq!(f.lines.len(), 3, "{:?}", f.lines);
        assert!(
            has_line(&f, 1.5, -FRAC_PI_2) && has_line(&f, 3.0, 0.0) && has_line(&f, 2.0, FRAC_PI_2)
        );
        assert_eq!(f.corners.len(), 2);
        for (c, (x, y)) in f.corners.iter().zip([(3.0, -1.5), (3.0, 2.0)]) {
            assert!((c.x - x).abs() < 1e-9 && (c.y - y).abs() < 1e-9, "{c:?}");
            assert!((c.angle - FRAC_PI_2).abs() < 1e-9);
        }
        assert!(f.doors.is_empty());
        // Noise-free points: zero residuals, zero covariance.
        assert!(f
            .lines
            .iter()
            .all(|l| l.rms < 1e-9 && l.covariance[1].abs() < 1e-15));
    }

    #[test]
    fn a_gap_of_a_doors_width_that_the_beams_pass_is_a_door() {
        let (r, a) = room(true);
        let f = extract(&r, &a, &FeatureParams::default()).unwrap();
        assert_eq!(f.doors.len(), 1, "{:?}", f.lines);
        let d = f.doors[0];
        assert!(
            (d.width - 0.9).abs() < 0.05 && (d.x - 0.95).abs() < 0.05 && (d.y - 2.0).abs() < 1e-9
        );
        // Narrower door widths: none.
        let narrow = FeatureParams {
            door_width: (0.2, 0.5),
            ..FeatureParams::default()
        };
        assert!(extract(&r, &a, &narrow).unwrap().doors.is_empty());
    }

    #[test]
    fn empty_scans_have_no_features_and_bad_parameters_are_named() {
        let a = [0.0, 0.1, 0.2];
        let none = extract(&[f64::INFINITY; 3], &a, &FeatureParams::default()).unwrap();
        assert_eq!((none.points, none.lines.len()), (0, 0));
        let one = extract(
            &[1.0, f64::NAN, f64::INFINITY],
            &a,
            &FeatureParams::default(),
        )
        .unwrap();
        assert_eq!((one.points, one.lines.len()), (1, 0));
        let bad = FeatureParams {
            split_distance: 0.0,
            ..FeatureParams::default()
        };
        assert!(
            matches!(extract(&[1.0; 3], &a, &bad), Err(Error::InvalidArgument { name, .. }) if name == "split_distance")
        );
        let odd = FeatureParams {
            door_width: (1.2, 0.7),
            ..FeatureParams::default()
        };
        assert!(odd.validate().is_err());
        assert!(extract(&[1.0; 3], &[0.0, 0.2, 0.1], &FeatureParams::default()).is_err());
    }
}
