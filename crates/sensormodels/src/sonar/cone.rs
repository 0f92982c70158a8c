//! The sonar cone (lecture "Ultrasound Sensors": "emit an ultrasound signal, wait until they
//! receive the echo"; "Typical Ultrasound Scan"): a transducer hears the nearest echoing
//! obstacle anywhere inside its opening angle, not only on its axis.
//!
//! [`Cone::cast`] is exact on the grid: it is the smallest distance from the transducer to any
//! blocked cell's square clipped to the swept sector (the wedge of the opening angle, out to
//! `max_range`), found by searching sectors of doubling radius cell by cell. With every cell
//! echoing this is the limit of a dense fan of exact rays, which the tests check it against.
//!
//! Specular reflection ([`Specular`]): smooth walls reflect ultrasound like a mirror, so a
//! surface echoes back to the transducer only if the sound meets it within a critical angle of
//! its normal ([PR] 6.3.1's "specular reflection"; Leonard & Durrant-Whyte 1992). A cell is
//! heard if its nearest point in the sector is in line of sight (an exact ray reaches it) and
//! the incidence there is within the critical angle. The normal is the gradient (Sobel) of the
//! map's distance transform at the free cell the sound arrives from, so that each side of a
//! thin wall has its own normal; where that gradient vanishes, or the cell is off the map, the
//! surface is taken as diffuse (corners and poles echo from every side). When nothing echoes,
//! the ping is lost (a max reading) or, with [`Beyond::Bounce`], comes back after one mirror
//! bounce of the axis off the first surface it meets, reading the whole path d1 + d2 (a long
//! reading), if the second surface echoes and the path is within `max_range`.
//!
//! Not cast: a transducer off the map reads `max_range` (`OffMap::MaxRange`) or 0
//! (`OffMap::Hit`), as rays that start there; one in a blocked cell reads 0.

use crate::distance::distance_transform;
use crate::error::{Error, Result};
use crate::raycast::exact::walk;
use crate::raycast::{Obstacles, OffMap, RayCast};

use super::sector::Wedge;

/// What happens to a ping whose sector holds no echoing surface.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Beyond {
    /// The ping is lost: the reading is `max_range`.
    Lost,
    /// The axis bounces once off the first surface it meets: the reading is d1 + d2.
    Bounce,
}

/// Specular echoes: a surface echoes only within `critical` radians of its normal.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Specular {
    /// The largest incidence angle (radians, in (0, pi/2]) at which a surface echoes.
    pub critical: f64,
    /// What a ping with no echoing surface reads.
    pub beyond: Beyond,
}

/// The exact sonar cone on an [`Obstacles`] view.
#[derive(Debug, Clone)]
pub struct Cone {
    obstacles: Obstacles,
    half: f64,
    specular: Option<Specular>,
    /// Distance transform of the blocked cells (cells): the search's lower bound and the
    /// surface normals.
    distance: Vec<f32>,
    /// Per cell, the unit Sobel gradient of `distance` (NaN where blocked or flat): the specular
    /// rule, the bounce and [`Cone::surface`] read it.
    normals: Vec<[f32; 2]>,
    /// Per row j (from -1, the border), the columns of the blocked cells that touch a
    /// non-blocked one, ascending: the nearest blocked point of a sector seen from a free cell
    /// lies on one of them, so the search visits only these (a map's walls, not its area).
    surface: Vec<Vec<i32>>,
}

