//! Planar poses and the end points of range-finder beams.
//!
//! Frames follow ROS REP-103: x forward, y left, theta counter-clockwise. The lecture's slide
//! "Handling Range Measurement on Grid" writes the rotation as [[cos, sin], [-sin, cos]]; for a
//! counter-clockwise theta that is the transpose of the rotation, so the end point of a beam of
//! range d at bearing a from a sensor at (x, y, theta) is (x + d cos(theta + a), y + d sin(theta + a)).

use rayon::prelude::*;

use crate::error::{check_finite, check_len, Error, Result};

/// A planar pose (x, y in metres, theta in radians, counter-clockwise).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pose2 {
    /// x in metres.
    pub x: f64,
    /// y in metres.
    pub y: f64,
    /// Heading in radians, counter-clockwise from the x axis.
    pub theta: f64,
}

/// Wraps an angle into [-pi, pi).
pub fn wrap_angle(a: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    (a + std::f64::consts::PI).rem_euclid(two_pi) - std::f64::consts::PI
}

impl Pose2 {
    /// A pose from its three components.
    pub const fn new(x: f64, y: f64, theta: f64) -> Self {
        Pose2 { x, y, theta }
    }

    /// The pose from a `[x, y, theta]` slice of length 3.
    pub fn from_slice(v: &[f64]) -> Self {
        Pose2 {
            x: v[0],
            y: v[1],
            theta: v[2],
        }
    }

    /// `self ∘ other`: `other` expressed in this pose's frame, taken to the parent frame.
    pub fn compose(&self, other: &Pose2) -> Pose2 {
        let (s, c) = self.theta.sin_cos();
        Pose2 {
            x: self.x + c * other.x - s * other.y,
            y: self.y + s * other.x + c * other.y,
            theta: wrap_angle(self.theta + other.theta),
        }
    }

    /// The inverse transform: `p.inverse().compose(&p)` is the identity.
    pub fn inverse(&self) -> Pose2 {
        let (s, c) = self.theta.sin_cos();
        Pose2 {
            x: -c * self.x - s * self.y,
            y: s * self.x - c * self.y,
            theta: wrap_angle(-self.theta),
        }
    }

    /// The pose of `other` in this pose's frame: `self.inverse() ∘ other`.
    pub fn relative(&self, other: &Pose2) -> Pose2 {
        self.inverse().compose(other)
    }

    /// A point given in this pose's frame, in the parent frame.
    pub fn transform_point(&self, px: f64, py: f64) -> [f64; 2] {
        let (s, c) = self.theta.sin_cos();
        [self.x + c * px - s * py, self.y + s * px + c * py]
    }
}

/// The frame in which [`end_points`] returns beam end points.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Frame {
    /// Relative to the sensor (x along the beam of bearing 0).
    Sensor,
    /// Relative to the robot: the mounting pose composed first.
    Robot,
    /// In the map: robot pose, then mounting pose, then the beam.
    World,
}

/// Checks a flat `(N, 3)` pose array: length a multiple of 3, every value finite.
pub fn check_poses(name: &str, poses: &[f64]) -> Result<usize> {
    if !poses.len().is_multiple_of(3) {
        return Err(Error::invalid(
            name,
            format!(
                "expected an (N, 3) array of [x, y, theta], got {} values",
                poses.len()
            ),
        ));
    }
    check_finite(name, poses)?;
    Ok(poses.len() / 3)
}

/// End points of K beams for N robot poses, flat `(N, K, 2)` in row-major order.
///
/// `ranges` holds either K ranges (one scan seen from every pose, the particle-filter case)
/// or N * K (one scan per pose, the log case). A non-finite range (REP-117: NaN invalid,
/// +inf no return, -inf too close) has no end point and gives NaN coordinates.
pub fn end_points(
    poses: &[f64],
    sensor_pose: Pose2,
    angles: &[f64],
    ranges: &[f64],
    frame: Frame,
) -> Result<Vec<f64>> {
    let n = check_poses("poses", poses)?;
    check_finite(
        "sensor_pose",
        &[sensor_pose.x, sensor_pose.y, sensor_pose.theta],
    )?;
    check_finite("angles", angles)?;
    let k = angles.len();
    let per_pose = ranges.len() != k || n == 1;
    if per_pose {
        check_len("ranges", ranges, n * k)?;
    }
    // Unit vectors of the beams in the sensor frame, computed once for all poses.
    let beams: Vec<(f64, f64)> = angles.iter().map(|a| (a.cos(), a.sin())).collect();
    let mut out = vec![0.0; n * k * 2];
    out.par_chunks_mut((k * 2).max(1))
        .enumerate()
        .for_each(|(i, row)| {
            let frame_pose = match frame {
                Frame::Sensor => Pose2::default(),
                Frame::Robot => sensor_pose,
                Frame::World => Pose2::from_slice(&poses[3 * i..3 * i + 3]).compose(&sensor_pose),
            };
            let scan = if per_pose {
                &ranges[i * k..(i + 1) * k]
            } else {
                ranges
            };
            beam_end_points(&frame_pose, &beams, scan, row);
        });
    Ok(out)
}

