//! Ray marching of [`super::Marching`] for batches of rays (a scan's beams, a chunk of
//! rays): the hot path of the beam model's fused scoring with an exact caster.
//!
//! Each step of a ray is either a jump or one cell of the exact (Amanatides-Woo) walk. A free
//! cell holds its safe radius r, whole cells: no blocked cell is within r of any point of it
//! (the distance transform less sqrt(2)). In a cell with r > 0 the ray jumps r cells on and the
//! walk restarts where it lands; in a cell with r = 0 (next to an obstacle) it walks one cell,
//! testing the cell it enters as `walk` does. On basement_hallways a ray of 80 cells takes about
//! 7 jumps and 5 walk steps instead of 80 steps.
//!
//! Why this shape: a step is a chain of dependent operations ending in a load, so one ray at a
//! time leaves the CPU waiting. Here the two kinds of step are both computed and one kept by a
//! mask (no branch but "this ray ended", taken once a ray), and many rays step in turn: `LANES`
//! scalar lanes, or, where the CPU has AVX-512, two groups of eight rays in vector registers with
//! gathered loads (chosen at run time; 2.5x the single-ray march on the 2-core Xeon). A lane whose
//! ray ends takes the next ray of the batch.
//!
//! The grid is read as one byte a cell, with a one-cell `OFF_MAP` border, so no step needs a
//! bounds check: a ray leaving the map steps onto the border first. The ranges equal the exact
//! walk's up to the rounding of the restarts (tested against `Exact` on random grids).

#[cfg(target_arch = "x86_64")]
use super::avx512::{wide_available, GROUPS, WIDE};
use super::directions::directions;
use super::lanes::{Bordered, Queue, BLOCKED};
use crate::raycast::{GridRay, Obstacles, Start};

impl Bordered {
    /// Walks every ray `(k, ray)` of `rays` (settled by [`Obstacles::start`]) and writes its
    /// range, as [`super::exact::Exact::cast_grid`] gives it in cells, times `scale` to `out[k]`.
    pub fn walk_all(
        &self,
        obs: &Obstacles,
        rays: &[(usize, GridRay)],
        scale: f64,
        out: &mut [f64],
    ) {
        let mut queue = Queue {
            obs,
            rays,
            scale,
            next: 0,
        };
        #[cfg(target_arch = "x86_64")]
        if rays.len() >= 2 * GROUPS * WIDE && wide_available() {
            // SAFETY: the CPU has the features the function enables (checked above).
            let live = unsafe { self.walk_wide(&mut queue, out) };
            return self.walk_scalar(&mut queue, live, out);
        }
        self.walk_scalar(&mut queue, Vec::new(), out);
    }
}

impl Bordered {
    /// Casts the rays `(x, y, theta)` = `ray(k)`, k < n, into `out` (metres), as
    /// [`super::RayCast::cast`] would one by one: settled by [`Obstacles::start`], then walked.
    pub fn cast_batch(
        &self,
        obs: &Obstacles,
        n: usize,
        ray: impl Fn(usize) -> (f64, f64, f64),
        out: &mut [f64],
    ) {
        // First every start cell's byte, rays in blocked cells settled: loads independent of
        // each other, which overlap where the trigonometry between them kept them apart, and
        // the lane's read of the same byte then hits the cache (1.4x on whole-map rays of
        // basement_hallways, 1.1x on rays from free cells, measured in one process).
        let mut open = Vec::with_capacity(n);
        for (k, value) in out.iter_mut().enumerate().take(n) {
            let (x, y, theta) = ray(k);
            let finite = x.is_finite() && y.is_finite() && theta.is_finite();
            let (gx, gy) = obs.spec().world_to_grid(x, y);
            match obs.spec().cell_at(gx, gy) {
                Some((i, j)) if finite && self.code(i, j) == BLOCKED => *value = 0.0,
                Some(_) if finite => open.push((k, gx, gy, theta)),
                _ => open.push((k, f64::NAN, f64::NAN, f64::NAN)),
            }
        }
        let thetas: Vec<f64> = open
            .iter()
            .map(|o| if o.1.is_nan() { 0.0 } else { o.3 })
            .collect();
        let mut dirs = vec![(0.0, 0.0); open.len()];
        directions(&thetas, &mut dirs);
        let mut walks = Vec::with_capacity(open.len());
        for ((k, gx, gy, _), (dx, dy)) in open.into_iter().zip(dirs) {
            let start = if gx.is_nan() {
                let (x, y, theta) = ray(k);
                obs.start(x, y, theta)
            } else {
                obs.start_unblocked(gx, gy, dx, dy)
            };
            match start {
                Start::Done(range) => out[k] = range,
                Start::Ray(r) => walks.push((k, r)),
            }
        }
        self.walk_all(obs, &walks, obs.spec().resolution, out);
    }

