//! Glue of the particle filter's resampling ([PR] Tables 4.4, 8.4).

use numpy::{IntoPyArray, PyArray1, PyReadonlyArray1};
use pyo3::prelude::*;
use sensormodels::resampling;

use crate::errors::run;

/// Indices of `count` particles drawn by low-variance resampling ([PR] Table 4.4).
#[pyfunction]
fn low_variance_resample<'py>(
    py: Python<'py>,
    weights: PyReadonlyArray1<'py, f64>,
    offset: f64,
    count: usize,
) -> PyResult<Bound<'py, PyArray1<i64>>> {
    let w = weights.as_slice()?;
    let out = run(py, || {
        let mut out = vec![0usize; count];
        resampling::low_variance(w, offset, &mut out)?;
        Ok(out.into_iter().map(|i| i as i64).collect::<Vec<_>>())
    })?;
    Ok(out.into_pyarray(py))
}

/// The KLD bound on the sample size for 0, 1, .., `max_bins` occupied bins (Fox 2003).
#[pyfunction]
fn kld_sample_sizes<'py>(
    py: Python<'py>,
    max_bins: usize,
    epsilon: f64,
    z: f64,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let out = run(py, || {
        Ok((0..=max_bins)
            .map(|k| resampling::kld_sample_size(k, epsilon, z))
            .collect::<Vec<_>>())
    })?;
    Ok(out.into_pyarray(py))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(low_variance_resample, m)?)?;
    m.add_function(wrap_pyfunction!(kld_sample_sizes, m)?)
}
