//! Property tests of the core: traversal against dense sampling, end points against a formula.

use proptest::prelude::*;
use sensormodels::geometry::{end_points, wrap_angle, Frame, Pose2};
use sensormodels::grid::{Grid, GridSpec};
use sensormodels::raycast::exact::{walk, Exact};
use sensormodels::raycast::marching::Marching;
use sensormodels::raycast::traversal::Traversal;
use sensormodels::raycast::{Obstacles, OffMap, RayCast, Start, Unknown};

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

proptest! {
    /// Marching's batch paths (`cast_scan`, `cast_many`: jumps and walk steps, scalar lanes or
    /// AVX-512) return the exact ranges, up to rounding: on random grids, both border policies,
    /// scans from inside, outside and on the edge of the map, enough beams for the wide path.
    #[test]
    fn marching_batch_equals_exact(
        (w, h, codes) in (1usize..40, 1usize..40).prop_flat_map(|(w, h)| {
            let cell = prop_oneof![12 => Just(0u8), 1 => Just(1u8), 1 => Just(2u8)];
            (Just(w), Just(h), proptest::collection::vec(cell, w * h))
        }),
        origin in (-1.0f64..1.0, -1.0f64..1.0),
        pose in (-0.5f64..1.5, -0.5f64..1.5, -3.2f64..3.2),
        beams in 1usize..120,
        walled in any::<bool>(),
        max_range in 0.05f64..5.0,
    ) {
        let spec = GridSpec::new(w, h, 0.1, origin.0, origin.1).unwrap();
        let grid = Grid::from_codes(spec, &codes).unwrap();
        let off_map = if walled { OffMap::Hit } else { OffMap::MaxRange };
        let obs = Obstacles::new(&grid, max_range, Unknown::Free, off_map).unwrap();
        let (exact, marching) = (Exact::new(obs.clone()), Marching::new(obs));
        let (x, y) = (origin.0 + pose.0 * 0.1 * w as f64, origin.1 + pose.1 * 0.1 * h as f64);
        let angles: Vec<f64> = (0..beams).map(|k| -3.1 + 6.2 * k as f64 / beams as f64).collect();
        let mut scan = vec![0.0; beams];
        marching.cast_scan(x, y, pose.2, &angles, &mut scan);
        let rays: Vec<f64> = angles.iter().flat_map(|a| [x, y, pose.2 + a]).collect();
        let mut many = vec![0.0; beams];
        marching.cast_many(&rays, &mut many);
        for (k, a) in angles.iter().enumerate() {
            let want = exact.cast(x, y, pose.2 + a);
            prop_assert!((scan[k] - want).abs() < 1e-9, "beam {}: {} vs exact {}", k, scan[k], want);
            prop_assert!((many[k] - want).abs() < 1e-9, "ray {}: {} vs exact {}", k, many[k], want);
        }
    }
}

/// The range of the plain cell walk ([`walk`] from where the ray enters the map), as `Exact`
/// cast before it skipped empty blocks.
fn cell_walk(obs: &Obstacles, x: f64, y: f64, theta: f64) -> f64 {
    let ray = match obs.start(x, y, theta) {
        Start::Done(range) => return range,
        Start::Ray(ray) => ray,
    };
    if ray.t_in >= ray.max_t {
        return ray.max_t * obs.spec().resolution;
    }
    let (sx, sy) = (ray.gx + ray.t_in * ray.dx, ray.gy + ray.t_in * ray.dy);
    let end = ray.t_out.min(ray.max_t) - ray.t_in;
    let cells = match walk(obs, sx, sy, ray.dx, ray.dy, end) {
        Some(t) => (ray.t_in + t).min(ray.max_t),
        None => obs.miss(&ray),
    };
    cells * obs.spec().resolution
}

proptest! {
    /// Exact's block skipping returns the plain cell walk's ranges: maps of every size (blocks
    /// reaching past the edge), sparse and crowded, both border policies, rays from cell centres
    /// and block corners along headings through lattice corners as well as from anywhere along
    /// any heading, from on and off the map.
    #[test]
    fn exact_skipping_empty_blocks_equals_the_cell_walk(
        (w, h, codes) in (1usize..70, 1usize..70).prop_flat_map(|(w, h)| {
            let cell = prop_oneof![30 => Just(0u8), 1 => Just(1u8)];
            (Just(w), Just(h), proptest::collection::vec(cell, w * h))
        }),
        start in (-0.2f64..1.2, -0.2f64..1.2),
        snap in 0u8..3,
        heading in prop_oneof![
            -3.2f64..3.2,
            (-4i32..=4, -4i32..=4).prop_map(|(a, b)| f64::from(b).atan2(f64::from(a))),
        ],
        walled in any::<bool>(),
    ) {
        let spec = GridSpec::new(w, h, 0.1, 0.0, 0.0).unwrap();
        let grid = Grid::from_codes(spec, &codes).unwrap();
        let off_map = if walled { OffMap::Hit } else { OffMap::MaxRange };
        let obs = Obstacles::new(&grid, 10.0, Unknown::Free, off_map).unwrap();
        let exact = Exact::new(obs.clone());
        let (mut gx, mut gy) = (start.0 * w as f64, start.1 * h as f64);
        if snap == 1 {
            (gx, gy) = (gx.floor() + 0.5, gy.floor() + 0.5); // a cell's centre
        } else if snap == 2 {
            (gx, gy) = ((gx / 8.0).round() * 8.0, (gy / 8.0).round() * 8.0); // a block's corner
        }
        let (x, y) = (gx * 0.1, gy * 0.1);
        let (got, want) = (exact.cast(x, y, heading), cell_walk(&obs, x, y, heading));
        // The same crossings in the same closed form: the same range to the bit, corners and
        // all.
        prop_assert_eq!(got.to_bits(), want.to_bits(), "{} vs the cell walk's {}", got, want);
    }
}