    /// [`super::RayCast::cast_many`] on the lanes.
    pub fn cast_many(&self, obs: &Obstacles, rays: &[f64], out: &mut [f64]) {
        let at = |k: usize| (rays[3 * k], rays[3 * k + 1], rays[3 * k + 2]);
        self.cast_batch(obs, out.len().min(rays.len() / 3), at, out);
    }

    /// [`super::RayCast::cast_scan`] on the lanes.
    pub fn cast_scan(
        &self,
        obs: &Obstacles,
        (x, y, theta): (f64, f64, f64),
        angles: &[f64],
        out: &mut [f64],
    ) {
        if !obs.blocked_scan(x, y, theta, angles, out) {
            self.cast_batch(obs, angles.len(), |k| (x, y, theta + angles[k]), out);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::distance::distance_transform;
    use crate::grid::{Grid, GridSpec};
    use crate::raycast::{OffMap, Unknown};
    use crate::testing::{cluttered, Uniform};

    /// `cast_many` answers every kind of ray as `Exact::cast` does one by one: free, blocked
    /// and off-map starts, non-finite coordinates and headings, under both border policies.
    #[test]
    fn batch_starts_agree_with_exact() {
        let mut random = Uniform::new(777);
        let grid = cluttered(
            GridSpec::new(50, 40, 0.1, -2.0, 1.0).unwrap(),
            0.08,
            &mut random,
        );
        let mut next = || random.next();
        let mut rays = Vec::new();
        for k in 0..4000 {
            let (mut x, y, mut theta) = (-2.5 + 6.0 * next(), 0.5 + 5.0 * next(), 7.0 * next());
            match k % 97 {
                0 => x = f64::NAN,
                1 => theta = f64::INFINITY,
                _ => {}
            }
            rays.extend([x, y, theta]);
        }
        for off_map in [OffMap::MaxRange, OffMap::Hit] {
            let obs = Obstacles::new(&grid, 2.0, Unknown::Free, off_map).unwrap();
            let marching = crate::raycast::marching::Marching::new(obs.clone());
            let exact = crate::raycast::exact::Exact::new(obs);
            let mut got = vec![0.0; rays.len() / 3];
            crate::raycast::RayCast::cast_many(&marching, &rays, &mut got);
            let (mut zeros, mut nans) = (0, 0);
            for (r, g) in rays.chunks_exact(3).zip(&got) {
                let want = crate::raycast::RayCast::cast(&exact, r[0], r[1], r[2]);
                assert!(
                    (want.is_nan() && g.is_nan()) || (want - g).abs() < 1e-9,
                    "ray {r:?}: {g} vs {want}"
                );
                zeros += usize::from(want == 0.0);
                nans += usize::from(want.is_nan());
            }
            assert!(zeros > 100 && nans >= 80, "{zeros} zeros, {nans} NaN");
        }
    }

    /// The scalar lanes and the AVX-512 groups (where the CPU has them) give the same ranges on
    /// a cluttered grid, for a batch long enough to fill, refill and park the groups.
    #[test]
    fn scalar_and_wide_walks_agree() {
        let (w, h) = (70, 50);
        let mut state = 12345u64;
        let codes: Vec<u8> = (0..w * h)
            .map(|_| {
                state = state
                    .wrapping_mul(6364136223846793005)
                    .wrapping_add(1442695040888963407);
                u8::from((state >> 33).is_multiple_of(40))
            })
            .collect();
        let grid = Grid::from_codes(GridSpec::new(w, h, 0.05, 0.0, 0.0).unwrap(), &codes).unwrap();
        let obs = Obstacles::new(&grid, 3.0, Unknown::Free, OffMap::MaxRange).unwrap();
        let distance = distance_transform(obs.blocked(), w, h);
        let bordered = Bordered::with_radii(&obs, |k| distance[k] - 1.5);
        let rays: Vec<(usize, GridRay)> = (0..500)
            .filter_map(|k| {
                let (x, y, theta) = (
                    0.1 + 0.006 * k as f64,
                    1.2 + 0.001 * k as f64,
                    0.37 * k as f64,
                );
                match obs.start(x, y, theta) {
                    Start::Ray(ray) => Some((k, ray)),
                    Start::Done(_) => None,
                }
            })
            .collect();
        assert!(rays.len() > 4 * GROUPS * WIDE);
        let (mut all, mut scalar) = (vec![f64::NAN; 500], vec![f64::NAN; 500]);
        bordered.walk_all(&obs, &rays, 1.0, &mut all);
        let mut queue = Queue {
            obs: &obs,
            rays: &rays,
            scale: 1.0,
            next: 0,
        };
        bordered.walk_scalar(&mut queue, Vec::new(), &mut scalar);
        for (k, _) in &rays {
            assert!(
                (all[*k] - scalar[*k]).abs() < 1e-9,
                "ray {k}: {} vs {}",
                all[*k],
                scalar[*k]
            );
            assert!(all[*k].is_finite(), "ray {k} unanswered");
        }
    }
}
