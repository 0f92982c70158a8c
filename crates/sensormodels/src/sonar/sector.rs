//! The geometry of a sonar's swept sector on the grid: a wedge of bearings from the
//! transducer, its bounding box at a radius, and the nearest point of a grid cell's square
//! clipped to it (Sutherland-Hodgman against the wedge's two half-planes, then the nearest
//! point of the convex polygon). Coordinates are grid units relative to the transducer.

/// One wedge of the sector, bearings `[lo, hi]` (radians) with `hi - lo < pi`.
#[derive(Debug, Clone, Copy)]
pub struct Wedge {
    lo: f64,
    hi: f64,
    u_lo: (f64, f64),
    u_hi: (f64, f64),
}

impl Wedge {
    /// The wedge of bearings `[lo, hi]`, `hi - lo < pi`.
    pub fn new(lo: f64, hi: f64) -> Self {
        Wedge {
            lo,
            hi,
            u_lo: (lo.cos(), lo.sin()),
            u_hi: (hi.cos(), hi.sin()),
        }
    }

    /// Whether bearing `a` lies in the wedge.
    fn holds(&self, a: f64) -> bool {
        let d = (a - self.lo).rem_euclid(std::f64::consts::TAU);
        d <= self.hi - self.lo
    }

    /// Bounding box (min x, min y, max x, max y) of the wedge cut at radius `r`.
    pub fn bounds(&self, r: f64) -> (f64, f64, f64, f64) {
        let mut b = (0.0f64, 0.0f64, 0.0f64, 0.0f64);
        let mut add = |x: f64, y: f64| {
            b = (b.0.min(x), b.1.min(y), b.2.max(x), b.3.max(y));
        };
        add(r * self.u_lo.0, r * self.u_lo.1);
        add(r * self.u_hi.0, r * self.u_hi.1);
        for (k, (x, y)) in [(1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0)]
            .into_iter()
            .enumerate()
        {
            if self.holds(k as f64 * std::f64::consts::FRAC_PI_2) {
                add(r * x, r * y);
            }
        }
        b
    }

    /// The nearest point to the origin of the square `[x0, x0 + 1] x [y0, y0 + 1]` clipped to
    /// the wedge, with its distance, or None if they do not meet.
    pub fn nearest(&self, x0: f64, y0: f64) -> Option<(f64, f64, f64)> {
        let mut poly = Polygon::square(x0, y0);
        // Left of the low edge (cross(u_lo, p) >= 0), right of the high edge.
        poly = poly.clip(|p| cross(self.u_lo, p));
        poly = poly.clip(|p| -cross(self.u_hi, p));
        poly.nearest_to_origin()
    }
}

fn cross(u: (f64, f64), p: (f64, f64)) -> f64 {
    u.0 * p.1 - u.1 * p.0
}

/// A convex polygon of at most 8 vertices (a square clipped by two half-planes has at most 6).
#[derive(Debug, Clone, Copy)]
struct Polygon {
    v: [(f64, f64); 8],
    n: usize,
}

impl Polygon {
    fn square(x0: f64, y0: f64) -> Self {
        let mut v = [(0.0, 0.0); 8];
        v[..4].copy_from_slice(&[
            (x0, y0),
            (x0 + 1.0, y0),
            (x0 + 1.0, y0 + 1.0),
            (x0, y0 + 1.0),
        ]);
        Polygon { v, n: 4 }
    }

    /// Sutherland-Hodgman: the part where `side(p) >= 0`.
    fn clip(&self, side: impl Fn((f64, f64)) -> f64) -> Polygon {
        let mut out = Polygon {
            v: [(0.0, 0.0); 8],
            n: 0,
        };
        for k in 0..self.n {
            let (a, b) = (self.v[k], self.v[(k + 1) % self.n]);
            let (sa, sb) = (side(a), side(b));
            if sa >= 0.0 {
                out.push(a);
            }
            if (sa >= 0.0) != (sb >= 0.0) {
                let t = sa / (sa - sb);
                out.push((a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1)));
            }
        }
        out
    }

    fn push(&mut self, p: (f64, f64)) {
        if self.n < self.v.len() {
            self.v[self.n] = p;
            self.n += 1;
        }
    }

    /// The polygon's nearest point to the origin and its distance (0 inside).
    fn nearest_to_origin(&self) -> Option<(f64, f64, f64)> {
        if self.n == 0 {
            return None;
        }
        let mut best = (f64::INFINITY, 0.0, 0.0);
        let mut inside = self.n >= 3;
        for k in 0..self.n {
            let (a, b) = (self.v[k], self.v[(k + 1) % self.n]);
            let (ex, ey) = (b.0 - a.0, b.1 - a.1);
            let len2 = ex * ex + ey * ey;
            let t = if len2 > 0.0 {
                (-(a.0 * ex + a.1 * ey) / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let (px, py) = (a.0 + t * ex, a.1 + t * ey);
            let d = px.hypot(py);
            if d < best.0 {
                best = (d, px, py);
            }
            inside &= cross((ex, ey), (-a.0, -a.1)) >= 0.0;
        }
        Some(if inside { (0.0, 0.0, 0.0) } else { best })
    }
}
