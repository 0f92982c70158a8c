//! Glue of the likelihood field model ([PR] Table 6.3): the field bound to its grid, scoring,
//! value and gradient, nav2's scoring.

use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;
use sensormodels::matching::{correlative, gauss_newton};
use sensormodels::models::likelihood_field::{self as lf, FieldParams, OffMapPoint, UnknownSpace};
use sensormodels::{Error, Pose2};

use crate::{run, Grid};

/// A likelihood field on one grid; see `sensormodels.LikelihoodFieldModel`.
#[pyclass(frozen, module = "sensormodels._core")]
pub struct LikelihoodField {
    field: lf::LikelihoodField,
}

fn pose(p: [f64; 3]) -> Pose2 {
    Pose2::new(p[0], p[1], p[2])
}

#[pymethods]
impl LikelihoodField {
    /// params: z_hit, z_rand, sigma_hit, max_range, max_distance.
    #[new]
    fn new(
        py: Python<'_>,
        grid: PyRef<'_, Grid>,
        params: [f64; 5],
        unknown: &str,
        off_map: &str,
    ) -> PyResult<Self> {
        let grid = &grid.inner;
        let field = run(py, || {
            let unknown = match unknown {
                "free" => UnknownSpace::Free,
                "uniform" => UnknownSpace::Uniform,
                other => {
                    return Err(Error::invalid(
                        "unknown",
                        format!("{other:?}; expected 'free' or 'uniform'"),
                    ))
                }
            };
            let off_map = match off_map {
                "far" => OffMapPoint::Far,
                "uniform" => OffMapPoint::Uniform,
                other => {
                    return Err(Error::invalid(
                        "off_map",
                        format!("{other:?}; expected 'far' or 'uniform'"),
                    ))
                }
            };
            let [z_hit, z_rand, sigma_hit, max_range, max_distance] = params;
            let p = FieldParams {
                z_hit,
                z_rand,
                sigma_hit,
                max_range,
                max_distance,
            };
            lf::LikelihoodField::new(grid, p, unknown, off_map)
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
        let (out, used) = run(py, || {
            let points = field.scan_points(a, r)?;
            let mut out = vec![0.0; p.len() / 3];
            field.score(&points, p, pose(sensor_pose), &mut out);
            Ok((out, points.len()))
        })?;
        Ok((out.into_pyarray(py), used))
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
        let out = run(py, || {
            let mut out = vec![0.0; p.len() / 3];
            lf::nav2_weights(field, p, pose(sensor_pose), a, r, max_beams, &mut out)?;
            Ok(out)
        })?;
        Ok(out.into_pyarray(py))
    }
}

/// A scan matcher on one likelihood field: the max-pooled stack built once.
#[pyclass(frozen, module = "sensormodels._core")]
pub struct ScanMatcher {
    /// The model's field itself, shared (a field is tens of MB on a large map).
    field: Py<LikelihoodField>,
    pyramid: correlative::Pyramid,
}

/// What `ScanMatcher.match_scan` returns: the correlative pose, score and covariance, the
/// refined pose and covariance, Gauss-Newton steps, candidates scored.
type Matched = (
    [f64; 3],
    f64,
    [[f64; 3]; 3],
    [f64; 3],
    [[f64; 3]; 3],
    usize,
    usize,
);

#[pymethods]
impl ScanMatcher {
    #[new]
    fn new(py: Python<'_>, field: Py<LikelihoodField>, depth: usize) -> PyResult<Self> {
        let shared = &field.get().field;
        let pyramid = run(py, || {
            if depth == 0 || depth > 16 {
                return Err(Error::invalid(
                    "depth",
                    format!("{depth}; expected 1 to 16 levels"),
                ));
            }
            Ok(correlative::Pyramid::new(shared, depth))
        })?;
        Ok(ScanMatcher { field, pyramid })
    }

    /// Correlative search (branch and bound, or exhaustive) around robot pose `guess`, then
    /// Gauss-Newton refinement (`iterations` 0 skips it).
    #[allow(clippy::too_many_arguments)]
    fn match_scan(
        &self,
        py: Python<'_>,
        angles: PyReadonlyArray1<'_, f64>,
        ranges: PyReadonlyArray1<'_, f64>,
        guess: [f64; 3],
        sensor_pose: [f64; 3],
        window: [f64; 3],
        iterations: usize,
        exhaustive: bool,
    ) -> PyResult<Matched> {
        let (a, r) = (angles.as_slice()?, ranges.as_slice()?);
        let (field, pyramid) = (&self.field.get().field, &self.pyramid);
        run(py, || {
            let points = field.scan_points(a, r)?;
            if points.is_empty() {
                return Err(Error::invalid(
                    "scan",
                    "no end points to match (all readings max-range or invalid)",
                ));
            }
            let mount = pose(sensor_pose);
            let sensor = pose(guess).compose(&mount);
            let window = correlative::Window {
                linear: window[0],
                angular: window[1],
                angular_step: window[2],
            };
            let scan = correlative::Discretised::new(field, &points, sensor, &window)?;
            let (best, scored) = if exhaustive {
                let best = scan.exhaustive(pyramid);
                (
                    best,
                    scan.angle_count()
                        * (2 * (window.linear / field.spec().resolution).round() as usize + 1)
                            .pow(2),
                )
            } else {
                scan.branch_and_bound(pyramid)
            };
            let cov = scan.covariance(pyramid, field, &best, 3);
            let coarse = scan.pose(field, sensor, &best).compose(&mount.inverse());
            let fine = if iterations > 0 {
                gauss_newton::refine(field, &points, coarse, mount, iterations)
            } else {
                gauss_newton::Refined {
                    pose: coarse,
                    covariance: cov,
                    iterations: 0,
                }
            };
            let p = |q: Pose2| [q.x, q.y, q.theta];
            Ok((
                p(coarse),
                best.score,
                cov,
                p(fine.pose),
                fine.covariance,
                fine.iterations,
                scored,
            ))
        })
    }
}