/// The outward surface normal seen from each free cell: the unit Sobel gradient of the
/// distance transform there (off the map the cell's own value stands in), NaN where the cell
/// is blocked or the gradient vanishes (diffuse).
fn sobel_normals(obs: &Obstacles, distance: &[f32]) -> Vec<[f32; 2]> {
    let spec = obs.spec();
    let (w, h) = (spec.width as i64, spec.height as i64);
    let mut out = vec![[f32::NAN; 2]; spec.len()];
    for j in 0..h {
        for i in 0..w {
            let k = spec.index(i as usize, j as usize);
            if obs.blocked()[k] {
                continue;
            }
            let at = |di: i64, dj: i64| {
                let (a, b) = (i + di, j + dj);
                let (a, b) = if spec.contains(a, b) { (a, b) } else { (i, j) };
                f64::from(distance[spec.index(a as usize, b as usize)])
            };
            let gx =
                at(1, -1) + 2.0 * at(1, 0) + at(1, 1) - at(-1, -1) - 2.0 * at(-1, 0) - at(-1, 1);
            let gy =
                at(-1, 1) + 2.0 * at(0, 1) + at(1, 1) - at(-1, -1) - 2.0 * at(0, -1) - at(1, -1);
            let norm = gx.hypot(gy);
            if norm > 1e-6 && norm.is_finite() {
                out[k] = [(gx / norm) as f32, (gy / norm) as f32];
            }
        }
    }
    out
}

/// The rows of [`Cone::surface`]: blocked cells with a non-blocked 4-neighbour, and with the
/// border a wall, the ring of cells just off the map.
fn surface_cells(obs: &Obstacles) -> Vec<Vec<i32>> {
    let spec = obs.spec();
    let (w, h) = (spec.width as i64, spec.height as i64);
    let hit = obs.off_map() == OffMap::Hit;
    (-1..=h)
        .map(|j| {
            if j < 0 || j >= h {
                return if hit {
                    (-1..=w as i32).collect()
                } else {
                    Vec::new()
                };
            }
            let mut row: Vec<i32> = (0..w)
                .filter(|&i| {
                    obs.is_blocked(i, j)
                        && [(1, 0), (-1, 0), (0, 1), (0, -1)]
                            .iter()
                            .any(|(di, dj)| !obs.is_blocked(i + di, j + dj))
                })
                .map(|i| i as i32)
                .collect();
            if hit {
                row.insert(0, -1);
                row.push(w as i32);
            }
            row
        })
        .collect()
}

/// Checks an opening angle in radians: in (0, 2 pi).
pub fn check_opening(opening: f64) -> Result<()> {
    if opening.is_finite() && opening > 0.0 && opening < std::f64::consts::TAU {
        Ok(())
    } else {
        Err(Error::invalid(
            "opening",
            format!(
                "{:.6} deg; expected an opening angle in (0, 360) deg",
                opening.to_degrees()
            ),
        ))
    }
}

impl Cone {
    /// The cone of full opening angle `opening` (radians, in (0, 2 pi)) on `obstacles`.
    pub fn new(obstacles: Obstacles, opening: f64, specular: Option<Specular>) -> Result<Self> {
        check_opening(opening)?;
        if let Some(s) = specular {
            if !(s.critical > 0.0 && s.critical <= std::f64::consts::FRAC_PI_2) {
                return Err(Error::invalid(
                    "critical_angle",
                    format!(
                        "{:.6} deg; expected an angle in (0, 90] deg",
                        s.critical.to_degrees()
                    ),
                ));
            }
        }
        let spec = *obstacles.spec();
        let distance = distance_transform(obstacles.blocked(), spec.width, spec.height);
        let surface = surface_cells(&obstacles);
        let normals = sobel_normals(&obstacles, &distance);
        Ok(Cone {
            normals,
            surface,
            obstacles,
            half: opening / 2.0,
            specular,
            distance,
        })
    }

    /// The grid view the cone reads.
    pub fn obstacles(&self) -> &Obstacles {
        &self.obstacles
    }

    /// Full opening angle, radians.
    pub fn opening(&self) -> f64 {
        2.0 * self.half
    }

    /// The specular rule, if any.
    pub fn specular(&self) -> Option<Specular> {
        self.specular
    }

