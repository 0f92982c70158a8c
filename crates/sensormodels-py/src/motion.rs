//! Glue of the motion models ([PR] Tables 5.1, 5.3, 5.5, 5.6): their noise parameters,
//! sampling and densities.

use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray2};
use pyo3::prelude::*;
use sensormodels::motion::{odometry, velocity};

use crate::errors::{pose, run};

/// The odometry model's alpha1 .. alpha4, validated once; see `sensormodels.OdometryMotionModel`.
#[pyclass(frozen, module = "sensormodels._core")]
pub struct OdometryNoise {
    inner: odometry::OdometryNoise,
}

#[pymethods]
impl OdometryNoise {
    #[new]
    fn new(py: Python<'_>, alpha1: f64, alpha2: f64, alpha3: f64, alpha4: f64) -> PyResult<Self> {
        let inner = odometry::OdometryNoise {
            alpha1,
            alpha2,
            alpha3,
            alpha4,
        };
        run(py, || inner.validate())?;
        Ok(OdometryNoise { inner })
    }
}

/// The velocity model's alpha1 .. alpha6, validated once; see `sensormodels.VelocityMotionModel`.
#[pyclass(frozen, module = "sensormodels._core")]
pub struct VelocityNoise {
    inner: velocity::VelocityNoise,
}

#[pymethods]
impl VelocityNoise {
    #[new]
    fn new(py: Python<'_>, alphas: [f64; 6]) -> PyResult<Self> {
        let inner = velocity::VelocityNoise(alphas);
        run(py, || inner.validate())?;
        Ok(VelocityNoise { inner })
    }
}

/// Poses moved by an odometry motion with sampled noise ([PR] Table 5.6).
#[pyfunction]
fn odometry_sample<'py>(
    py: Python<'py>,
    noise: PyRef<'py, OdometryNoise>,
    poses: PyReadonlyArray2<'py, f64>,
    motion: [f64; 3],
    seed: u64,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let (p, noise) = (poses.as_slice()?, &noise.inner);
    let out = run(py, || {
        let mut out = vec![0.0; p.len()];
        odometry::sample(noise, p, pose(motion), seed, &mut out)?;
        Ok(out)
    })?;
    out.into_pyarray(py).reshape([p.len() / 3, 3])
}

/// log p(after | motion, before) ([PR] Table 5.5) for paired poses.
#[pyfunction]
fn odometry_logpdf<'py>(
    py: Python<'py>,
    noise: PyRef<'py, OdometryNoise>,
    before: PyReadonlyArray2<'py, f64>,
    after: PyReadonlyArray2<'py, f64>,
    motion: [f64; 3],
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let (a, b, noise) = (before.as_slice()?, after.as_slice()?, &noise.inner);
    let out = run(py, || {
        let mut out = vec![0.0; a.len() / 3];
        odometry::logpdf(noise, a, b, pose(motion), &mut out)?;
        Ok(out)
    })?;
    Ok(out.into_pyarray(py))
}

/// Per step, the residuals of [PR] Table 5.5 and the terms multiplying each alpha in their
/// variances: (N, 15).
#[pyfunction]
fn odometry_residuals<'py>(
    py: Python<'py>,
    before: PyReadonlyArray2<'py, f64>,
    after: PyReadonlyArray2<'py, f64>,
    motions: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let (a, b, m) = (before.as_slice()?, after.as_slice()?, motions.as_slice()?);
    let out = run(py, || {
        let mut out = vec![0.0; a.len() / 3 * 15];
        odometry::residuals(a, b, m, &mut out)?;
        Ok(out)
    })?;
    out.into_pyarray(py).reshape([a.len() / 3, 15])
}

/// Poses moved by a velocity control (v, w) held for dt, with sampled noise ([PR] Table 5.3).
#[pyfunction]
fn velocity_sample<'py>(
    py: Python<'py>,
    noise: PyRef<'py, VelocityNoise>,
    poses: PyReadonlyArray2<'py, f64>,
    control: (f64, f64),
    dt: f64,
    seed: u64,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let (p, noise) = (poses.as_slice()?, &noise.inner);
    let out = run(py, || {
        let mut out = vec![0.0; p.len()];
        velocity::sample(noise, p, control, dt, seed, &mut out)?;
        Ok(out)
    })?;
    out.into_pyarray(py).reshape([p.len() / 3, 3])
}

/// log p(after | control, before) ([PR] Table 5.1) for paired poses.
#[pyfunction]
fn velocity_logpdf<'py>(
    py: Python<'py>,
    noise: PyRef<'py, VelocityNoise>,
    before: PyReadonlyArray2<'py, f64>,
    after: PyReadonlyArray2<'py, f64>,
    control: (f64, f64),
    dt: f64,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let (b, a, noise) = (before.as_slice()?, after.as_slice()?, &noise.inner);
    let out = run(py, || {
        let mut out = vec![0.0; b.len() / 3];
        velocity::logpdf(noise, b, a, control, dt, &mut out)?;
        Ok(out)
    })?;
    Ok(out.into_pyarray(py))
}

/// The velocities (v, w, gamma) that move each `before` pose to its `after` pose in dt.
#[pyfunction]
fn velocity_controls<'py>(
    py: Python<'py>,
    before: PyReadonlyArray2<'py, f64>,
    after: PyReadonlyArray2<'py, f64>,
    dt: f64,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let (b, a) = (before.as_slice()?, after.as_slice()?);
    let out = run(py, || {
        let mut out = vec![0.0; b.len()];
        velocity::controls_many(b, a, dt, &mut out)?;
        Ok(out)
    })?;
    out.into_pyarray(py).reshape([b.len() / 3, 3])
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<OdometryNoise>()?;
    m.add_class::<VelocityNoise>()?;
    m.add_function(wrap_pyfunction!(odometry_sample, m)?)?;
    m.add_function(wrap_pyfunction!(odometry_logpdf, m)?)?;
    m.add_function(wrap_pyfunction!(odometry_residuals, m)?)?;
    m.add_function(wrap_pyfunction!(velocity_sample, m)?)?;
    m.add_function(wrap_pyfunction!(velocity_logpdf, m)?)?;
    m.add_function(wrap_pyfunction!(velocity_controls, m)?)
}
