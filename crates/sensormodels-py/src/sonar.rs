//! Glue of the sonar: the exact cone (or its table) on one grid, ring ranges, ring scoring.

use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2,
    PyReadwriteArray2, PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use sensormodels::models::beam::Density;
use sensormodels::raycast::{Obstacles, RayCast};
use sensormodels::sonar::{self, cone, inverse, table};

use crate::beam::{BeamTable, Params};
use crate::errors::run_long;
use crate::grid::Grid;
use crate::options;

/// A cone's cast (or inverse update) counted as this many items of work (rays, cells) for
/// [`run_long`]: it visits the cells of its wedge, tens to hundreds at common openings.
const CONE_COST: usize = 100;

/// The sonar cone on one grid, exact or as a table; see `sensormodels.SonarCone`.
#[pyclass(frozen, module = "sensormodels._core")]
pub struct Cone {
    exact: cone::Cone,
    table: Option<table::ConeTable>,
}

impl Cone {
    /// An (M, `width`) array of `f`'s records of the exact cone for M rays.
    fn per_ray<'py>(
        &self,
        py: Python<'py>,
        rays: PyReadonlyArray2<'py, f64>,
        width: usize,
        f: fn(&cone::Cone, &[f64], &mut [f64]) -> sensormodels::Result<()>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let (m, r) = (rays.shape()[0], rays.as_slice()?);
        let cone = &self.exact;
        let out = run_long(py, m.saturating_mul(CONE_COST), || {
            let mut out = vec![0.0; width * m];
            f(cone, r, &mut out)?;
            Ok(out)
        })?;
        out.into_pyarray(py).reshape([m, width])
    }

    /// The caster scoring reads: the table where there is one.
    fn caster(&self) -> &dyn RayCast {
        match &self.table {
            Some(t) => t,
            None => &self.exact,
        }
    }
}

#[pymethods]
impl Cone {
    #[new]
    #[pyo3(signature = (grid, max_range, opening, unknown, off_map, critical=None, beyond="lost", theta_bins=0, memory_limit=1<<30))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        grid: PyRef<'_, Grid>,
        max_range: f64,
        opening: f64,
        unknown: &str,
        off_map: &str,
        critical: Option<f64>,
        beyond: &str,
        theta_bins: usize,
        memory_limit: u64,
    ) -> PyResult<Self> {
        let grid = &grid.inner;
        let work = grid
            .spec()
            .len()
            .saturating_mul(theta_bins.saturating_mul(CONE_COST));
        let (exact, table) = run_long(py, work, || {
            let obs = Obstacles::new(
                grid,
                max_range,
                options::unknown_cells(unknown)?,
                options::off_map_rays(off_map)?,
            )?;
            let beyond = options::beyond(beyond)?;
            let specular = critical.map(|critical| cone::Specular { critical, beyond });
            let exact = cone::Cone::new(obs, opening, specular)?;
            let table = (theta_bins > 0)
                .then(|| table::ConeTable::new(exact.clone(), theta_bins, memory_limit))
                .transpose()?;
            Ok((exact, table))
        })?;
        Ok(Cone { exact, table })
    }

    /// Ranges (N, K) of K transducers (mounts (K, 3), robot frame) from N robot poses.
    fn cast<'py>(
        &self,
        py: Python<'py>,
        poses: PyReadonlyArray2<'py, f64>,
        mounts: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let (n, k) = (poses.shape()[0], mounts.shape()[0]);
        let (p, m) = (poses.as_slice()?, mounts.as_slice()?);
        let cone = self.caster();
        let out = run_long(py, n.saturating_mul(k).saturating_mul(CONE_COST), || {
            let mut out = vec![0.0; n * k];
            sonar::cast_ring(cone, p, m, &mut out)?;
            Ok(out)
        })?;
        out.into_pyarray(py).reshape([n, k])
    }

    /// The exact cone's (range, x, y) of the echo for M transducer poses (M, 3), world frame.
    fn echo<'py>(
        &self,
        py: Python<'py>,
        rays: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        self.per_ray(py, rays, 3, sonar::echo_rays)
    }

    /// The first surface on each of M axes (M, 3): (distance, x, y, normal x, normal y).
    fn surfaces<'py>(
        &self,
        py: Python<'py>,
        rays: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        self.per_ray(py, rays, 5, sonar::surfaces)
    }

    /// Bytes the cone (and its table) holds.
    fn bytes(&self) -> usize {
        self.caster().bytes()
    }
}

/// Sum over a ring's transducers of log p(z | z*) for N poses, z* from `cone`; the exact
/// density or `table`.
#[pyfunction]
#[pyo3(signature = (params, cone, poses, mounts, ranges, table=None))]
fn sonar_log_likelihood<'py>(
    py: Python<'py>,
    params: PyRef<'py, Params>,
    cone: PyRef<'py, Cone>,
    poses: PyReadonlyArray2<'py, f64>,
    mounts: PyReadonlyArray2<'py, f64>,
    ranges: PyReadonlyArray1<'py, f64>,
    table: Option<PyRef<'py, BeamTable>>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let (p, m, r) = (poses.as_slice()?, mounts.as_slice()?, ranges.as_slice()?);
    let density = match &table {
        Some(t) => Density::Table(&t.table),
        None => Density::Exact(&params.inner),
    };
    let cast = cone.caster();
    let out = run_long(py, r.len().saturating_mul(p.len() / 3 * CONE_COST), || {
        let mut out = vec![0.0; p.len() / 3];
        sonar::ring_log_likelihood(density, cast, p, m, r, &mut out)?;
        Ok(out)
    })?;
    Ok(out.into_pyarray(py))
}

/// Adds [PR] Table 9.2's cone updates of readings `ranges` (M,) from transducer poses
/// `sensors` (M, 3) to `log_odds`; model = (l_occ, l_free, alpha, beta, z_max). Returns
/// (hits, cleared, skipped).
#[pyfunction]
fn accumulate_cones<'py>(
    py: Python<'py>,
    mut log_odds: PyReadwriteArray2<'py, f32>,
    resolution: f64,
    origin: [f64; 2],
    sensors: PyReadonlyArray2<'py, f64>,
    ranges: PyReadonlyArray1<'py, f64>,
    model: [f64; 5],
) -> PyResult<(usize, usize, usize)> {
    let (height, width) = (log_odds.shape()[0], log_odds.shape()[1]);
    let cells = log_odds.as_slice_mut()?;
    let (s, r) = (sensors.as_slice()?, ranges.as_slice()?);
    let model = inverse::ConeInverse {
        l_occ: model[0],
        l_free: model[1],
        alpha: model[2],
        beta: model[3],
        z_max: model[4],
    };
    let c = run_long(py, r.len().saturating_mul(CONE_COST), || {
        let spec =
            sensormodels::grid::GridSpec::new(width, height, resolution, origin[0], origin[1])?;
        inverse::accumulate_cones(cells, &spec, s, r, &model)
    })?;
    Ok((c.hits, c.cleared, c.skipped))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Cone>()?;
    m.add_function(wrap_pyfunction!(accumulate_cones, m)?)?;
    m.add_function(wrap_pyfunction!(sonar_log_likelihood, m)?)
}