    /// Range in cells from grid position (gx, gy), axis `theta`, and the echoing point
    /// relative to (gx, gy), or None where nothing echoes.
    fn nearest(&self, gx: f64, gy: f64, theta: f64, max_t: f64) -> Option<(f64, f64, f64)> {
        let wedges = self.wedges(theta);
        let cell = self.obstacles.spec().cell_at(gx, gy);
        let below = cell.map_or(0.0, |(i, j)| {
            f64::from(self.distance[self.obstacles.spec().index(i, j)])
        });
        // No blocked cell is nearer than the centres' distance less two half-diagonals.
        let mut r = (below - std::f64::consts::SQRT_2).max(2.0).min(max_t);
        loop {
            let best = wedges
                .iter()
                .filter_map(|w| self.search(gx, gy, w, r))
                .min_by(|a, b| a.0.total_cmp(&b.0));
            if best.is_some() {
                return best;
            }
            if r >= max_t {
                return None;
            }
            r = (2.0 * r).min(max_t);
        }
    }

    /// The sector as wedges narrower than pi (two halves when it is pi or wider).
    fn wedges(&self, theta: f64) -> Vec<Wedge> {
        if self.half < std::f64::consts::FRAC_PI_2 {
            vec![Wedge::new(theta - self.half, theta + self.half)]
        } else {
            vec![
                Wedge::new(theta - self.half, theta),
                Wedge::new(theta, theta + self.half),
            ]
        }
    }

    /// The smallest distance (cells) within `r` of an echoing, visible blocked cell in wedge
    /// `w` from (gx, gy), and its nearest point relative to (gx, gy).
    fn search(&self, gx: f64, gy: f64, w: &Wedge, r: f64) -> Option<(f64, f64, f64)> {
        let (x0, y0, x1, y1) = w.bounds(r);
        let rows = self.surface.len() as i64; // rows -1 ..= height
        let (j0, j1) = ((gy + y0).floor() as i64, (gy + y1).floor() as i64);
        let (i0, i1) = ((gx + x0).floor() as i32, (gx + x1).floor() as i32);
        let plain = self.specular.is_none();
        let mut best = r;
        let mut found = None;
        let mut candidates = Vec::new();
        for j in j0.max(-1)..=j1.min(rows - 2) {
            let row = &self.surface[(j + 1) as usize];
            let start = row.partition_point(|&i| i < i0);
            for &i in row[start..].iter().take_while(|&&i| i <= i1) {
                let (cx, cy) = (f64::from(i) - gx, j as f64 - gy);
                // The square's centre is within a half-diagonal of each of its points.
                if (cx + 0.5).hypot(cy + 0.5) - std::f64::consts::FRAC_1_SQRT_2 > best {
                    continue;
                }
                match w.nearest(cx, cy) {
                    Some((d, px, py)) if d <= best && plain => {
                        best = d;
                        found = Some((d, px, py));
                    }
                    Some(hit) if hit.0 <= r && !plain => candidates.push(hit),
                    _ => {}
                }
            }
        }
        if plain {
            return found;
        }
        // Nearest first, so that only the few nearest walk their line of sight.
        candidates.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
        candidates
            .into_iter()
            .find(|&(d, px, py)| self.heard(gx, gy, px, py, d))
    }

    /// Whether the blocked point (gx + px, gy + py) at distance d echoes back to (gx, gy).
    fn heard(&self, gx: f64, gy: f64, px: f64, py: f64, d: f64) -> bool {
        let Some(s) = self.specular else {
            return true;
        };
        if d <= 0.0 {
            return true;
        }
        let (ux, uy) = (px / d, py / d);
        // The normal first: it is a few lookups, the line of sight a walk of d cells.
        if !self.echoes(gx + px, gy + py, (ux, uy), d, s.critical) {
            return false;
        }
        let end = d * (1.0 - 1e-9) - 1e-9;
        // Nothing nearer may stand in the line of sight.
        end <= 0.0 || walk(&self.obstacles, gx, gy, ux, uy, end).is_none()
    }

    /// Whether sound arriving along unit `u` at surface point (x, y), `d` cells from its
    /// source, is reflected back along `-u`.
    fn echoes(&self, x: f64, y: f64, u: (f64, f64), d: f64, critical: f64) -> bool {
        let back = d.min(0.5);
        match self.normal(x - back * u.0, y - back * u.1) {
            None => true,
            Some((nx, ny)) => -(nx * u.0 + ny * u.1) >= critical.cos() - 1e-12,
        }
    }

