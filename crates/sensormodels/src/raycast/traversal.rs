//! Exact grid traversal (Amanatides & Woo 1987, "A Fast Voxel Traversal Algorithm for Ray
//! Tracing"): every cell a ray passes through, in order, with the distances at which the ray
//! enters and leaves it. Works in grid units (one cell = 1), so callers divide metres by the
//! resolution first.

use super::exact::{x_next, Crossings};

/// One cell crossed by a ray, with the ray parameter (distance in cells) at entry and exit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Crossing {
    /// Column (may be off the grid: the caller decides what that means).
    pub i: i64,
    /// Row.
    pub j: i64,
    /// Distance along the ray at which it enters the cell.
    pub t_enter: f64,
    /// Distance along the ray at which it leaves the cell.
    pub t_exit: f64,
}

/// Iterator over the cells crossed by a ray from `start` along a unit direction, up to `t_end`:
/// every cell entered at a distance `t_enter <= t_end`.
///
/// Where the ray passes exactly through a cell corner, the x step is taken first and the cell
/// beside the corner is reported with `t_enter == t_exit` (a zero-length crossing).
#[derive(Debug, Clone)]
pub struct Traversal {
    i: i64,
    j: i64,
    x: Crossings,
    y: Crossings,
    kx: i64,
    ky: i64,
    t: f64,
    t_end: f64,
}

impl Traversal {
    /// A traversal from grid position `(gx, gy)` along the unit vector `(dx, dy)` to distance
    /// `t_end` (cells). The start position must be finite.
    pub fn new(gx: f64, gy: f64, dx: f64, dy: f64, t_end: f64) -> Self {
        let (i, j) = (gx.floor() as i64, gy.floor() as i64);
        Traversal {
            i,
            j,
            x: Crossings::new(gx, i, dx),
            y: Crossings::new(gy, j, dy),
            kx: 0,
            ky: 0,
            t: 0.0,
            t_end,
        }
    }
}

impl Iterator for Traversal {
    type Item = Crossing;

    fn next(&mut self) -> Option<Crossing> {
        // A cell entered exactly at t_end holds the end point (cells are half-open, [i, i + 1)).
        if self.t > self.t_end {
            return None;
        }
        let (i, j, t_enter) = (self.i, self.j, self.t);
        // The crossings and the choice between them are exact's walk's
        // (super::exact::Crossings): the two break a tie at a corner alike.
        let t_exit = if x_next(&self.x, &self.y, self.kx, self.ky) {
            let t = self.x.distance(self.kx);
            self.i += self.x.step();
            self.kx += 1;
            t
        } else {
            let t = self.y.distance(self.ky);
            self.j += self.y.step();
            self.ky += 1;
            t
        };
        // At a tie the two distances may differ in their last bits: never backwards.
        let t_exit = t_exit.max(t_enter);
        self.t = t_exit;
        Some(Crossing {
            i,
            j,
            t_enter,
            t_exit,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cells(gx: f64, gy: f64, angle: f64, t_end: f64) -> Vec<(i64, i64)> {
        Traversal::new(gx, gy, angle.cos(), angle.sin(), t_end)
            .map(|c| (c.i, c.j))
            .collect()
    }

    #[test]
    fn along_x_visits_consecutive_cells() {
        assert_eq!(
            cells(0.5, 0.5, 0.0, 3.2),
            vec![(0, 0), (1, 0), (2, 0), (3, 0)]
        );
        // An end exactly on a boundary belongs to the next cell.
        assert_eq!(cells(0.5, 0.5, 0.0, 1.5), vec![(0, 0), (1, 0), (2, 0)]);
        assert_eq!(
            cells(3.5, 0.5, std::f64::consts::PI, 2.0),
            vec![(3, 0), (2, 0), (1, 0)]
        );
    }

    #[test]
    fn crossings_are_contiguous_and_exact() {
        let mut prev_exit = 0.0;
        let ray = Traversal::new(0.3, 0.7, 0.6, 0.8, 10.0);
        for c in ray {
            assert_eq!(c.t_enter, prev_exit);
            assert!(c.t_exit >= c.t_enter);
            // The midpoint of the crossing lies in the reported cell.
            let t = 0.5 * (c.t_enter + c.t_exit);
            let (x, y) = (0.3 + 0.6 * t, 0.7 + 0.8 * t);
            if c.t_exit > c.t_enter {
                assert_eq!((x.floor() as i64, y.floor() as i64), (c.i, c.j));
            }
            prev_exit = c.t_exit;
        }
        assert!(prev_exit >= 10.0);
    }

    #[test]
    fn diagonal_through_corners() {
        let s = std::f64::consts::FRAC_1_SQRT_2;
        let got: Vec<_> = Traversal::new(0.5, 0.5, s, s, 2.0).collect();
        // Through the corner (1, 1): x step first, so (1, 0) is a zero-length crossing.
        assert_eq!((got[0].i, got[0].j), (0, 0));
        assert_eq!(
            (got[1].i, got[1].j, got[1].t_enter == got[1].t_exit),
            (1, 0, true)
        );
        assert_eq!((got[2].i, got[2].j), (1, 1));
    }
}
