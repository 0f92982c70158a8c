//! The reference ray caster: exact grid traversal (Amanatides & Woo 1987). The range is the
//! distance along the ray to the boundary of the first blocked cell it enters, exact to the
//! floating-point rounding of the traversal.

use super::{GridRay, Obstacles, RayCast, Start};

/// Distance to the first cell boundary along one axis, the distance between boundaries, and
/// the step of the cell index.
fn axis(pos: f64, cell: i64, dir: f64) -> (i64, f64, f64) {
    if dir > 0.0 {
        (1, (cell as f64 + 1.0 - pos) / dir, 1.0 / dir)
    } else if dir < 0.0 {
        (-1, (pos - cell as f64) / -dir, -1.0 / dir)
    } else {
        (0, f64::INFINITY, f64::INFINITY)
    }
}

/// The Amanatides-Woo walk from grid position (sx, sy), which must lie on the map (up to
/// rounding at its edge), along unit (dx, dy) for at most `end` cells: the distance at which the
/// ray enters its first blocked cell, or None. The same walk as
/// [`super::traversal::Traversal`] (x step first at a corner), specialised to carry a flat
/// cell index: this loop is the hot path of `exact`, `marching` and the `lut` build.
pub fn walk(obs: &Obstacles, sx: f64, sy: f64, dx: f64, dy: f64, end: f64) -> Option<f64> {
    let spec = obs.spec();
    let (w, h) = (spec.width as i64, spec.height as i64);
    let (mut i, mut j) = (
        (sx.floor() as i64).clamp(0, w - 1),
        (sy.floor() as i64).clamp(0, h - 1),
    );
    let (step_i, mut t_max_x, t_delta_x) = axis(sx, i, dx);
    let (step_j, mut t_max_y, t_delta_y) = axis(sy, j, dy);
    let blocked = obs.blocked();
    let mut index = (j * w + i) as usize;
    let step_row = step_j * w;
    let mut t = 0.0;
    loop {
        if blocked[index] {
            return Some(t);
        }
        // A branch-free (mask arithmetic) step was measured slower: it puts the float compare,
        // multiply and add on one dependency chain, where the predicted branch speculates.
        if t_max_x <= t_max_y {
            t = t_max_x;
            i += step_i;
            if i < 0 || i >= w {
                return None;
            }
            index = (index as i64 + step_i) as usize;
            t_max_x += t_delta_x;
        } else {
            t = t_max_y;
            j += step_j;
            if j < 0 || j >= h {
                return None;
            }
            index = (index as i64 + step_row) as usize;
            t_max_y += t_delta_y;
        }
        if t > end {
            return None;
        }
    }
}

/// Amanatides-Woo ray casting on an [`Obstacles`] view.
#[derive(Debug, Clone)]
pub struct Exact {
    obstacles: Obstacles,
}

impl Exact {
    /// The caster for `obstacles`.
    pub fn new(obstacles: Obstacles) -> Self {
        Exact { obstacles }
    }

    /// The grid view this caster reads.
    pub fn obstacles(&self) -> &Obstacles {
        &self.obstacles
    }

    /// Range in cells of a ray settled by [`Obstacles::start`].
    pub fn cast_grid(&self, ray: &GridRay) -> f64 {
        if ray.t_in >= ray.max_t {
            return ray.max_t;
        }
        let (sx, sy) = (ray.gx + ray.t_in * ray.dx, ray.gy + ray.t_in * ray.dy);
        let end = ray.t_out.min(ray.max_t) - ray.t_in;
        match walk(&self.obstacles, sx, sy, ray.dx, ray.dy, end) {
            Some(t) => (ray.t_in + t).min(ray.max_t),
            None => self.obstacles.miss(ray),
        }
    }
}

impl RayCast for Exact {
    fn as_any(&self) -> &dyn std::any::Any {
        self
    }

    fn standard_start(&self) -> Option<&Obstacles> {
        Some(&self.obstacles)
    }

    fn bytes(&self) -> usize {
        self.obstacles.bytes()
    }

    fn cast(&self, x: f64, y: f64, theta: f64) -> f64 {
        match self.obstacles.start(x, y, theta) {
            Start::Done(range) => range,
            Start::Ray(ray) => self.cast_grid(&ray) * self.obstacles.spec().resolution,
        }
    }
}
