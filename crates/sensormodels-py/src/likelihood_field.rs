//! Glue of the likelihood field model ([PR] Table 6.3): the field bound to its grid, scoring,
//! value and gradient, nav2's scoring.

use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use sensormodels::models::likelihood_field::{self as lf, FieldParams};

use crate::errors::{pose, run, run_long};
use crate::grid::Grid;
use crate::options;

/// The likelihood field's parameters, validated once when built; see
/// `sensormodels.LikelihoodFieldParams`.
#[pyclass(frozen, module = "sensormodels._core", name = "FieldParams")]
pub struct Params {
    pub inner: FieldParams,
}

#[pymethods]
impl Params {
    #[new]
    #[pyo3(signature = (z_hit, z_rand, sigma_hit, max_range, max_distance, sigma_hit_slope=0.0))]
    fn new(
        py: Python<'_>,
        z_hit: f64,
        z_rand: f64,
        sigma_hit: f64,
        max_range: f64,
        max_distance: f64,
        sigma_hit_slope: f64,
    ) -> PyResult<Self> {
        let inner = FieldParams {
            z_hit,
            z_rand,
            sigma_hit,
            sigma_hit_slope,
            max_range,
            max_distance,
        };
        run(py, || inner.validate())?;
        Ok(Params { inner })
    }
}

/// A likelihood field on one grid; see `sensormodels.LikelihoodFieldModel`.
#[pyclass(frozen, module = "sensormodels._core")]
pub struct LikelihoodField {
    pub field: lf::LikelihoodField,
}

#[pymethods]
impl LikelihoodField {
    #[new]
    fn new(
        py: Python<'_>,
        grid: PyRef<'_, Grid>,
        params: PyRef<'_, Params>,
        unknown: &str,
        off_map: &str,
    ) -> PyResult<Self> {
        let (grid, params) = (&grid.inner, params.inner);
        let field = run_long(py, grid.spec().len(), || {
            let unknown = options::unknown_space(unknown)?;
            let off_map = options::off_map_points(off_map)?;
            lf::LikelihoodField::new(grid, params, unknown, off_map)
        })?;
        Ok(LikelihoodField { field })
    }

    /// The bordered log p table, (height + 2, width + 2), row 0 at the bottom.
    fn table<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let (table, cols, rows) = self.field.table();
        PyArray1::from_slice(py, table).reshape([rows, cols])
    }

    /// Capped distance (metres) from each cell to the nearest occupied cell, (height, width).
    fn distance<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let spec = self.field.spec();
        PyArray1::from_slice(py, self.field.distance()).reshape([spec.height, spec.width])
    }

    /// Sum of log p (nearest cell) of a scan for each pose; returns (values, end points scored).
    fn score<'py>(
        &self,
        py: Python<'py>,
        poses: PyReadonlyArray2<'py, f64>,
        sensor_pose: [f64; 3],
        angles: PyReadonlyArray1<'py, f64>,
        ranges: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<(Bound<'py, PyArray1<f64>>, usize)> {
        let (p, a, r) = (poses.as_slice()?, angles.as_slice()?, ranges.as_slice()?);
        let field = &self.field;
        let (out, used) = run_long(py, p.len() / 3 * a.len(), || {
            let points = field.scan_points(a, r)?;
            let mut out = vec![0.0; p.len() / 3];
            field.score(&points, p, pose(sensor_pose), &mut out)?;
            Ok((out, points.len()))
        })?;
        Ok((out.into_pyarray(py), used))
    }

    /// Sum of log p (nearest cell) of end points given in the sensor frame (metres).
    fn score_points<'py>(
        &self,
        py: Python<'py>,
        poses: PyReadonlyArray2<'py, f64>,
        sensor_pose: [f64; 3],
        xs: PyReadonlyArray1<'py, f64>,
        ys: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let (p, x, y) = (poses.as_slice()?, xs.as_slice()?, ys.as_slice()?);
        let field = &self.field;
        let out = run_long(py, p.len() / 3 * x.len(), || {
            let points = field.points(x, y)?;
            let mut out = vec![0.0; p.len() / 3];
            field.score(&points, p, pose(sensor_pose), &mut out)?;
            Ok(out)
        })?;
        Ok(out.into_pyarray(py))
    }

    /// Bilinear sum of log p at one pose and its gradient (x, y, theta).
    fn value_gradient(
        &self,
        py: Python<'_>,
        robot_pose: [f64; 3],
        sensor_pose: [f64; 3],
        angles: PyReadonlyArray1<'_, f64>,
        ranges: PyReadonlyArray1<'_, f64>,
    ) -> PyResult<(f64, [f64; 3])> {
        let (a, r) = (angles.as_slice()?, ranges.as_slice()?);
        let field = &self.field;
        run(py, || {
            let points = field.scan_points(a, r)?;
            Ok(field.value_gradient(&points, pose(robot_pose), pose(sensor_pose)))
        })
    }

    /// nav2_amcl's factor p = 1 + sum pz^3 for each pose.
    fn nav2_weights<'py>(
        &self,
        py: Python<'py>,
        poses: PyReadonlyArray2<'py, f64>,
        sensor_pose: [f64; 3],
        angles: PyReadonlyArray1<'py, f64>,
        ranges: PyReadonlyArray1<'py, f64>,
        max_beams: usize,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let (p, a, r) = (poses.as_slice()?, angles.as_slice()?, ranges.as_slice()?);
        let field = &self.field;
        let out = run_long(py, p.len() / 3 * a.len().min(max_beams), || {
            let mut out = vec![0.0; p.len() / 3];
            lf::nav2::nav2_weights(field, p, pose(sensor_pose), a, r, max_beams, &mut out)?;
            Ok(out)
        })?;
        Ok(out.into_pyarray(py))
    }
}

/// The E-step of the likelihood field's EM over distances `d` at (w_hit, sigma): the sums
/// [log-likelihood, sum e_hit, sum e_hit d^2], each as (hi, lo) (see the core's `em`).
#[pyfunction]
fn field_em_expectation<'py>(
    py: Python<'py>,
    d: PyReadonlyArray1<'py, f64>,
    max_distance: f64,
    w_hit: f64,
    sigma: f64,
) -> PyResult<Vec<f64>> {
    let d = d.as_slice()?;
    let sums = run_long(py, d.len(), || {
        lf::em::expectation(d, max_distance, w_hit, sigma)
    })?;
    Ok(sums
        .iter()
        .flat_map(|s| <[f64; 2]>::from(s.parts()))
        .collect())
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Params>()?;
    m.add_function(wrap_pyfunction!(field_em_expectation, m)?)?;
    m.add_class::<LikelihoodField>()
}
