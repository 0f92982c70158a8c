//! Glue of map matching ([PR] eq. 6.34): the correlation of a local map with the global map at
//! each pose.

use numpy::{PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;
use sensormodels::grid::GridSpec;
use sensormodels::models::map_matching;

use crate::errors::run_long;

/// Correlations and overlapping cell counts (N, 2) of local cells (K, 3) with the global probabilities (H, W) at poses (N, 3).
#[pyfunction]
fn map_correlations<'py>(
    py: Python<'py>,
    global_map: PyReadonlyArray2<'py, f64>,
    resolution: f64,
    origin: [f64; 2],
    local: PyReadonlyArray2<'py, f64>,
    poses: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let (h, w) = (global_map.shape()[0], global_map.shape()[1]);
    let (g, l, p) = (global_map.as_slice()?, local.as_slice()?, poses.as_slice()?);
    let n = poses.shape()[0];
    let out = run_long(py, n.saturating_mul(l.len() / 3), || {
        let spec = GridSpec::new(w, h, resolution, origin[0], origin[1])?;
        let mut out = vec![0.0; 2 * n];
        map_matching::correlations(g, &spec, l, p, &mut out)?;
        Ok(out)
    })?;
    PyArray1::from_vec(py, out).reshape([n, 2])
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(map_correlations, m)?)
}
