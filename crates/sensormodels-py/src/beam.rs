//! Glue of the beam model ([PR] Table 6.1): its parameters, densities, table and the scoring
//! of scans (its EM: `beam_em`).

use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use sensormodels::models::beam::{self, table, BeamSkip, Density, MaxRange};

use crate::errors::{pose, run, run_long};
use crate::raycast::RayCaster;

/// The beam model's parameters, validated once when built; see `sensormodels.BeamParams`.
#[pyclass(frozen, module = "sensormodels._core", name = "BeamParams")]
pub struct Params {
    pub inner: beam::BeamParams,
}

/// (z_hit, z_short, z_max, z_rand, sigma_hit, lambda_short, max_range, z_small,
/// sigma_hit_slope).
type ParamValues = (f64, f64, f64, f64, f64, f64, f64, Option<f64>, f64);

#[pymethods]
impl Params {
    /// `z_small` None: the point mass at max_range.
    #[new]
    #[pyo3(signature = (z_hit, z_short, z_max, z_rand, sigma_hit, lambda_short, max_range, z_small, sigma_hit_slope=0.0))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        z_hit: f64,
        z_short: f64,
        z_max: f64,
        z_rand: f64,
        sigma_hit: f64,
        lambda_short: f64,
        max_range: f64,
        z_small: Option<f64>,
        sigma_hit_slope: f64,
    ) -> PyResult<Self> {
        let inner = beam::BeamParams {
            z_hit,
            z_short,
            z_max,
            z_rand,
            sigma_hit,
            sigma_hit_slope,
            lambda_short,
            max_range,
            max_mode: z_small.map_or(MaxRange::PointMass, MaxRange::Uniform),
        };
        run(py, || inner.validate())?;
        Ok(Params { inner })
    }

    /// The values, in the constructor's order.
    fn values(&self) -> ParamValues {
        let p = &self.inner;
        let z_small = match p.max_mode {
            MaxRange::Uniform(w) => Some(w),
            MaxRange::PointMass => None,
        };
        let (w, s, l, r) = (
            (p.z_hit, p.z_short, p.z_max, p.z_rand),
            p.sigma_hit,
            p.lambda_short,
            p.max_range,
        );
        (w.0, w.1, w.2, w.3, s, l, r, z_small, p.sigma_hit_slope)
    }
}

/// log p(z | z*) of [PR] Table 6.1 for paired 1-D arrays.
#[pyfunction]
fn beam_logpdf<'py>(
    py: Python<'py>,
    params: PyRef<'py, Params>,
    z: PyReadonlyArray1<'py, f64>,
    z_exp: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let (a, b, p) = (z.as_slice()?, z_exp.as_slice()?, &params.inner);
    let out = run_long(py, a.len(), || {
        let mut out = vec![0.0; a.len()];
        beam::logpdf_many(p, a, b, &mut out)?;
        Ok(out)
    })?;
    Ok(out.into_pyarray(py))
}

/// Log densities (M, 4) of the causes hit, short, max, rand.
#[pyfunction]
fn beam_log_components<'py>(
    py: Python<'py>,
    params: PyRef<'py, Params>,
    z: PyReadonlyArray1<'py, f64>,
    z_exp: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let (a, b, p) = (z.as_slice()?, z_exp.as_slice()?, &params.inner);
    let out = run_long(py, a.len(), || {
        let mut out = vec![0.0; 4 * a.len()];
        beam::log_components_many(p, a, b, &mut out)?;
        Ok(out)
    })?;
    out.into_pyarray(py).reshape([a.len(), 4])
}

/// The beam model's log p(z | z*) precomputed on a (z, z*) grid of step `delta` metres.
#[pyclass(frozen, module = "sensormodels._core")]
pub struct BeamTable {
    pub table: table::BeamTable,
}

#[pymethods]
impl BeamTable {
    #[new]
    fn new(
        py: Python<'_>,
        params: PyRef<'_, Params>,
        delta: f64,
        memory_limit: u64,
    ) -> PyResult<Self> {
        let p = &params.inner;
        let cells = (p.max_range / delta).powi(2) as usize;
        let table = run_long(py, cells, || table::BeamTable::new(p, delta, memory_limit))?;
        Ok(BeamTable { table })
    }

    /// Bytes held by the table.
    #[getter]
    fn nbytes(&self) -> usize {
        self.table.bytes()
    }

    /// The table's step, metres.
    #[getter]
    fn delta(&self) -> f64 {
        self.table.delta()
    }
}

/// Sum over beams of log p(z | x, m) for N poses, z* cast by `caster` ([PR] Table 6.1), with
/// the exact density or `table`, optional beam skipping `(distance, threshold,
/// error_threshold)`; returns the log-likelihoods and the number of beams used.
#[pyfunction]
#[pyo3(signature = (params, caster, poses, sensor_pose, angles, ranges, table=None, skip=None))]
#[allow(clippy::too_many_arguments)]
fn beam_scan_log_likelihood<'py>(
    py: Python<'py>,
    params: PyRef<'py, Params>,
    caster: PyRef<'py, RayCaster>,
    poses: PyReadonlyArray2<'py, f64>,
    sensor_pose: [f64; 3],
    angles: PyReadonlyArray1<'py, f64>,
    ranges: PyReadonlyArray1<'py, f64>,
    table: Option<PyRef<'py, BeamTable>>,
    skip: Option<[f64; 3]>,
) -> PyResult<(Bound<'py, PyArray1<f64>>, usize)> {
    let (p, a, r) = (poses.as_slice()?, angles.as_slice()?, ranges.as_slice()?);
    let (cast, density) = (
        caster.caster(),
        match &table {
            Some(t) => Density::Table(&t.table),
            None => Density::Exact(&params.inner),
        },
    );
    let skip = skip.map(|[distance, threshold, error_threshold]| BeamSkip {
        distance,
        threshold,
        error_threshold,
    });
    let (out, used) = run_long(py, p.len() / 3 * a.len(), || {
        let mut out = vec![0.0; p.len() / 3];
        let mount = pose(sensor_pose);
        let used = beam::scan_log_likelihood(density, cast, p, mount, a, r, skip, &mut out)?;
        Ok((out, used))
    })?;
    Ok((out.into_pyarray(py), used))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Params>()?;
    m.add_class::<BeamTable>()?;
    m.add_function(wrap_pyfunction!(beam_logpdf, m)?)?;
    m.add_function(wrap_pyfunction!(beam_log_components, m)?)?;
    m.add_function(wrap_pyfunction!(beam_scan_log_likelihood, m)?)
}