    /// The outward surface normal seen from the free cell holding grid point (x, y): the unit
    /// Sobel gradient of the distance transform there, or None (diffuse).
    fn normal(&self, x: f64, y: f64) -> Option<(f64, f64)> {
        let spec = self.obstacles.spec();
        let (i, j) = spec.cell_at(x, y)?;
        let [nx, ny] = self.normals.get(spec.index(i, j))?;
        nx.is_finite().then_some((f64::from(*nx), f64::from(*ny)))
    }

    /// The first surface on the axis from world (x, y) along `theta`: its distance (metres),
    /// the world point, and its outward normal seen from the transducer (NaN where it has
    /// none); None when the axis meets nothing within range or starts off the map.
    pub fn surface(&self, x: f64, y: f64, theta: f64) -> Option<[f64; 5]> {
        let spec = self.obstacles.spec();
        let (gx, gy) = spec.world_to_grid(x, y);
        spec.cell_at(gx, gy)?;
        let u = (theta.cos(), theta.sin());
        let max_t = self.obstacles.max_range() / spec.resolution;
        let d = walk(&self.obstacles, gx, gy, u.0, u.1, max_t)?;
        let back = d.min(0.5);
        let (nx, ny) = self
            .normal(gx + (d - back) * u.0, gy + (d - back) * u.1)
            .unwrap_or((f64::NAN, f64::NAN));
        let res = spec.resolution;
        Some([d * res, x + d * u.0 * res, y + d * u.1 * res, nx, ny])
    }

    /// The reading (cells) of a ping with no echoing surface, by the specular rule.
    fn beyond(&self, gx: f64, gy: f64, theta: f64, max_t: f64) -> f64 {
        match self.specular {
            Some(s) if s.beyond == Beyond::Bounce => self
                .bounce(gx, gy, theta, max_t, s.critical)
                .unwrap_or(max_t),
            _ => max_t,
        }
    }

    /// One mirror bounce of the axis: d1 to the first surface, d2 from there to the next,
    /// if that one echoes and d1 + d2 is within range.
    fn bounce(&self, gx: f64, gy: f64, theta: f64, max_t: f64, critical: f64) -> Option<f64> {
        let u = (theta.cos(), theta.sin());
        let d1 = walk(&self.obstacles, gx, gy, u.0, u.1, max_t)?;
        let back = d1.min(0.5);
        let (nx, ny) = self.normal(gx + (d1 - back) * u.0, gy + (d1 - back) * u.1)?;
        let dot = u.0 * nx + u.1 * ny;
        let v = (u.0 - 2.0 * dot * nx, u.1 - 2.0 * dot * ny);
        let eps = 1e-6;
        let (sx, sy) = (gx + (d1 - eps) * u.0, gy + (d1 - eps) * u.1);
        let d2 = walk(&self.obstacles, sx, sy, v.0, v.1, max_t - d1)?;
        let total = d1 + d2;
        (d2 > 0.5 && total <= max_t && self.echoes(sx + d2 * v.0, sy + d2 * v.1, v, d2, critical))
            .then_some(total)
    }
}

impl RayCast for Cone {
    fn as_any(&self) -> &dyn std::any::Any {
        self
    }

    fn bytes(&self) -> usize {
        let surface: usize = self.surface.iter().map(|r| r.len() * 4).sum();
        self.obstacles.bytes() + self.distance.len() * 4 + self.normals.len() * 8 + surface
    }

    /// The cone's range (metres) from (x, y) with axis `theta`.
    fn cast(&self, x: f64, y: f64, theta: f64) -> f64 {
        self.echo(x, y, theta).0
    }
}