/// End points of one scan from one sensor pose into `out` (2 values per beam).
fn beam_end_points(sensor: &Pose2, beams: &[(f64, f64)], ranges: &[f64], out: &mut [f64]) {
    let (s, c) = sensor.theta.sin_cos();
    for ((&(ca, sa), &d), xy) in beams.iter().zip(ranges).zip(out.chunks_exact_mut(2)) {
        if d.is_finite() {
            // Rotating the beam's unit vector by theta: cos(theta + a), sin(theta + a).
            xy[0] = sensor.x + d * (c * ca - s * sa);
            xy[1] = sensor.y + d * (s * ca + c * sa);
        } else {
            xy[0] = f64::NAN;
            xy[1] = f64::NAN;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn compose_with_inverse_is_identity() {
        let p = Pose2::new(1.0, -2.0, 0.7);
        let id = p.inverse().compose(&p);
        assert!(id.x.abs() < 1e-12 && id.y.abs() < 1e-12 && id.theta.abs() < 1e-12);
    }

    #[test]
    fn wrap_angle_range() {
        assert!((wrap_angle(3.0 * std::f64::consts::PI) + std::f64::consts::PI).abs() < 1e-12);
        assert!((wrap_angle(0.5) - 0.5).abs() < 1e-15);
        assert!((wrap_angle(-7.0) - (-7.0 + std::f64::consts::TAU)).abs() < 1e-12);
    }

    #[test]
    fn end_point_of_beam_to_the_left() {
        // Robot at (1, 2) facing +y; a beam at bearing -pi/2 points along +x (to the robot's right).
        let pose = [1.0, 2.0, std::f64::consts::FRAC_PI_2];
        let out = end_points(
            &pose,
            Pose2::default(),
            &[-std::f64::consts::FRAC_PI_2],
            &[3.0],
            Frame::World,
        )
        .unwrap();
        assert!((out[0] - 4.0).abs() < 1e-12 && (out[1] - 2.0).abs() < 1e-12);
    }

    #[test]
    fn mounting_offset_is_composed_first() {
        // Laser 0.25 m ahead of a robot facing -x: a beam of 1 m ends 1.25 m behind the origin.
        let pose = [0.0, 0.0, std::f64::consts::PI];
        let mount = Pose2::new(0.25, 0.0, 0.0);
        let out = end_points(&pose, mount, &[0.0], &[1.0], Frame::World).unwrap();
        assert!((out[0] + 1.25).abs() < 1e-12 && out[1].abs() < 1e-12);
    }

    #[test]
    fn non_finite_range_has_no_end_point() {
        let out = end_points(
            &[0.0, 0.0, 0.0],
            Pose2::default(),
            &[0.0, 0.1],
            &[f64::INFINITY, 1.0],
            Frame::World,
        )
        .unwrap();
        assert!(out[0].is_nan() && out[1].is_nan() && out[2].is_finite());
    }

    #[test]
    fn rejects_nan_pose_and_wrong_lengths() {
        let err = end_points(
            &[0.0, f64::NAN, 0.0],
            Pose2::default(),
            &[0.0],
            &[1.0],
            Frame::World,
        );
        assert!(matches!(err, Err(Error::InvalidArgument { ref name, .. }) if name == "poses"));
        let err = end_points(
            &[0.0; 6],
            Pose2::default(),
            &[0.0, 1.0],
            &[1.0; 3],
            Frame::World,
        );
        assert!(
            matches!(err, Err(Error::Shape { ref name, expected: 4, got: 3 }) if name == "ranges")
        );
        let err = end_points(&[0.0; 4], Pose2::default(), &[0.0], &[1.0], Frame::World);
        assert!(matches!(err, Err(Error::InvalidArgument { ref name, .. }) if name == "poses"));
    }
}
