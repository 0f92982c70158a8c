//! Glue of the occupancy grid, the geometry of beams and mapping with known poses.

use numpy::{
    IntoPyArray, PyArray3, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArrayDyn,
    PyReadwriteArray2, PyUntypedArrayMethods,
};
use pyo3::prelude::*;
use sensormodels::grid::GridSpec;
use sensormodels::mapping::{self, InverseSensorModel, ScanBatch};

use crate::errors::{pose, run, run_long};
use crate::options;

/// The core's occupancy grid of cell states (0 free, 1 occupied, 2 unknown), rows from the bottom.
#[pyclass(frozen, module = "sensormodels._core")]
pub struct Grid {
    pub inner: sensormodels::Grid,
}

#[pymethods]
impl Grid {
    #[new]
    fn new(
        py: Python<'_>,
        states: PyReadonlyArray2<'_, u8>,
        resolution: f64,
        origin: [f64; 2],
    ) -> PyResult<Self> {
        let (height, width) = (states.shape()[0], states.shape()[1]);
        let codes = states.as_slice()?;
        let inner = run(py, || {
            let spec = GridSpec::new(width, height, resolution, origin[0], origin[1])?;
            sensormodels::Grid::from_codes(spec, codes)
        })?;
        Ok(Grid { inner })
    }

    /// Cell counts (free, occupied, unknown).
    fn counts(&self) -> (usize, usize, usize) {
        let [f, o, u] = self.inner.counts();
        (f, o, u)
    }

    /// (width, height) in cells.
    #[getter]
    fn size(&self) -> (usize, usize) {
        (self.inner.spec().width, self.inner.spec().height)
    }
}

/// End points `(N, K, 2)` of K beams from N poses; see `sensormodels.geometry.end_points`.
#[pyfunction]
fn end_points<'py>(
    py: Python<'py>,
    poses: PyReadonlyArray2<'py, f64>,
    sensor_pose: [f64; 3],
    angles: PyReadonlyArray1<'py, f64>,
    ranges: PyReadonlyArrayDyn<'py, f64>,
    frame: &str,
) -> PyResult<Bound<'py, PyArray3<f64>>> {
    let (n, k) = (poses.shape()[0], angles.len());
    let (p, a, r) = (poses.as_slice()?, angles.as_slice()?, ranges.as_slice()?);
    let flat = run(py, || {
        let frame = options::frame(frame)?;
        sensormodels::geometry::end_points(p, pose(sensor_pose), a, r, frame)
    })?;
    flat.into_pyarray(py).reshape([n, k, 2])
}

/// Adds the inverse-sensor-model log-odds of M scans to `log_odds` in place ([PR] Table 9.1);
/// `model` is (log-odds occupied, log-odds free, range_min, range_max, clear_range).
/// Returns (hits, cleared, skipped, off_grid_updates).
#[pyfunction]
#[allow(clippy::too_many_arguments)]
fn accumulate_scans<'py>(
    py: Python<'py>,
    mut log_odds: PyReadwriteArray2<'py, f32>,
    resolution: f64,
    origin: [f64; 2],
    ranges: PyReadonlyArray2<'py, f64>,
    angles: PyReadonlyArray1<'py, f64>,
    poses: PyReadonlyArray2<'py, f64>,
    sensor_pose: [f64; 3],
    model: [f64; 5],
) -> PyResult<(usize, usize, usize, usize)> {
    let (height, width) = (log_odds.shape()[0], log_odds.shape()[1]);
    let cells = log_odds.as_slice_mut()?;
    let batch = ScanBatch {
        ranges: ranges.as_slice()?,
        angles: angles.as_slice()?,
        poses: poses.as_slice()?,
        sensor_pose: pose(sensor_pose),
    };
    let model = InverseSensorModel {
        log_odds_occupied: model[0] as f32,
        log_odds_free: model[1] as f32,
        range_min: model[2],
        range_max: model[3],
        clear_range: model[4],
    };
    let c = run_long(py, batch.ranges.len(), || {
        let spec = GridSpec::new(width, height, resolution, origin[0], origin[1])?;
        mapping::accumulate_scans(cells, &spec, &batch, &model)
    })?;
    Ok((c.hits, c.cleared, c.skipped, c.off_grid_updates))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Grid>()?;
    m.add_function(wrap_pyfunction!(end_points, m)?)?;
    m.add_function(wrap_pyfunction!(accumulate_scans, m)?)
}