impl Cone {
    /// The range (metres) and the world point (x, y) the echo comes from; the point is NaN
    /// for a max reading, a bounce, or a transducer in a wall or off the map.
    pub fn echo(&self, x: f64, y: f64, theta: f64) -> (f64, f64, f64) {
        let nan = f64::NAN;
        if !(x.is_finite() && y.is_finite() && theta.is_finite()) {
            return (nan, nan, nan);
        }
        let spec = self.obstacles.spec();
        let (gx, gy) = spec.world_to_grid(x, y);
        let max_t = self.obstacles.max_range() / spec.resolution;
        if spec.cell_at(gx, gy).is_none() {
            let r = match self.obstacles.off_map() {
                OffMap::Hit => 0.0,
                OffMap::MaxRange => self.obstacles.max_range(),
            };
            return (r, nan, nan);
        }
        if self.obstacles.starts_blocked(gx, gy) {
            return (0.0, nan, nan);
        }
        let res = spec.resolution;
        match self.nearest(gx, gy, theta, max_t) {
            Some((t, px, py)) => (t.min(max_t) * res, x + px * res, y + py * res),
            None => (self.beyond(gx, gy, theta, max_t).min(max_t) * res, nan, nan),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grid::{Grid, GridSpec};
    use crate::raycast::Unknown;

    /// A 10 m x 10 m room of 0.05 m cells with a wall along y = `wall` metres.
    fn wall_world(wall: f64) -> Obstacles {
        let n = 200;
        let spec = GridSpec::new(n, n, 0.05, 0.0, 0.0).unwrap();
        let row = (wall / 0.05) as usize;
        let codes: Vec<u8> = (0..n * n).map(|k| u8::from(k / n == row)).collect();
        let grid = Grid::from_codes(spec, &codes).unwrap();
        Obstacles::new(&grid, 8.0, Unknown::Occupied, OffMap::MaxRange).unwrap()
    }

    /// The brute force: every blocked cell of the map clipped to the sector.
    fn brute(cone: &Cone, x: f64, y: f64, theta: f64) -> f64 {
        let spec = *cone.obstacles.spec();
        let (gx, gy) = spec.world_to_grid(x, y);
        let max_t = cone.obstacles.max_range() / spec.resolution;
        let mut best = max_t;
        for w in cone.wedges(theta) {
            for j in 0..spec.height as i64 {
                for i in 0..spec.width as i64 {
                    if cone.obstacles.is_blocked(i, j) {
                        if let Some((d, ..)) = w.nearest(i as f64 - gx, j as f64 - gy) {
                            best = best.min(d);
                        }
                    }
                }
            }
        }
        best * spec.resolution
    }

    #[test]
    fn facing_a_wall_reads_the_perpendicular_distance() {
        // Wall cells span y in [5.0, 5.05); from (5, 4) facing +y the nearest point is 1 m off.
        let cone = Cone::new(wall_world(5.0), 15f64.to_radians(), None).unwrap();
        assert!((cone.cast(5.0, 4.0, std::f64::consts::FRAC_PI_2) - 1.0).abs() < 1e-9);
        // Tilted by 20 deg the nearest point is at the cone's edge, 12.5 deg off the normal.
        let tilt = (90.0f64 - 20.0).to_radians();
        let want = 1.0 / (12.5f64.to_radians()).cos();
        assert!((cone.cast(5.0, 4.0, tilt) - want).abs() < 1e-9);
        // Facing away, nothing within 8 m but the map's end: max range.
        assert_eq!(cone.cast(5.0, 4.0, -std::f64::consts::FRAC_PI_2), 8.0);
    }

    #[test]
    fn the_banded_search_equals_brute_force() {
        let n = 60;
        let spec = GridSpec::new(n, n, 0.1, -1.0, 0.5).unwrap();
        let mut state = 12345u64;
        let mut next = || {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 33) as f64 / (1u64 << 31) as f64
        };
        let codes: Vec<u8> = (0..n * n).map(|_| u8::from(next() < 0.04)).collect();
        let grid = Grid::from_codes(spec, &codes).unwrap();
        let obs = Obstacles::new(&grid, 4.0, Unknown::Occupied, OffMap::MaxRange).unwrap();
        for opening in [5.0f64, 15.0, 60.0, 200.0] {
            let cone = Cone::new(obs.clone(), opening.to_radians(), None).unwrap();
            for _ in 0..200 {
                let (x, y, th) = (-1.0 + 6.0 * next(), 0.5 + 6.0 * next(), 7.0 * next() - 3.5);
                let got = cone.cast(x, y, th);
                if got == 0.0 {
                    continue; // a blocked start
                }
                assert!((got - brute(&cone, x, y, th)).abs() < 1e-12, "{x} {y} {th}");
            }
        }
    }

    #[test]
    fn specular_walls_echo_only_within_the_critical_angle() {
        let lost = Specular {
            critical: 30f64.to_radians(),
            beyond: Beyond::Lost,
        };
        let cone = Cone::new(wall_world(5.0), 15f64.to_radians(), Some(lost)).unwrap();
        let up = std::f64::consts::FRAC_PI_2;
        assert!((cone.cast(5.0, 4.0, up) - 1.0).abs() < 1e-9);
        // 20 deg tilt: the edge of the cone meets the wall at 12.5 deg: heard.
        let want = 1.0 / (12.5f64.to_radians()).cos();
        assert!((cone.cast(5.0, 4.0, up - 20f64.to_radians()) - want).abs() < 1e-9);
        // 45 deg tilt: every point in the cone is met at 37.5 deg or more: lost.
        assert_eq!(cone.cast(5.0, 4.0, up - 45f64.to_radians()), 8.0);
        // Without the specular rule the same ping hears the cone's edge.
        let plain = Cone::new(wall_world(5.0), 15f64.to_radians(), None).unwrap();
        let edge = 1.0 / (37.5f64.to_radians()).cos();
        assert!((plain.cast(5.0, 4.0, up - 45f64.to_radians()) - edge).abs() < 1e-9);
    }

    #[test]
    fn a_bounce_reads_the_mirror_path() {
        // A corridor: walls at y = 5 and along x = 8 (the second surface, met head on).
        let n = 200;
        let spec = GridSpec::new(n, n, 0.05, 0.0, 0.0).unwrap();
        let codes: Vec<u8> = (0..n * n)
            .map(|k| u8::from(k / n == 100 || k % n == 160))
            .collect();
        let grid = Grid::from_codes(spec, &codes).unwrap();
        let obs = Obstacles::new(&grid, 9.5, Unknown::Occupied, OffMap::MaxRange).unwrap();
        let bounce = Specular {
            critical: 20f64.to_radians(),
            beyond: Beyond::Bounce,
        };
        let cone = Cone::new(obs, 10f64.to_radians(), Some(bounce)).unwrap();
        // From (2, 4) at 30 deg: the sector meets y = 5 at 55-65 deg (no echo) and x = 8 is
        // behind it. The axis meets y = 5 after 2 m, mirrors to -30 deg and meets x = 8 at
        // 30 deg from its normal, beyond the critical 20 deg: the ping is lost.
        assert_eq!(cone.cast(2.0, 4.0, 30f64.to_radians()), 9.5);
        // At 15 deg the mirror ray meets x = 8 at 15 deg: heard, after the path d1 + d2.
        let theta = 15f64.to_radians();
        let d1 = 1.0 / theta.sin();
        let hit_x = 2.0 + d1 * theta.cos();
        let d2 = (8.0 - hit_x) / theta.cos();
        assert!(d1 + d2 < 9.5);
        assert!(
            (cone.cast(2.0, 4.0, theta) - (d1 + d2)).abs() < 0.05,
            "{}",
            d1 + d2
        );
    }

    #[test]
    fn bad_openings_are_named() {
        for bad in [0.0, -0.1, std::f64::consts::TAU, f64::NAN] {
            let err = Cone::new(wall_world(5.0), bad, None).unwrap_err();
            assert!(err.to_string().contains("opening"), "{err}");
        }
    }
}
