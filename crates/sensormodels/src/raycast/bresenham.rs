//! Cell-centre Bresenham ray casting, as nav2_amcl's `map_calc_range` does it, for parity with
//! AMCL.
//!
//! AMCL maps a world point to the cell `floor((x - origin_x) / resolution + 0.5)`: a half-cell
//! shift against map_server's cells (which span `[i, i + 1)`), kept here so that ranges match
//! AMCL's. The line runs from the start cell to the cell of the point at `max_range` and the range
//! is the distance between the centres of the start cell and of the first blocked cell. AMCL
//! stops at unknown and off-map cells; here those follow the [`super::Unknown`] and [`OffMap`]
//! options, so AMCL's behaviour is `unknown = Occupied, off_map = Hit`.

use super::{Obstacles, OffMap, RayCast};

/// nav2_amcl-style Bresenham ray casting.
#[derive(Debug, Clone)]
pub struct Bresenham {
    obstacles: Obstacles,
}

impl Bresenham {
    /// The caster for `obstacles`.
    pub fn new(obstacles: Obstacles) -> Self {
        Bresenham { obstacles }
    }

    /// Whether the walk stops at cell (i, j) (given in the walk's own axes).
    fn stops(&self, i: i64, j: i64, steep: bool, entered: &mut bool) -> Option<bool> {
        let (ci, cj) = if steep { (j, i) } else { (i, j) };
        if self.obstacles.contains(ci, cj) {
            *entered = true;
            return self.obstacles.is_blocked(ci, cj).then_some(true);
        }
        match self.obstacles.off_map() {
            OffMap::Hit => Some(true),
            // Leaving the map after having been on it: nothing more to hit.
            OffMap::MaxRange => (*entered).then_some(false),
        }
    }
}

impl RayCast for Bresenham {
    fn as_any(&self) -> &dyn std::any::Any {
        self
    }

    fn bytes(&self) -> usize {
        self.obstacles.bytes()
    }

    fn cast(&self, x: f64, y: f64, theta: f64) -> f64 {
        if !(x.is_finite() && y.is_finite() && theta.is_finite()) {
            return f64::NAN;
        }
        let spec = self.obstacles.spec();
        let max_range = self.obstacles.max_range();
        let cell = |wx: f64, wy: f64| {
            let (gx, gy) = spec.world_to_grid(wx, wy);
            ((gx + 0.5).floor() as i64, (gy + 0.5).floor() as i64)
        };
        let (mut x0, mut y0) = cell(x, y);
        let (mut x1, mut y1) = cell(x + max_range * theta.cos(), y + max_range * theta.sin());
        let steep = (y1 - y0).abs() > (x1 - x0).abs();
        if steep {
            std::mem::swap(&mut x0, &mut y0);
            std::mem::swap(&mut x1, &mut y1);
        }
        let (delta_x, delta_y) = ((x1 - x0).abs(), (y1 - y0).abs());
        let (x_step, y_step) = (if x0 < x1 { 1 } else { -1 }, if y0 < y1 { 1 } else { -1 });
        let range = |cx: i64, cy: i64| {
            (((cx - x0).pow(2) + (cy - y0).pow(2)) as f64).sqrt() * spec.resolution
        };
        let (mut cx, mut cy, mut error) = (x0, y0, 0i64);
        let mut entered = false;
        loop {
            match self.stops(cx, cy, steep, &mut entered) {
                Some(true) => return range(cx, cy).min(max_range),
                Some(false) => return max_range,
                None => {}
            }
            // AMCL walks one cell past the end cell. Saturating: a ray from 1e300 m has its
            // cells at the i64 limit (found by fuzzing: the sum overflowed).
            if cx == x1.saturating_add(x_step) {
                return max_range;
            }
            cx = cx.saturating_add(x_step);
            error += delta_y;
            if 2 * error >= delta_x {
                cy = cy.saturating_add(y_step);
                error -= delta_x;
            }
        }
    }
}
