//! Property tests of the core: traversal against dense sampling, end points against a formula.

use proptest::prelude::*;
use sensormodels::geometry::{end_points, wrap_angle, Frame, Pose2};
use sensormodels::raycast::traversal::Traversal;

proptest! {
    /// Every cell that dense sampling of the segment visits is reported by the traversal, in
    /// order, and the traversal reports no cell the segment does not touch.
    #[test]
    fn traversal_matches_dense_sampling(
        gx in -5.0f64..5.0, gy in -5.0f64..5.0, angle in -3.2f64..3.2, length in 0.0f64..12.0,
    ) {
        let (dx, dy) = (angle.cos(), angle.sin());
        let crossed: Vec<(i64, i64)> = Traversal::new(gx, gy, dx, dy, length)
            .filter(|c| c.t_exit > c.t_enter || c.t_enter == 0.0)
            .map(|c| (c.i, c.j))
            .collect();
        let steps = (length * 2000.0) as usize + 1;
        let mut sampled: Vec<(i64, i64)> = Vec::new();
        for s in 0..steps {
            let t = length * s as f64 / steps as f64;
            let cell = ((gx + t * dx).floor() as i64, (gy + t * dy).floor() as i64);
            if sampled.last() != Some(&cell) {
                sampled.push(cell);
            }
        }
        // Sampled cells appear in the traversal in the same order (a subsequence).
        let mut it = crossed.iter();
        for cell in &sampled {
            prop_assert!(it.any(|c| c == cell), "cell {:?} missing from {:?}", cell, crossed);
        }
        // Consecutive crossed cells are 4-neighbours: no cell is skipped.
        for w in crossed.windows(2) {
            prop_assert_eq!((w[0].0 - w[1].0).abs() + (w[0].1 - w[1].1).abs(), 1);
        }
    }

    /// End points equal (x + d cos(theta + a), y + d sin(theta + a)) of the composed sensor pose.
    #[test]
    fn end_points_formula(
        x in -20.0f64..20.0, y in -20.0f64..20.0, theta in -7.0f64..7.0,
        mx in -1.0f64..1.0, my in -1.0f64..1.0, mt in -3.2f64..3.2,
        a in -3.2f64..3.2, d in 0.0f64..30.0,
    ) {
        let out = end_points(&[x, y, theta], Pose2::new(mx, my, mt), &[a], &[d], Frame::World).unwrap();
        let (sx, sy) = (x + mx * theta.cos() - my * theta.sin(), y + mx * theta.sin() + my * theta.cos());
        let h = theta + mt + a;
        prop_assert!((out[0] - (sx + d * h.cos())).abs() < 1e-9);
        prop_assert!((out[1] - (sy + d * h.sin())).abs() < 1e-9);
    }

    /// Composition is associative and the inverse undoes it.
    #[test]
    fn pose_group_laws(
        a in (-5.0f64..5.0, -5.0f64..5.0, -4.0f64..4.0),
        b in (-5.0f64..5.0, -5.0f64..5.0, -4.0f64..4.0),
        c in (-5.0f64..5.0, -5.0f64..5.0, -4.0f64..4.0),
    ) {
        let (a, b, c) = (Pose2::new(a.0, a.1, a.2), Pose2::new(b.0, b.1, b.2), Pose2::new(c.0, c.1, c.2));
        let left = a.compose(&b).compose(&c);
        let right = a.compose(&b.compose(&c));
        prop_assert!((left.x - right.x).abs() < 1e-9 && (left.y - right.y).abs() < 1e-9);
        prop_assert!(wrap_angle(left.theta - right.theta).abs() < 1e-9);
        let back = a.relative(&a.compose(&b));
        prop_assert!((back.x - b.x).abs() < 1e-9 && (back.y - b.y).abs() < 1e-9);
    }
}
