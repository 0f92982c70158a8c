//! Glue of the landmark model ([PR] Table 6.4); `calibration` is the range's (scale, bias).

use numpy::{
    PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray2, PyReadonlyArray3, PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use sensormodels::models::landmark::{self, Features, LandmarkNoise};

use crate::errors::{pose, run_long};

/// Log-likelihoods of features (M, 4) against landmarks (L, 3) from poses (N, 3): (N, 1) sums,
/// or (N, M) per feature.
#[pyfunction]
#[pyo3(signature = (sigmas, calibration, landmarks, features, poses, sensor_pose, per_feature=false, covariance=None))]
#[allow(clippy::too_many_arguments)]
fn landmark_log_likelihood<'py>(
    py: Python<'py>,
    sigmas: [Option<f64>; 3],
    calibration: (f64, f64),
    landmarks: PyReadonlyArray2<'py, f64>,
    features: PyReadonlyArray2<'py, f64>,
    poses: PyReadonlyArray2<'py, f64>,
    sensor_pose: [f64; 3],
    per_feature: bool,
    covariance: Option<PyReadonlyArray3<'py, f64>>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let noise = LandmarkNoise {
        sigma_range: sigmas[0],
        sigma_bearing: sigmas[1],
        sigma_signature: sigmas[2],
        range_calibration: calibration,
    };
    let (n, m) = (poses.shape()[0], features.shape()[0]);
    let width = if per_feature { m } else { 1 };
    let (l, f, p) = (
        landmarks.as_slice()?,
        features.as_slice()?,
        poses.as_slice()?,
    );
    let cov = covariance.as_ref().map(|c| c.as_slice()).transpose()?;
    let features = Features {
        values: f,
        covariance: cov,
    };
    let out = run_long(py, n.saturating_mul(m), || {
        let mut out = vec![0.0; n * width];
        landmark::log_likelihood(
            &noise,
            l,
            features,
            p,
            pose(sensor_pose),
            per_feature,
            &mut out,
        )?;
        Ok(out)
    })?;
    PyArray1::from_vec(py, out).reshape([n, width])
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(landmark_log_likelihood, m)?)
}
